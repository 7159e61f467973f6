"""The RestrictedVisionPerceptor of rcssserver3d 0.7.1 (dynamic axis mode), batched over robots.

Pure numpy, no state: the caller owns the RNG and each robot's calibration offset
(:func:`draw_calibration_offset`, drawn once per robot like the server does per perceptor).

Head frame: x right, y forward (optical axis), z up; ``head_rot`` maps head to world
(``world = R @ head``). For a relative vector r in the head frame the server reports
``h = atan2(r_y, r_x) - 90`` (normalised to ±180, positive to the left) and
``v = atan2(r_z, |r_xy|)``; objects with |h| > 60 or |v| > 60 or at <= 0.1 m are dropped.

Noise model (server AddNoise = true): d += d·N(0, 0.0965)/100, h += N(0, 0.1480°),
v += N(0, 0.1225°), and a constant per-robot offset (world frame) added to the
object-minus-head vector before rotation. Landmarks, ball and robot parts keep the
distance of the *unperturbed* vector (the offset only moves the angles and the 0.1 m
test); line endpoints use the perturbed vector for everything. ``noise=False`` is the
server's AddNoise = false: no random noise and no offset. Output is rounded to 2 decimals.

Lines follow the server's SenseLine: an endpoint that fails the cone test triggers
clipping (first against the plane y = 0.1 m in front of the camera, then in the
image plane at focal length 0.1 against the rectangle ±tan60·0.1 in x and z); the
3-D point on the segment that projects onto each crossing replaces the endpoint
(two crossings replace both, in edge order top, bottom, left, right). Clipped points
are accepted without a second cone test, as in the server.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.robot import SEEN_PARTS
from simulator.field import LANDMARK_POS_M, LINE_SEGMENTS_M, N_LINES

SIGMA_DIST_PERCENT = 0.0965
SIGMA_H_DEG = 0.1480  # server's sigma_theta (horizontal)
SIGMA_V_DEG = 0.1225  # server's sigma_phi (vertical)
CAL_ERROR_ABS_M = 0.005
HALF_FOV_H_DEG = 60.0
HALF_FOV_V_DEG = 60.0
MIN_DIST_M = 0.1
FOCAL_LENGTH_M = 0.1
N_PARTS = len(SEEN_PARTS)
_SIGMAS = np.array([0.0, SIGMA_H_DEG, SIGMA_V_DEG])  # distance noise is relative, handled apart
_IMG_HALF = float(np.tan(np.radians(HALF_FOV_H_DEG)) * FOCAL_LENGTH_M)
_IMG_HALF_V = float(np.tan(np.radians(HALF_FOV_V_DEG)) * FOCAL_LENGTH_M)
_EPS = 1e-9


@dataclass(frozen=True)
class Players:
    """Robots that can be seen: body-part centres in the world frame.

    ``pos_m`` (M, 5, 3) in SEEN_PARTS order (head, rlowerarm, llowerarm, rfoot, lfoot);
    ``team`` M team names as the server prints them; ``unum`` M uniform numbers.
    Robots without a team must not be listed (the server does not report them).
    """

    pos_m: np.ndarray
    team: tuple[str, ...]
    unum: tuple[int, ...]


def draw_calibration_offset(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) per-perceptor calibration offsets, each component U(-0.005, 0.005) m."""
    return rng.uniform(-CAL_ERROR_ABS_M, CAL_ERROR_ABS_M, size=(n, 3))


def _angles_deg(rel_head: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, y, z = rel_head[..., 0], rel_head[..., 1], rel_head[..., 2]
    h = np.degrees(np.arctan2(y, x)) - 90.0
    h = np.where(h <= -180.0, h + 360.0, h)  # atan2 in (-180, 180] -> h in (-270, 90]
    v = np.degrees(np.arctan2(z, np.hypot(x, y)))
    return h, v


def _in_cone(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (np.abs(h) <= HALF_FOV_H_DEG) & (np.abs(v) <= HALF_FOV_V_DEG)


def _to_head(rel_world: np.ndarray, head_rot: np.ndarray) -> np.ndarray:
    """R^T r for rel_world (N, K, 3), head_rot (N, 3, 3)."""
    return np.einsum("nji,nkj->nki", head_rot, rel_world)


def _apply_noise(pol: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    g = rng.standard_normal(pol.shape)
    out = pol + g * _SIGMAS
    out[..., 0] = pol[..., 0] + g[..., 0] * pol[..., 0] * (SIGMA_DIST_PERCENT / 100.0)
    return out


def _objects(
    obj_world: np.ndarray, head_pos_m: np.ndarray, head_rot: np.ndarray, cal: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Polar (N, K, 3) and visibility (N, K) of point objects (landmarks, ball, parts)."""
    rel = obj_world - head_pos_m[:, None, :]
    dist = np.linalg.norm(rel, axis=-1)  # unperturbed distance is reported
    if cal is not None:
        rel = rel + cal[:, None, :]
    far = np.linalg.norm(rel, axis=-1) > MIN_DIST_M
    h, v = _angles_deg(_to_head(rel, head_rot))
    return np.stack([dist, h, v], axis=-1), far & _in_cone(h, v)


def _seg_cross(
    p0: np.ndarray, p1: np.ndarray, q0: tuple[float, float], q1: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Intersection of image segments p0-p1 (..., 2) with the edge q0-q1 (inclusive bounds).

    Returns (hit, s) where s is the parameter along p0 -> p1 of the crossing.
    """
    d = p1 - p0
    e = (q1[0] - q0[0], q1[1] - q0[1])
    den = d[..., 0] * e[1] - d[..., 1] * e[0]
    ok = np.abs(den) > _EPS
    den_safe = np.where(ok, den, 1.0)
    wx, wy = q0[0] - p0[..., 0], q0[1] - p0[..., 1]
    s = (wx * e[1] - wy * e[0]) / den_safe  # along p
    u = (wx * d[..., 1] - wy * d[..., 0]) / den_safe  # along the edge
    hit = ok & (s >= -_EPS) & (s <= 1 + _EPS) & (u >= -_EPS) & (u <= 1 + _EPS)
    return hit, np.clip(s, 0.0, 1.0)


def _lines(
    head_pos_m: np.ndarray, head_rot: np.ndarray, cal: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Polar endpoints (N, L, 2, 3) and validity (N, L) of the field lines, server SenseLine."""
    n = head_pos_m.shape[0]
    origin = head_pos_m if cal is None else head_pos_m - cal
    rel_w = LINE_SEGMENTS_M[None].reshape(1, -1, 3) - origin[:, None, :]  # (N, 2L, 3)
    rel = _to_head(rel_w, head_rot).reshape(n, N_LINES, 2, 3)
    b, e = rel[:, :, 0], rel[:, :, 1]
    pts = rel.copy()

    h, v = _angles_deg(rel)
    ok_pt = (np.linalg.norm(rel, axis=-1) > MIN_DIST_M) & _in_cone(h, v)
    see_b, see_e = ok_pt[..., 0].copy(), ok_pt[..., 1].copy()
    need = ~(see_b & see_e)

    f = FOCAL_LENGTH_M
    by, ey = b[..., 1], e[..., 1]
    c1 = (by < f) & (ey >= f)
    c2 = ~c1 & (ey < f) & (by >= f)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(c1, (f - ey) / np.where(c1, by - ey, 1.0), 0.0)
        t2 = np.where(c2, (f - by) / np.where(c2, ey - by, 1.0), 0.0)
    b3 = np.where(c1[..., None], e + (b - e) * t1[..., None], b)
    e3 = np.where(c2[..., None], b + (e - b) * t2[..., None], e)
    front = need & (b3[..., 1] > 0) & (e3[..., 1] > 0)

    by3 = np.where(front, b3[..., 1], 1.0)
    ey3 = np.where(front, e3[..., 1], 1.0)
    bp = np.stack([b3[..., 0], b3[..., 2]], axis=-1) * (f / by3)[..., None]
    ep = np.stack([e3[..., 0], e3[..., 2]], axis=-1) * (f / ey3)[..., None]
    X, Z = _IMG_HALF, _IMG_HALF_V
    edges = (((-X, Z), (X, Z)), ((-X, -Z), (X, -Z)), ((-X, Z), (-X, -Z)), ((X, Z), (X, -Z)))

    n_hit = np.zeros(b.shape[:-1], np.int64)
    first = np.zeros_like(b)
    second = np.zeros_like(b)
    for q0, q1 in edges:
        hit, s = _seg_cross(ep, bp, q0, q1)  # parameter from the end point towards the begin point
        ip = ep + (bp - ep) * s[..., None]
        # 3-D point on e3 -> b3 that projects onto ip: solve along the edge's fixed image axis
        ax = 0 if q0[0] == q1[0] else 1
        c = 0 if ax == 0 else 2
        k = ip[..., ax] / f
        dvec = b3 - e3
        den = dvec[..., c] - k * dvec[..., 1]
        s3 = np.where(np.abs(den) > _EPS, (k * e3[..., 1] - e3[..., c]) / np.where(np.abs(den) > _EPS, den, 1.0), s)
        x3 = e3 + dvec * np.clip(s3, 0.0, 1.0)[..., None]
        hit = hit & front & (n_hit < 2)
        put1 = hit & (n_hit == 0)
        put2 = hit & (n_hit == 1)
        first = np.where(put1[..., None], x3, first)
        second = np.where(put2[..., None], x3, second)
        n_hit = n_hit + hit

    two = n_hit == 2
    one = n_hit == 1
    set_b = two | (one & ~see_b)
    set_e = two | (one & see_b)
    pts[:, :, 0] = np.where(set_b[..., None], first, b)
    pts[:, :, 1] = np.where(two[..., None], second, np.where(set_e[..., None], first, e))
    see_b = see_b | set_b
    see_e = see_e | set_e

    h, v = _angles_deg(pts)
    pol = np.stack([np.linalg.norm(pts, axis=-1), h, v], axis=-1)
    return pol, see_b & see_e


def observe(
    head_pos_m: np.ndarray,
    head_rot: np.ndarray,
    ball_pos_m: np.ndarray,
    rng: np.random.Generator,
    cal_offset_m: np.ndarray,
    noise: bool = True,
    players: Players | None = None,
    own_index: np.ndarray | None = None,
    include_self: bool = True,
    player_lists: bool = True,
) -> dict[str, Any]:
    """One vision frame for N robots.

    Inputs: ``head_pos_m`` (N, 3) head centres, ``head_rot`` (N, 3, 3) world-from-head,
    ``ball_pos_m`` (N, 3) or (3,), ``cal_offset_m`` (N, 3). ``own_index`` (N,) gives each
    observer's row in ``players`` (-1: none); with ``include_self`` (server behaviour) a robot
    sees its own parts too (head is always dropped by the 0.1 m rule), otherwise they are skipped.

    Returns the PerceptionBatch vision fields ``landmark_seen`` (N, 8), ``landmark_pol``
    (N, 8, 3), ``ball_seen`` (N,), ``ball_pol`` (N, 3), ``line_count`` (N,) int16,
    ``line_pol`` (N, 21, 2, 3) (seen lines packed first, in field order, rest zero), plus
    ``player_seen`` (N, M, 5), ``player_pol`` (N, M, 5, 3) and ``players``: per observer a
    list of ``(team, unum, {part: (d, h, v)})`` for robots with at least one visible part.
    ``player_lists=False`` skips building ``players`` (Python objects; the arrays stay).
    Unseen entries are zero. Values are rounded to 2 decimals. The RNG is consumed by a
    fixed amount per call (for a given N and M), whatever is visible.
    """
    head_pos_m = np.asarray(head_pos_m, dtype=np.float64)
    head_rot = np.asarray(head_rot, dtype=np.float64)
    n = head_pos_m.shape[0]
    ball = np.broadcast_to(np.asarray(ball_pos_m, dtype=np.float64), (n, 3))
    cal = np.asarray(cal_offset_m, dtype=np.float64) if noise else None

    objs = np.concatenate([np.broadcast_to(LANDMARK_POS_M, (n, 8, 3)), ball[:, None, :]], axis=1)
    pol, seen = _objects(objs, head_pos_m, head_rot, cal)
    lpol, lseen = _lines(head_pos_m, head_rot, cal)

    m = 0 if players is None else len(players.team)
    if m:
        ppos = np.asarray(players.pos_m, dtype=np.float64).reshape(1, m * N_PARTS, 3)
        ppol, pseen = _objects(np.broadcast_to(ppos, (n, m * N_PARTS, 3)), head_pos_m, head_rot, cal)
        ppol, pseen = ppol.reshape(n, m, N_PARTS, 3), pseen.reshape(n, m, N_PARTS)
        if own_index is not None and not include_self:
            own = np.asarray(own_index)
            rows = np.nonzero(own >= 0)[0]
            pseen[rows, own[rows]] = False
    else:
        ppol, pseen = np.zeros((n, 0, N_PARTS, 3)), np.zeros((n, 0, N_PARTS), bool)

    if noise:
        pol = _apply_noise(pol, rng)
        lpol = _apply_noise(lpol, rng)
        if m:
            ppol = _apply_noise(ppol, rng)

    pol = np.where(seen[..., None], np.round(pol, 2), 0.0)
    ppol = np.where(pseen[..., None], np.round(ppol, 2), 0.0)
    lpol = np.round(lpol, 2)

    # pack visible lines to the front, keeping field order
    order = np.argsort(~lseen, axis=1, kind="stable")
    packed = np.take_along_axis(lpol, order[:, :, None, None], axis=1)
    count = lseen.sum(axis=1)
    packed[np.arange(N_LINES)[None, :] >= count[:, None]] = 0.0

    out: dict[str, Any] = {
        "landmark_seen": seen[:, :8],
        "landmark_pol": pol[:, :8],
        "ball_seen": seen[:, 8],
        "ball_pol": pol[:, 8],
        "line_count": count.astype(np.int16),
        "line_pol": packed,
        "player_seen": pseen,
        "player_pol": ppol,
    }
    if player_lists:
        out["players"] = _player_lists(players, pseen, ppol) if m else [[] for _ in range(n)]
    return out


def _player_lists(
    players: Players, seen: np.ndarray, pol: np.ndarray
) -> list[list[tuple[str, int, dict[str, tuple[float, float, float]]]]]:
    result: list[list] = [[] for _ in range(seen.shape[0])]
    obs_i, rob_j = np.nonzero(seen.any(axis=2))
    seen_l, pol_l = seen[obs_i, rob_j].tolist(), pol[obs_i, rob_j].tolist()
    for i, j, s_row, p_row in zip(obs_i.tolist(), rob_j.tolist(), seen_l, pol_l):
        parts = {SEEN_PARTS[k]: tuple(p_row[k]) for k in range(N_PARTS) if s_row[k]}
        result[i].append((players.team[j], int(players.unum[j]), parts))
    return result


def cheats(
    head_pos_m: np.ndarray, head_rot: np.ndarray, ball_pos_m: np.ndarray, team_sign: np.ndarray | float
) -> dict[str, np.ndarray]:
    """The server's optional ``mypos``/``myorien``/``ballpos`` (team frame, 2 decimals).

    ``team_sign`` +1 for the left team, -1 for the right team (x, y negated). ``myorien`` is
    the heading of the head's forward (+y) axis, degrees in (-180, 180].
    """
    head_pos_m = np.asarray(head_pos_m, dtype=np.float64)
    n = head_pos_m.shape[0]
    s = np.broadcast_to(np.asarray(team_sign, dtype=np.float64), (n,))
    flip = np.stack([s, s, np.ones(n)], axis=-1)
    fwd = np.asarray(head_rot, dtype=np.float64)[:, :, 1] * flip
    ball = np.broadcast_to(np.asarray(ball_pos_m, dtype=np.float64), (n, 3))
    return {
        "mypos": np.round(head_pos_m * flip, 2),
        "myorien": np.round(np.degrees(np.arctan2(fwd[:, 1], fwd[:, 0])), 2),
        "ballpos": np.round(ball * flip, 2),
    }
