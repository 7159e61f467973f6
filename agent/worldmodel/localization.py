"""Self-localisation from landmarks: orientation correction and torso position (team frame).

Landmark polar readings (flags, goal posts) are turned into vectors from the torso
centre in team-frame axes using the current orientation estimate and the head pose
(hj1, hj2, head centre). ``solve_fix`` then finds the rotation correction (yaw and tilt)
and the torso position that best explain them under the server's noise model (§3.8:
sigma_h 0.148 deg, sigma_v 0.1225 deg, sigma_d 0.0965 % of d, 0.005 m calibration
offset, 0.01 rounding): a 6-DoF Gauss-Newton initialised by a weighted 2-D Procrustes
fit (>= 2 landmarks) or by the single bearing from the prior position (1 landmark).
Lines are not used (landmarks alone meet the accuracy targets on the recorded traces).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.constants import DEG
from agent.perception import LANDMARK_NAMES
from agent.robot import LANDMARKS
from agent.worldmodel.rotation import exp_so3, rot_z, skew

SIGMA_RANGE_REL = 0.000965
SIGMA_FIXED_M = 0.007  # calibration offset (+-0.005 per axis) and 0.01 rounding
SIGMA_ANGLE_RAD = 0.14 * DEG  # between the horizontal (0.148) and vertical (0.1225) sigma
LANDMARK_XYZ_M = np.array([LANDMARKS[n] for n in LANDMARK_NAMES], float)
_I3 = np.eye(3)
_DIAG = np.arange(3)
_I6 = np.eye(6)
_VEE_ROW = np.array([1, 2, 0])
_VEE_COL = np.array([2, 0, 1])


@dataclass(frozen=True)
class VisualFix:
    """Result of one vision cycle (rows without landmarks hold zeros, ``count`` 0)."""

    count: np.ndarray  # (N,) landmarks used
    correction: np.ndarray  # (N, 3, 3) rotation to apply (on the left) to the current estimate
    correction_vec: np.ndarray  # (N, 3) the same as an (approximate, composed) rotation vector
    pos_m: np.ndarray  # (N, 3) torso centre position (team frame)
    pos_sigma_m: np.ndarray  # (N,) 1-sigma position uncertainty (inf if not observable)
    yaw_sigma_rad: np.ndarray  # (N,)


def polar_to_head(pol: np.ndarray, homogeneous: bool = False) -> np.ndarray:
    """(..., 3) polar (d m, h deg + left, v deg + up) -> head-frame vectors (x right, y fwd, z up);
    ``homogeneous`` appends a 1 (shape (..., 4))."""
    d = pol[..., 0]
    ang = np.radians(pol[..., 1:])
    c, s = np.cos(ang), np.sin(ang)
    cv = d * c[..., 1]
    out = np.empty(pol.shape[:-1] + (4 if homogeneous else 3,))
    out[..., 0] = -cv * s[..., 0]
    out[..., 1] = cv * c[..., 0]
    out[..., 2] = d * s[..., 1]
    if homogeneous:
        out[..., 3] = 1.0
    return out


def landmark_vectors(pol: np.ndarray, torso_rot: np.ndarray, head_centre_m: np.ndarray, head_rot: np.ndarray) -> np.ndarray:
    """Landmark vectors (N, K, 3) from the torso centre in world-aligned axes."""
    in_torso = polar_to_head(pol) @ head_rot.swapaxes(-1, -2) + head_centre_m[:, None, :]
    return in_torso @ torso_rot.swapaxes(-1, -2)


def landmark_vectors_from_transform(pol: np.ndarray, torso_rot: np.ndarray, head_to_torso: np.ndarray) -> np.ndarray:
    """``landmark_vectors`` with the head pose as one (N, 4, 4) transform (``HeadGeometry.transform``)."""
    world = torso_rot @ head_to_torso[:, :3, :]  # (N, 3, 4): head frame -> world-aligned, torso origin
    return polar_to_head(pol, homogeneous=True) @ world.swapaxes(-1, -2)


def _vee_antisym(m: np.ndarray) -> np.ndarray:
    """(N, 3, 3) -> (N, 3): the vector a with a_x = m12 - m21, a_y = m20 - m02, a_z = m01 - m10."""
    d = m - m.swapaxes(-1, -2)
    return d[:, _VEE_ROW, _VEE_COL]


def solve_fix(
    seen: np.ndarray, u: np.ndarray, prior_xy_m: np.ndarray, prior_valid: np.ndarray, prior_z_m: np.ndarray,
    landmark_xyz_m: np.ndarray = LANDMARK_XYZ_M, tilt_sigma_rad: float = 3.0 * DEG, iterations: int = 1,
) -> VisualFix:
    """Orientation correction and torso position from landmark vectors ``u`` (N, K, 3).

    ``u`` are the measured landmark vectors from the torso centre rotated into the team
    frame with the current orientation estimate; the model is ``P_k = T + Exp(theta) u_k``.
    ``theta`` (world-frame rotation vector; its z part is the yaw correction, x/y the tilt
    correction) and ``T`` are found by Gauss-Newton with per-landmark covariances of the
    server's noise model (angular noise across the ray, distance noise along it), a prior
    on the tilt correction (``tilt_sigma_rad``), on the torso height (``prior_z_m``, 5 cm)
    and on the planar position (2 m when valid; 5 cm with a single landmark, where the
    position is not observable). ``landmark_xyz_m`` (K, 3) are the landmark positions in the
    wanted frame (world for the left team; x, y negated for the right team's frame).

    The normal equations are summed in closed form: with ``J_k = [skew(v_k), -I]`` and
    ``W_k = w_perp I + (w_par - w_perp) n_k n_k^T`` (``n_k = v_k / |v_k|``, so
    ``skew(v_k) n_k = 0``), ``sum J^T W J = [[sum w_perp (|v|^2 I - v v^T), skew(sum w_perp v)],
    [skew(sum w_perp v)^T, sum W_k]]`` and ``sum J^T W e = [sum (W e) x v, -sum W e]``.
    """
    n = seen.shape[0]
    m = seen.astype(float)
    count = seen.sum(axis=1)
    lm_xy = landmark_xyz_m[:, :2]
    uxy = u[..., :2]
    rho = np.sqrt((uxy * uxy).sum(axis=-1))
    # --- initial guess: weighted 2-D Procrustes (>= 2) else bearing from the prior position
    wp = m / np.maximum(rho, 0.1) ** 2
    wsum = np.maximum(wp.sum(axis=1), 1e-12)
    pc = (wp @ lm_xy) / wsum[:, None]
    uc = (wp[:, None, :] @ uxy)[:, 0] / wsum[:, None]
    du, dp = uxy - uc[:, None], lm_xy[None] - pc[:, None]
    cc = (du * wp[..., None]).swapaxes(-1, -2) @ dp  # (N, 2, 2) weighted cross-covariance
    yaw0 = np.arctan2(cc[:, 0, 1] - cc[:, 1, 0], cc[:, 0, 0] + cc[:, 1, 1])
    c, s = np.cos(yaw0), np.sin(yaw0)
    t_xy = pc - np.stack([c * uc[:, 0] - s * uc[:, 1], s * uc[:, 0] + c * uc[:, 1]], -1)
    single = count == 1
    if single.any():
        k = np.argmax(seen, axis=1)
        rows = np.arange(n)
        d_p = lm_xy[k] - prior_xy_m
        d1 = np.arctan2(d_p[:, 1], d_p[:, 0]) - np.arctan2(uxy[rows, k, 1], uxy[rows, k, 0])
        yaw0 = np.where(single, d1, yaw0)
        t_xy = np.where(single[:, None], prior_xy_m, t_xy)
    # masks times finite constants: the same values as nested np.where, fewer calls
    w_xy = single * (1.0 / 0.05**2) + (prior_valid & ~single) * (1.0 / 2.0**2)
    prior_xy = np.where(prior_valid[:, None] | single[:, None], prior_xy_m, t_xy)
    w_z = 1.0 / 0.05**2
    w_tilt = 1.0 / tilt_sigma_rad**2
    # state x = (theta, T); prior: diagonal weights (H) and gradient weights / means (g)
    rot = rot_z(yaw0)
    x = np.empty((n, 6))
    x[:, :2] = 0.0
    x[:, 2] = yaw0
    x[:, 3:5] = t_xy
    x[:, 5] = prior_z_m
    g_w = np.empty((n, 6))
    g_w[:, :2] = w_tilt
    g_w[:, 2] = 0.0
    g_w[:, 3:5] = w_xy[:, None]
    g_w[:, 5] = w_z
    x_prior = np.zeros((n, 6))
    x_prior[:, 3:5] = prior_xy
    x_prior[:, 5] = prior_z_m
    prior_diag = g_w.copy()
    prior_diag[:, 2] = 1e-9
    prior_diag[:, 3:5] += 1e-9
    prior_h = prior_diag[:, :, None] * _I6
    for _ in range(iterations):
        v = u @ rot.swapaxes(-1, -2)  # (N, K, 3)
        e0 = landmark_xyz_m - x[:, None, 3:] - v
        r = np.sqrt((v * v).sum(axis=-1))
        nv = v / np.maximum(r, 1e-6)[..., None]
        w_perp = m / (SIGMA_ANGLE_RAD * r + SIGMA_FIXED_M) ** 2
        dw = m / (SIGMA_RANGE_REL * r + SIGMA_FIXED_M) ** 2 - w_perp
        vw = v * w_perp[..., None]
        ndw = nv * dw[..., None]
        vt_w_v = vw.swapaxes(-1, -2) @ v  # (N, 3, 3) sum w_perp v v^T
        we = e0 * w_perp[..., None] + ndw * (nv * e0).sum(axis=-1)[..., None]  # W_k e_k
        h = np.empty((n, 6, 6))
        diag = vt_w_v[:, _DIAG, _DIAG].sum(axis=-1)  # sum w_perp |v|^2 (the trace)
        h[:, :3, :3] = diag[:, None, None] * _I3 - vt_w_v
        h[:, :3, 3:] = skew(vw.sum(axis=1))
        h[:, 3:, :3] = h[:, :3, 3:].swapaxes(-1, -2)
        h[:, 3:, 3:] = ndw.swapaxes(-1, -2) @ nv + w_perp.sum(axis=1)[:, None, None] * _I3
        h += prior_h
        g = np.empty((n, 6))
        g[:, :3] = _vee_antisym(we.swapaxes(-1, -2) @ v)  # sum (W e) x v
        g[:, 3:] = -we.sum(axis=1)
        g += g_w * (x - x_prior)
        cov = np.linalg.inv(h)
        step = -(cov @ g[..., None])[..., 0]
        rot = exp_so3(step[:, :3]) @ rot
        x = x + step
    none = count == 0
    pos_sigma = np.where(none | single, np.inf, np.sqrt(np.maximum(cov[:, 3, 3] + cov[:, 4, 4], 0.0)))
    yaw_sigma = np.where(none, np.inf, np.sqrt(np.maximum(cov[:, 2, 2], 0.0)))
    rot = np.where(none[:, None, None], _I3, rot)
    x = np.where(none[:, None], 0.0, x)
    return VisualFix(count, rot, x[:, :3], x[:, 3:], pos_sigma, yaw_sigma)
