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

from agent.perception import LANDMARK_NAMES
from agent.robot import LANDMARKS
from agent.worldmodel.rotation import exp_so3, rot_z, skew

DEG = np.pi / 180.0
SIGMA_RANGE_REL = 0.000965
SIGMA_FIXED_M = 0.007  # calibration offset (+-0.005 per axis) and 0.01 rounding
SIGMA_ANGLE_RAD = 0.14 * DEG  # between the horizontal (0.148) and vertical (0.1225) sigma
LANDMARK_XYZ_M = np.array([LANDMARKS[n] for n in LANDMARK_NAMES], float)
_I3 = np.eye(3)
_I6 = np.eye(6)


@dataclass(frozen=True)
class VisualFix:
    """Result of one vision cycle (rows without landmarks hold zeros, ``count`` 0)."""

    count: np.ndarray  # (N,) landmarks used
    correction: np.ndarray  # (N, 3, 3) rotation to apply (on the left) to the current estimate
    correction_vec: np.ndarray  # (N, 3) the same as an (approximate, composed) rotation vector
    pos_m: np.ndarray  # (N, 3) torso centre position (team frame)
    pos_sigma_m: np.ndarray  # (N,) 1-sigma position uncertainty (inf if not observable)
    yaw_sigma_rad: np.ndarray  # (N,)


def polar_to_head(pol: np.ndarray) -> np.ndarray:
    """(..., 3) polar (d m, h deg + left, v deg + up) -> head-frame vectors (x right, y fwd, z up)."""
    d = pol[..., 0]
    ang = np.radians(pol[..., 1:])
    c, s = np.cos(ang), np.sin(ang)
    cv = d * c[..., 1]
    out = np.empty(pol.shape)
    out[..., 0] = -cv * s[..., 0]
    out[..., 1] = cv * c[..., 0]
    out[..., 2] = d * s[..., 1]
    return out


def landmark_vectors(pol: np.ndarray, torso_rot: np.ndarray, head_centre_m: np.ndarray, head_rot: np.ndarray) -> np.ndarray:
    """Landmark vectors (N, K, 3) from the torso centre in world-aligned axes."""
    in_torso = polar_to_head(pol) @ head_rot.swapaxes(-1, -2) + head_centre_m[:, None, :]
    return in_torso @ torso_rot.swapaxes(-1, -2)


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
    """
    n = seen.shape[0]
    m = seen.astype(float)
    count = seen.sum(axis=1)
    lm_xy = landmark_xyz_m[:, :2]
    uxy = u[..., :2]
    rho = np.sqrt(np.einsum("nki,nki->nk", uxy, uxy))
    beta = np.arctan2(uxy[..., 1], uxy[..., 0])
    # --- initial guess: weighted 2-D Procrustes (>= 2) else bearing from the prior position
    wp = m / np.maximum(rho, 0.1) ** 2
    wsum = np.maximum(wp.sum(axis=1), 1e-12)
    pc = np.einsum("nk,ki->ni", wp, lm_xy) / wsum[:, None]
    uc = np.einsum("nk,nki->ni", wp, uxy) / wsum[:, None]
    du, dp = uxy - uc[:, None], lm_xy[None] - pc[:, None]
    cross = np.einsum("nk,nk->n", wp, du[..., 0] * dp[..., 1] - du[..., 1] * dp[..., 0])
    dot = np.einsum("nk,nk->n", wp, du[..., 0] * dp[..., 0] + du[..., 1] * dp[..., 1])
    yaw0 = np.arctan2(cross, dot)
    c, s = np.cos(yaw0), np.sin(yaw0)
    t_xy = pc - np.stack([c * uc[:, 0] - s * uc[:, 1], s * uc[:, 0] + c * uc[:, 1]], -1)
    single = count == 1
    if single.any():
        k = np.argmax(seen, axis=1)
        d_p = lm_xy[k] - prior_xy_m
        d1 = np.arctan2(d_p[:, 1], d_p[:, 0]) - beta[np.arange(n), k]
        yaw0 = np.where(single, d1, yaw0)
        t_xy = np.where(single[:, None], prior_xy_m, t_xy)
    w_xy = np.where(single, 1.0 / 0.05**2, np.where(prior_valid, 1.0 / 2.0**2, 0.0))
    prior_xy = np.where(prior_valid[:, None] | single[:, None], prior_xy_m, t_xy)
    w_z = 1.0 / 0.05**2
    w_tilt = 1.0 / tilt_sigma_rad**2
    # Gauss-Newton on the rotation correction theta (world frame) and T; J_k = [skew(v_k), -I]
    rot = rot_z(yaw0)
    theta = np.zeros((n, 3))
    theta[:, 2] = yaw0
    t = np.concatenate([t_xy, prior_z_m[:, None]], axis=1)
    prior_diag = np.zeros((n, 6))
    prior_diag[:, :2] = w_tilt
    prior_diag[:, 2] = 1e-9
    prior_diag[:, 3:5] = (w_xy + 1e-9)[:, None]
    prior_diag[:, 5] = w_z
    prior_h = prior_diag[:, :, None] * _I6
    jac = np.zeros((n, u.shape[1], 3, 6))
    jac[..., 3:] = -_I3
    for _ in range(iterations):
        v = u @ rot.swapaxes(-1, -2)  # (N, K, 3)
        e0 = landmark_xyz_m - t[:, None, :] - v
        r = np.sqrt((v * v).sum(axis=-1))
        nv = v / np.maximum(r, 1e-6)[..., None]
        w_perp = m / (SIGMA_ANGLE_RAD * r + SIGMA_FIXED_M) ** 2
        w_par = m / (SIGMA_RANGE_REL * r + SIGMA_FIXED_M) ** 2
        w = w_perp[..., None, None] * _I3 + (w_par - w_perp)[..., None, None] * (nv[..., :, None] * nv[..., None, :])
        jac[..., :3] = skew(v)
        jtw = jac.swapaxes(-1, -2) @ w  # (N, K, 6, 3)
        h = (jtw @ jac).sum(axis=1) + prior_h
        g = (jtw @ e0[..., None]).sum(axis=1)[..., 0]
        g[:, :2] += w_tilt * theta[:, :2]
        g[:, 3:5] += w_xy[:, None] * (t[:, :2] - prior_xy)
        g[:, 5] += w_z * (t[:, 2] - prior_z_m)
        step = -np.linalg.solve(h, g[..., None])[..., 0]
        rot = exp_so3(step[:, :3]) @ rot
        theta = theta + step[:, :3]
        t = t + step[:, 3:]
    cov = np.linalg.inv(h)
    none = count == 0
    pos_sigma = np.where(none | single, np.inf, np.sqrt(np.maximum(cov[:, 3, 3] + cov[:, 4, 4], 0.0)))
    yaw_sigma = np.where(none, np.inf, np.sqrt(np.maximum(cov[:, 2, 2], 0.0)))
    rot = np.where(none[:, None, None], _I3, rot)
    theta = np.where(none[:, None], 0.0, theta)
    return VisualFix(count, rot, theta, np.where(none[:, None], 0.0, t), pos_sigma, yaw_sigma)
