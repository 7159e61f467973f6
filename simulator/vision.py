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
_LINE_SLOT = np.arange(N_LINES)[None, :]  # (1, L) row numbers of PerceptionBatch.line_pol
_LINE_SLOT.setflags(write=False)
_AR2 = np.arange(2)
_AR2.setflags(write=False)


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


def _in_cone(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (np.abs(h) <= HALF_FOV_H_DEG) & (np.abs(v) <= HALF_FOV_V_DEG)


def _to_head_xyz(w: tuple[np.ndarray, np.ndarray, np.ndarray], head_rot: np.ndarray) -> list[np.ndarray]:
    """R^T r for vectors r given by their world components ``w`` (three (N, K) arrays),
    head_rot (N, 3, 3): the three head-frame components.

    Bitwise ``np.einsum("nji,nkj->nki", head_rot, r)`` (which sums
    ``((0 + r0 R0i) + r1 R1i) + r2 R2i``; the trailing ``+ 0.0`` gives the same signed
    zeros as its leading one), with the K axis innermost: a third of the time."""
    out = []
    for i in range(3):
        c = w[0] * head_rot[:, 0, i, None]
        c += w[1] * head_rot[:, 1, i, None]
        c += w[2] * head_rot[:, 2, i, None]
        c += 0.0
        out.append(c)
    return out


def _norm_xyz(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """|(x, y, z)|: ``np.linalg.norm``'s value (it sums the squares in component order)."""
    d = x * x
    d += y * y
    d += z * z
    return np.sqrt(d, out=d)


def _angles_xyz(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Server angles (h, v), deg, of head-frame vectors given by their components."""
    h = np.arctan2(y, x)
    np.degrees(h, out=h)
    h -= 90.0
    wrap = h <= -180.0  # atan2 in (-180, 180] -> h in (-270, 90]
    if wrap.any():
        h[wrap] += 360.0
    v = np.arctan2(z, np.hypot(x, y))
    np.degrees(v, out=v)
    return h, v


def _add_noise(pol: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``pol`` (..., 3) with the standard normal draws ``g`` (same shape) turned into the noise."""
    out = pol + g * _SIGMAS
    out[..., 0] = pol[..., 0] + g[..., 0] * pol[..., 0] * (SIGMA_DIST_PERCENT / 100.0)
    return out


def _apply_noise(pol: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return _add_noise(pol, rng.standard_normal(pol.shape))


def _objects(
    obj_world: np.ndarray, head_pos_m: np.ndarray, head_rot: np.ndarray, cal: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Polar (N, K, 3) and visibility (N, K) of point objects (landmarks, ball, parts)."""
    rel = [obj_world[..., j] - head_pos_m[:, j, None] for j in range(3)]  # (N, K) components
    dist = _norm_xyz(*rel)  # unperturbed distance is reported
    if cal is not None:
        rel = [rel[j] + cal[:, j, None] for j in range(3)]
        far = _norm_xyz(*rel) > MIN_DIST_M
    else:
        far = dist > MIN_DIST_M
    h, v = _angles_xyz(*_to_head_xyz(rel, head_rot))
    return np.stack([dist, h, v], axis=-1), far & _in_cone(h, v)


_LINE_PTS_T = np.ascontiguousarray(LINE_SEGMENTS_M.reshape(2 * N_LINES, 3).T)  # (3, 2L) endpoint coordinates
# image-rectangle edges in the server's order top, bottom, left, right: corner q0, direction
# q1 - q0, and per edge the image axis that is fixed along it (ax) with the matching 3-D axis (c)
_EDGES = (
    ((-_IMG_HALF, _IMG_HALF_V), (_IMG_HALF, _IMG_HALF_V)),
    ((-_IMG_HALF, -_IMG_HALF_V), (_IMG_HALF, -_IMG_HALF_V)),
    ((-_IMG_HALF, _IMG_HALF_V), (-_IMG_HALF, -_IMG_HALF_V)),
    ((_IMG_HALF, _IMG_HALF_V), (_IMG_HALF, -_IMG_HALF_V)),
)
_EDGE_Q0X = np.array([q0[0] for q0, _ in _EDGES])
_EDGE_Q0Y = np.array([q0[1] for q0, _ in _EDGES])
_EDGE_DX = np.array([q1[0] - q0[0] for q0, q1 in _EDGES])
_EDGE_DY = np.array([q1[1] - q0[1] for q0, q1 in _EDGES])
_EDGE_AX = np.array([0 if q0[0] == q1[0] else 1 for q0, q1 in _EDGES])  # image axis fixed along the edge
_EDGE_C = np.where(_EDGE_AX == 0, 0, 2)  # head-frame axis of that image axis
for _a in (_LINE_PTS_T, _EDGE_Q0X, _EDGE_Q0Y, _EDGE_DX, _EDGE_DY, _EDGE_AX, _EDGE_C):
    _a.setflags(write=False)
del _a


def _clip_lines(be: np.ndarray, see_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SenseLine's clipping of K lines that are not seen whole: head-frame endpoints
    ``be`` (K, 2, 3) (begin, end), ``see_b`` (K,) whether the begin point passed the cone test.

    Returns the endpoints (K, 2, 3) with the crossings put in and which of them a
    crossing replaced (K, 2). Both endpoints and the four image edges are array axes;
    the arithmetic per endpoint and edge is the server's term by term (bitwise equal to
    the former per-edge loop: checked against a frozen copy of it, commit 8e2933e's
    ``benchmarks/check_vision_speed_exact.py``)."""
    f = FOCAL_LENGTH_M
    # an endpoint behind the plane y = f while the other one is not moves onto the plane
    y = be[:, :, 1]
    yo = y[:, ::-1]  # the other endpoint's
    on = (y < f) & (yo >= f)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(on, (f - yo) / np.where(on, y - yo, 1.0), 0.0)
    other = be[:, ::-1]
    be3 = np.where(on[..., None], other + (be - other) * t[..., None], be)
    y3 = be3[:, :, 1]
    front = (y3[:, 0] > 0) & (y3[:, 1] > 0)
    img = be3[:, :, 0::2] * (f / np.where(front[:, None], y3, 1.0))[..., None]  # image points (x, z)
    bp, ep = img[:, 0], img[:, 1]
    b3, e3 = be3[:, 0], be3[:, 1]
    # crossings of the image segment ep -> bp with each edge q0 -> q1: (K, 4)
    d = bp - ep
    d0, d1 = d[:, 0:1], d[:, 1:2]
    den = d0 * _EDGE_DY - d1 * _EDGE_DX
    ok = np.abs(den) > _EPS
    den_safe = np.where(ok, den, 1.0)
    wx = _EDGE_Q0X - ep[:, 0:1]
    wy = _EDGE_Q0Y - ep[:, 1:2]
    s = (wx * _EDGE_DY - wy * _EDGE_DX) / den_safe  # along ep -> bp
    u = (wx * d1 - wy * d0) / den_safe  # along the edge
    hit = ok & (s >= -_EPS) & (s <= 1 + _EPS) & (u >= -_EPS) & (u <= 1 + _EPS) & front[:, None]
    np.clip(s, 0.0, 1.0, out=s)
    # 3-D point on e3 -> b3 that projects onto the crossing: solve along the edge's fixed image axis
    k = (ep[:, _EDGE_AX] + d[:, _EDGE_AX] * s) / f
    dvec = b3 - e3
    den3 = dvec[:, _EDGE_C] - k * dvec[:, 1:2]
    big = np.abs(den3) > _EPS
    s3 = np.where(big, (k * e3[:, 1:2] - e3[:, _EDGE_C]) / np.where(big, den3, 1.0), s)
    x3 = e3[:, None, :] + dvec[:, None, :] * np.clip(s3, 0.0, 1.0)[..., None]  # (K, 4, 3)
    # the first two crossings in edge order: two replace both endpoints, one replaces the
    # endpoint that failed the cone test (the end point when both failed)
    cum = np.cumsum(hit, axis=1)
    rows = np.arange(be.shape[0])
    first = x3[rows, np.argmax(hit & (cum == 1), axis=1)]
    n_hit = cum[:, -1]
    two = n_hit >= 2
    put = np.empty(y.shape, bool)
    np.logical_or(two, (n_hit == 1) & ~see_b, out=put[:, 0])
    np.logical_or(two, (n_hit == 1) & see_b, out=put[:, 1])
    cross = np.empty(be.shape)
    cross[:, 0] = first
    cross[:, 1] = np.where(two[:, None], x3[rows, np.argmax(hit & (cum == 2), axis=1)], first)
    return np.where(put[..., None], cross, be), put


def _lines(
    head_pos_m: np.ndarray, head_rot: np.ndarray, cal: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Polar endpoints (N, L, 2, 3) and validity (N, L) of the field lines, server SenseLine.

    Lines seen whole keep their endpoints; only the others go through :func:`_clip_lines`,
    and only endpoints that a crossing replaced get their polar coordinates recomputed."""
    n = head_pos_m.shape[0]
    origin = head_pos_m if cal is None else head_pos_m - cal
    # endpoint coordinates as (N, 2L) arrays, endpoints innermost
    xyz = _to_head_xyz([_LINE_PTS_T[j] - origin[:, j, None] for j in range(3)], head_rot)
    d = _norm_xyz(*xyz)
    h, v = _angles_xyz(*xyz)
    pol = np.stack([d, h, v], axis=-1).reshape(n, N_LINES, 2, 3)
    ok_pt = ((d > MIN_DIST_M) & _in_cone(h, v)).reshape(n, N_LINES, 2)
    valid = ok_pt[..., 0] & ok_pt[..., 1]
    idx = np.flatnonzero(~valid)
    if idx.size:
        ok_l = ok_pt.reshape(-1, 2)[idx]
        pts = (2 * idx)[:, None] + _AR2  # flat endpoint numbers of those lines
        x, y, z = xyz
        be = np.stack([x.reshape(-1)[pts], y.reshape(-1)[pts], z.reshape(-1)[pts]], axis=-1)
        new, put = _clip_lines(be, ok_l[:, 0])
        ok_l |= put
        valid.reshape(-1)[idx] = ok_l[:, 0] & ok_l[:, 1]
        row, end = np.nonzero(put)
        if row.size:
            p = new[row, end]
            x, y, z = p[:, 0], p[:, 1], p[:, 2]
            pol.reshape(-1, 2, 3)[idx[row], end] = np.stack([_norm_xyz(x, y, z), *_angles_xyz(x, y, z)], axis=-1)
    return pol, valid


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

    # only seen lines are reported: noise and rounding for those rows only (the RNG still
    # draws for every line, in the same order)
    lsel = lpol[lseen]
    if noise:
        pol = _apply_noise(pol, rng)
        lsel = _add_noise(lsel, rng.standard_normal(lpol.shape)[lseen])
        if m:
            ppol = _apply_noise(ppol, rng)

    pol = np.where(seen[..., None], np.round(pol, 2), 0.0)
    ppol = np.where(pseen[..., None], np.round(ppol, 2), 0.0)

    # pack visible lines to the front, keeping field order
    count = lseen.sum(axis=1)
    packed = np.zeros(lpol.shape)
    packed[_LINE_SLOT < count[:, None]] = np.round(lsel, 2)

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
