"""Sensor arithmetic shared by the World: rotations and the FRP contact reduction.

Pure numpy functions, no state.
"""

from __future__ import annotations

import numpy as np

from agent.constants import GRAVITY_MPS2

#: Gravity as a world-frame vector (z up), m/s^2.
GRAVITY_VEC_MPS2 = np.array([0.0, 0.0, -GRAVITY_MPS2])


# quat_to_mat: entry k of the row-major matrix is c_k + 2 * (a_k + s_k b_k) with the products
# a_k, b_k of these quaternion components (w, x, y, z = 0..3), c_k = 1 on the diagonal
_QM_A = (np.array([2, 1, 1, 1, 1, 2, 1, 2, 1]), np.array([2, 2, 3, 2, 1, 3, 3, 3, 1]))  # yy xy xz xy xx yz xz yz xx
_QM_B = (np.array([3, 0, 0, 0, 3, 0, 0, 0, 2]), np.array([3, 3, 2, 3, 3, 1, 2, 1, 2]))  # zz wz wy wz zz wx wy wx yy
_QM_S = np.array([1.0, -1.0, 1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0])
_QM_DIAG = np.array([0, 4, 8])
for _a in (*_QM_A, *_QM_B, _QM_S, _QM_DIAG):
    _a.setflags(write=False)
del _a


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) -> (N, 3, 3) rotation matrices (world-from-body).

    ``R = [[1 - 2(yy + zz), 2(xy - wz), 2(xz + wy)], [2(xy + wz), 1 - 2(xx + zz), 2(yz - wx)],
    [2(xz - wy), 2(yz + wx), 1 - 2(xx + yy)]]``, all nine entries at once (``a - b`` is
    computed as ``a + (-1 * b)``, which is the same number)."""
    q = np.asarray(q, dtype=np.float64)
    t = q[:, _QM_A[0]] * q[:, _QM_A[1]]
    t += q[:, _QM_B[0]] * q[:, _QM_B[1]] * _QM_S
    t *= 2
    t[:, _QM_DIAG] = 1 - t[:, _QM_DIAG]
    return t.reshape(-1, 3, 3)


def yaw_quat(yaw_deg: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by ``yaw_deg`` about world z."""
    h = np.radians(yaw_deg) / 2
    return np.array([np.cos(h), 0.0, 0.0, np.sin(h)])


def accelerometer(v_now_mps: np.ndarray, v_prev_mps: np.ndarray, rot: np.ndarray, dt_s: float) -> np.ndarray:
    """The server's ACC: ``R^T (dv/dt - g)`` in the torso frame, (N, 3) m/s^2.

    ``v_now``/``v_prev`` are torso linear velocities (world) at two consecutive
    pre-physics passes, ``rot`` (N, 3, 3) the torso orientation at the later one.
    """
    a_world = (v_now_mps - v_prev_mps) / dt_s - GRAVITY_VEC_MPS2
    return np.einsum("nji,nj->ni", rot, a_world)


_AR8 = np.arange(8)
_AR8.setflags(write=False)


def foot_contact_sums(
    owner: np.ndarray,
    n_owners: int,
    force_w: np.ndarray,
    pos_w: np.ndarray,
    foot_pos_w: np.ndarray,
    foot_rot: np.ndarray,
) -> np.ndarray:
    """Sum contact forces per foot sensor, as one (n_owners, 8) block.

    ``owner`` (C,) flat sensor index of each contact (robot * S + sensor), ``force_w``
    (C, 3) force acting on the foot (world), ``pos_w`` (C, 3) contact points (world),
    ``foot_pos_w``/``foot_rot`` (C, 3)/(C, 3, 3) pose of the foot body of each contact.
    Columns per owner: force sum in the foot frame (0:3), force-weighted sum of contact
    points in the foot frame (3:6), sum of weights (6) and the contact count (7).
    Weight = |force|.
    """
    cols = np.empty((owner.size, 8))  # [f(3), p*w(3), w, 1] per contact, one bincount
    np.einsum("cji,cj->ci", foot_rot, force_w, out=cols[:, 0:3])
    p_local = np.einsum("cji,cj->ci", foot_rot, pos_w - foot_pos_w)
    wgt = np.sqrt(np.einsum("ci,ci->c", force_w, force_w), out=cols[:, 6])
    np.multiply(p_local, wgt[:, None], out=cols[:, 3:6])
    cols[:, 7] = 1.0
    idx = (owner * 8)[:, None] + _AR8
    return np.bincount(idx.ravel(), cols.ravel(), n_owners * 8).reshape(n_owners, 8)

