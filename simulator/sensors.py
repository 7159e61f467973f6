"""Sensor arithmetic shared by the World: rotations and the FRP contact reduction.

Pure numpy functions, no state.
"""

from __future__ import annotations

import numpy as np

from agent.constants import GRAVITY_MPS2

#: Gravity as a world-frame vector (z up), m/s^2.
GRAVITY_VEC_MPS2 = np.array([0.0, 0.0, -GRAVITY_MPS2])


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) -> (N, 3, 3) rotation matrices (world-from-body)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((q.shape[0], 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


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


def reduce_foot_contacts(
    owner: np.ndarray,
    n_owners: int,
    force_w: np.ndarray,
    pos_w: np.ndarray,
    foot_pos_w: np.ndarray,
    foot_rot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sum contact forces per foot sensor (:func:`foot_contact_sums` split up).

    Returns per owner: force sum in the foot frame (n_owners, 3), force-weighted sum of
    contact points in the foot frame (n_owners, 3), sum of weights (n_owners,), and the
    contact count (n_owners,). Weight = |force|.
    """
    acc = foot_contact_sums(owner, n_owners, force_w, pos_w, foot_pos_w, foot_rot)
    return acc[:, 0:3], acc[:, 3:6], acc[:, 6], acc[:, 7]
