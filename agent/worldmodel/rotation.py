"""Batched rotation helpers (leading batch axes everywhere, radians inside)."""

from __future__ import annotations

import numpy as np

_I3 = np.eye(3)
_I4 = np.eye(4)


# skew(v) = v @ _SKEW_BASIS reshaped: one matmul instead of a stack of 9 entries
_SKEW_BASIS = np.array([
    [0, 0, 0, 0, 0, -1, 0, 1, 0],
    [0, 0, 1, 0, 0, 0, -1, 0, 0],
    [0, -1, 0, 1, 0, 0, 0, 0, 0],
], float)


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    return (v @ _SKEW_BASIS).reshape(v.shape[:-1] + (3, 3))


def _sinc_rad(x: np.ndarray) -> np.ndarray:
    """sin(x)/x with the limit 1 at 0 (``np.sinc(x / pi)`` without its Python overhead)."""
    zero = x == 0.0
    return np.sin(x) / (x + zero) + zero


def exp_so3(w_rad: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) -> rotation matrices (N, 3, 3) (Rodrigues, sinc form)."""
    theta = np.sqrt((w_rad * w_rad).sum(axis=-1))
    a = _sinc_rad(theta)[:, None, None]  # sin(t)/t
    h = _sinc_rad(0.5 * theta)
    b = (0.5 * h * h)[:, None, None]  # (1 - cos t)/t^2
    w = skew(w_rad)
    return _I3 + a * w + b * (w @ w)


def homogeneous_rodrigues(kh: np.ndarray, k2h: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """4x4 transforms ``x -> a + Rot(axis, q)(x - a)`` of hinges about anchors ``a``.

    ``kh = [[K, -K a], [0, 0]]`` and ``k2h = [[K^2, -K^2 a], [0, 0]]`` (K = skew(axis)) are
    precomputed per hinge (shape (..., 4, 4)); angles (...,) broadcast against their batch axes."""
    s = np.sin(angle_rad)[..., None, None]
    c = (1.0 - np.cos(angle_rad))[..., None, None]
    return _I4 + s * kh + c * k2h


def hinge_matrices(k: np.ndarray, anchor_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(kh, k2h) of ``homogeneous_rodrigues`` from skew axes (..., 3, 3) and anchors (..., 3)."""
    k2 = k @ k
    kh = np.zeros(k.shape[:-2] + (4, 4))
    k2h = np.zeros(k.shape[:-2] + (4, 4))
    kh[..., :3, :3], kh[..., :3, 3] = k, -(k @ anchor_m[..., None])[..., 0]
    k2h[..., :3, :3], k2h[..., :3, 3] = k2, -(k2 @ anchor_m[..., None])[..., 0]
    return kh, k2h


def chain_product(t: np.ndarray) -> np.ndarray:
    """Ordered product ``t[..., 0, :, :] @ t[..., 1, :, :] @ ...`` over axis -3 in log2(L) matmuls
    (L must be a power of two; pad with identities)."""
    while t.shape[-3] > 1:
        t = t[..., 0::2, :, :] @ t[..., 1::2, :, :]
    return t[..., 0, :, :]


def log_so3(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) -> rotation vectors (N, 3); accurate below ~170 deg."""
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos)
    v = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=-1)
    scale = np.where(theta > 1e-9, theta / np.maximum(2.0 * np.sin(theta), 1e-12), 0.5)
    return v * scale[:, None]


def rot_z(angle_rad: np.ndarray) -> np.ndarray:
    """(N,) -> (N, 3, 3) rotations about +z."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    r = np.zeros(angle_rad.shape + (3, 3))
    r[..., 0, 0] = c
    r[..., 0, 1] = -s
    r[..., 1, 0] = s
    r[..., 1, 1] = c
    r[..., 2, 2] = 1.0
    return r


def wrap_deg(a: np.ndarray | float) -> np.ndarray:
    """Wrap degrees to [-180, 180)."""
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def wrap_rad(a: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def forward_lean_deg(torso_rot: np.ndarray) -> np.ndarray:
    """Forward lean (deg, + = forward) of torso rotations (N, 3, 3), torso -> world: the
    elevation below the horizon of the torso's forward (+y) axis."""
    return lean_from_up_deg(torso_rot[:, 2, :])


def lean_from_up_deg(up_torso: np.ndarray) -> np.ndarray:
    """Forward lean (deg, + = forward) from world up in the torso frame (..., 3), unit: the
    row 2 of the torso -> world rotation (``forward_lean_deg``)."""
    return -np.degrees(np.arcsin(np.clip(np.asarray(up_torso)[..., 1], -1.0, 1.0)))


def tilt_from_gravity(acc: np.ndarray) -> np.ndarray:
    """Smallest rotation (N, 3, 3) torso->world that maps the measured specific force
    (torso frame, +g up at rest) onto world +z; its heading is that of the torso's
    forward axis staying in the vertical plane (no yaw added)."""
    g = acc / np.maximum(np.linalg.norm(acc, axis=-1, keepdims=True), 1e-9)
    # world z expressed in body = g; build body->world with rows (x_w, y_w, z_w) in body coords
    fwd = np.zeros_like(g)
    fwd[:, 1] = 1.0
    y_w = fwd - np.einsum("ni,ni->n", fwd, g)[:, None] * g
    y_w /= np.maximum(np.linalg.norm(y_w, axis=-1, keepdims=True), 1e-9)
    x_w = np.cross(y_w, g)
    # rows of R (torso->world) are the world axes expressed in the torso frame
    r = np.stack([x_w, y_w, g], axis=-2)
    # this R gives heading +90 deg (forward = world +y); rotate so forward = world +x (heading 0)
    return rot_z(np.full(acc.shape[0], -np.pi / 2)) @ r
