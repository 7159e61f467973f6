"""Exactness and CPU check of the vision / World hot-spot rewrites (perception speed-up).

The library's ``simulator.vision`` (line clipping on the lines that need it, four image
edges at once, einsum-free head-frame rotation on (N, K) component arrays, noise and
rounding of the seen lines only), ``World._apply_drag`` (contiguous body rows),
``World._foot_contacts`` with ``sensors.foot_contact_sums`` (one (S, 8) sum block),
``sensors.quat_to_mat`` (nine entries at once), the fast path of ``World._motor_substep``
(slices instead of identity gathers) and ``World.step``/``perceive``/``joint_deg`` must give
bitwise the same results as the implementations they replaced. This script keeps frozen
copies of those implementations (``_ref_*`` below, and ``RefWorld``) and requires, in
several seeded scenarios (the bench's 32 marching NAOs, standing robots that
freeze, robots that fall, types 0-4 with the type-4 toe sensors, a shared field with
players seen, heads sweeping lines across the field-of-view edges, no-noise vision):

* identical ``PerceptionBatch`` arrays (every field, ``.tobytes()``) after every cycle,
* identical physics state (qpos, qvel, qacc, warm start, applied forces, efc forces),
  sensor memory and RNG state (the vision noise draws consume the RNG alike),
* identical ``last_vision`` (every array and the player lists),
* identical ``vision.observe`` / ``vision._lines`` outputs on random heads (anywhere on
  the field, on the lines themselves, any rotation, with and without noise, players,
  ``include_self``) -- it prints how often each clipping case occurred.

It then times the bench scenario (one World of 32 NAOs, ``_march_speeds``, step +
perceive) with the reference and the library in alternating short blocks and prints the
CPU time (``time.process_time``) per robot-cycle, min over the blocks, and the median of
the paired block ratios. Exits 1 on any mismatch.

    .venv/bin/python benchmarks/check_vision_speed_exact.py [--cycles 60] [--frames 600] [--rounds 40] [--no-timing | --timing-only]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import types
from typing import Any

import mujoco
import numpy as np

from agent.constants import GRAVITY_MPS2
from agent.robot import SEEN_PARTS
from simulator import vision
from simulator.bench import _march_speeds
from simulator.field import LANDMARK_POS_M, LINE_SEGMENTS_M, N_LINES
from simulator.physics_config import CYCLE_S
from simulator.sensors import GRAVITY_VEC_MPS2, quat_to_mat
from simulator.vision import (
    _IMG_HALF,
    _IMG_HALF_V,
    _SIGMAS,
    _EPS,
    FOCAL_LENGTH_M,
    HALF_FOV_H_DEG,
    HALF_FOV_V_DEG,
    MIN_DIST_M,
    N_PARTS,
    SIGMA_DIST_PERCENT,
    Players,
)
from simulator.world import VISION_INTERVAL, World, _VISION_KEYS
from agent.perception import PerceptionBatch

# clipping cases seen by the reference _lines (what the random and world checks exercised)
CONTACT_STATS = {"contacts": 0, "foot_geom1": 0, "foot_geom2": 0, "no_efc_row": 0}
CLIP_STATS = {"lines": 0, "seen_whole": 0, "focal_begin": 0, "focal_end": 0, "one_crossing": 0, "two_crossings": 0}


# ====================================================================== reference (frozen)
# simulator/vision.py before the rewrite
def _ref_angles_deg(rel_head: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, y, z = rel_head[..., 0], rel_head[..., 1], rel_head[..., 2]
    h = np.degrees(np.arctan2(y, x)) - 90.0
    h = np.where(h <= -180.0, h + 360.0, h)  # atan2 in (-180, 180] -> h in (-270, 90]
    v = np.degrees(np.arctan2(z, np.hypot(x, y)))
    return h, v


def _ref_in_cone(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (np.abs(h) <= HALF_FOV_H_DEG) & (np.abs(v) <= HALF_FOV_V_DEG)


def _ref_to_head(rel_world: np.ndarray, head_rot: np.ndarray) -> np.ndarray:
    """R^T r for rel_world (N, K, 3), head_rot (N, 3, 3)."""
    return np.einsum("nji,nkj->nki", head_rot, rel_world)


def _ref_apply_noise(pol: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    g = rng.standard_normal(pol.shape)
    out = pol + g * _SIGMAS
    out[..., 0] = pol[..., 0] + g[..., 0] * pol[..., 0] * (SIGMA_DIST_PERCENT / 100.0)
    return out


def _ref_objects(
    obj_world: np.ndarray, head_pos_m: np.ndarray, head_rot: np.ndarray, cal: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Polar (N, K, 3) and visibility (N, K) of point objects (landmarks, ball, parts)."""
    rel = obj_world - head_pos_m[:, None, :]
    dist = np.linalg.norm(rel, axis=-1)  # unperturbed distance is reported
    if cal is not None:
        rel = rel + cal[:, None, :]
    far = np.linalg.norm(rel, axis=-1) > MIN_DIST_M
    h, v = _ref_angles_deg(_ref_to_head(rel, head_rot))
    return np.stack([dist, h, v], axis=-1), far & _ref_in_cone(h, v)


def _ref_seg_cross(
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


def _ref_lines(
    head_pos_m: np.ndarray, head_rot: np.ndarray, cal: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Polar endpoints (N, L, 2, 3) and validity (N, L) of the field lines, server SenseLine."""
    n = head_pos_m.shape[0]
    origin = head_pos_m if cal is None else head_pos_m - cal
    rel_w = LINE_SEGMENTS_M[None].reshape(1, -1, 3) - origin[:, None, :]  # (N, 2L, 3)
    rel = _ref_to_head(rel_w, head_rot).reshape(n, N_LINES, 2, 3)
    b, e = rel[:, :, 0], rel[:, :, 1]
    pts = rel.copy()

    h, v = _ref_angles_deg(rel)
    ok_pt = (np.linalg.norm(rel, axis=-1) > MIN_DIST_M) & _ref_in_cone(h, v)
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
        hit, s = _ref_seg_cross(ep, bp, q0, q1)  # parameter from the end point towards the begin point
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
    _count_clip_cases(need, c1, c2, one, two)  # checker statistics only
    set_b = two | (one & ~see_b)
    set_e = two | (one & see_b)
    pts[:, :, 0] = np.where(set_b[..., None], first, b)
    pts[:, :, 1] = np.where(two[..., None], second, np.where(set_e[..., None], first, e))
    see_b = see_b | set_b
    see_e = see_e | set_e

    h, v = _ref_angles_deg(pts)
    pol = np.stack([np.linalg.norm(pts, axis=-1), h, v], axis=-1)
    return pol, see_b & see_e


def _ref_observe(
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
    pol, seen = _ref_objects(objs, head_pos_m, head_rot, cal)
    lpol, lseen = _ref_lines(head_pos_m, head_rot, cal)

    m = 0 if players is None else len(players.team)
    if m:
        ppos = np.asarray(players.pos_m, dtype=np.float64).reshape(1, m * N_PARTS, 3)
        ppol, pseen = _ref_objects(np.broadcast_to(ppos, (n, m * N_PARTS, 3)), head_pos_m, head_rot, cal)
        ppol, pseen = ppol.reshape(n, m, N_PARTS, 3), pseen.reshape(n, m, N_PARTS)
        if own_index is not None and not include_self:
            own = np.asarray(own_index)
            rows = np.nonzero(own >= 0)[0]
            pseen[rows, own[rows]] = False
    else:
        ppol, pseen = np.zeros((n, 0, N_PARTS, 3)), np.zeros((n, 0, N_PARTS), bool)

    if noise:
        pol = _ref_apply_noise(pol, rng)
        lpol = _ref_apply_noise(lpol, rng)
        if m:
            ppol = _ref_apply_noise(ppol, rng)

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
        out["players"] = _ref_player_lists(players, pseen, ppol) if m else [[] for _ in range(n)]
    return out


def _ref_player_lists(
    players: Players, seen: np.ndarray, pol: np.ndarray
) -> list[list[tuple[str, int, dict[str, tuple[float, float, float]]]]]:
    result: list[list] = [[] for _ in range(seen.shape[0])]
    obs_i, rob_j = np.nonzero(seen.any(axis=2))
    seen_l, pol_l = seen[obs_i, rob_j].tolist(), pol[obs_i, rob_j].tolist()
    for i, j, s_row, p_row in zip(obs_i.tolist(), rob_j.tolist(), seen_l, pol_l):
        parts = {SEEN_PARTS[k]: tuple(p_row[k]) for k in range(N_PARTS) if s_row[k]}
        result[i].append((players.team[j], int(players.unum[j]), parts))
    return result




def _count_clip_cases(need, c1, c2, one, two) -> None:
    CLIP_STATS["lines"] += int(need.size)
    CLIP_STATS["seen_whole"] += int((~need).sum())
    CLIP_STATS["focal_begin"] += int((need & c1).sum())
    CLIP_STATS["focal_end"] += int((need & c2).sum())
    CLIP_STATS["one_crossing"] += int(one.sum())
    CLIP_STATS["two_crossings"] += int(two.sum())


def _count_contacts(foot1, foot2, efc_address) -> None:
    CONTACT_STATS["contacts"] += int(foot1.size)
    CONTACT_STATS["foot_geom1"] += int(foot1.sum())
    CONTACT_STATS["foot_geom2"] += int(foot2.sum())
    CONTACT_STATS["no_efc_row"] += int((efc_address < 0).sum())


REF_VISION = types.SimpleNamespace(observe=_ref_observe, draw_calibration_offset=vision.draw_calibration_offset)


# simulator/sensors.py before the rewrite
def _ref_quat_to_mat(q: np.ndarray) -> np.ndarray:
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


def _ref_accelerometer(v_now_mps: np.ndarray, v_prev_mps: np.ndarray, rot: np.ndarray, dt_s: float) -> np.ndarray:
    """The server's ACC: ``R^T (dv/dt - g)`` in the torso frame, (N, 3) m/s^2.

    ``v_now``/``v_prev`` are torso linear velocities (world) at two consecutive
    pre-physics passes, ``rot`` (N, 3, 3) the torso orientation at the later one.
    """
    a_world = (v_now_mps - v_prev_mps) / dt_s - GRAVITY_VEC_MPS2
    return np.einsum("nji,nj->ni", rot, a_world)


def _ref_reduce_foot_contacts(
    owner: np.ndarray,
    n_owners: int,
    force_w: np.ndarray,
    pos_w: np.ndarray,
    foot_pos_w: np.ndarray,
    foot_rot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sum contact forces per foot sensor.

    ``owner`` (C,) flat sensor index of each contact (robot * S + sensor), ``force_w``
    (C, 3) force acting on the foot (world), ``pos_w`` (C, 3) contact points (world),
    ``foot_pos_w``/``foot_rot`` (C, 3)/(C, 3, 3) pose of the foot body of each contact.
    Returns per owner: force sum in the foot frame (n_owners, 3), force-weighted sum of
    contact points in the foot frame (n_owners, 3), sum of weights (n_owners,), and the
    contact count (n_owners,). Weight = |force|.
    """
    f_local = np.einsum("cji,cj->ci", foot_rot, force_w)
    p_local = np.einsum("cji,cj->ci", foot_rot, pos_w - foot_pos_w)
    wgt = np.sqrt(np.einsum("ci,ci->c", force_w, force_w))
    # one bincount over [f(3), p*w(3), w, 1] per contact
    cols = np.empty((owner.size, 8))
    cols[:, 0:3] = f_local
    cols[:, 3:6] = p_local * wgt[:, None]
    cols[:, 6] = wgt
    cols[:, 7] = 1.0
    idx = (owner[:, None] * 8 + np.arange(8)).ravel()
    acc = np.bincount(idx, cols.ravel(), n_owners * 8).reshape(n_owners, 8)
    return acc[:, 0:3], acc[:, 3:6], acc[:, 6], acc[:, 7]


class RefWorld(World):
    """World with the reference step / motor substep / drag / foot contacts / perceive and vision."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        if self._vision_mod is not None:
            self._vision_mod = REF_VISION

    def _torso_rot_from_q(self) -> np.ndarray:
        return _ref_quat_to_mat(self.data.qpos[self._root_q4])

    def step(self) -> None:
        """Advance every robot by one 0.02 s server cycle."""
        m, d, cfg = self.model, self.data, self.config
        # wake-up: any non-zero command (or a contact from another robot / the ball)
        cmd_nonzero = (self._cmd != 0.0).any(axis=1)
        wake = self.frozen & (cmd_nonzero | self._wake_contact)
        if wake.any():
            self.frozen &= ~wake
            self._idle[wake] = 0
        # pre-physics pass: accelerometer (lags one step), then actuators and drag
        v_now = d.qvel[self._root_v3]
        acc = _ref_accelerometer(v_now, self._v_prev, self._torso_rot_from_q(), CYCLE_S)
        self._v_prev = v_now
        cmd = self._cmd[self._jvalid]
        # drag reads body poses: refresh them so that the physics never depends on whether
        # someone (perception, monitor, a trainer) read poses since the last step
        self._kin()
        self._apply_drag()
        if self._pair_g is not None:
            gf = m.geom_friction[self._pair_g]
            if not np.array_equal(gf, self._pair_f0):  # a trainer changed robot geom friction
                self._pair_f0 = gf.copy()
                mix = np.maximum(gf, m.geom_friction[self._floor_g])
                m.pair_friction[:] = mix[:, [0, 0, 1, 2, 2]]
        frozen_idx = np.nonzero(self.frozen)[0]
        saved = [(d.qpos[slice(*self._q_range[i])].copy()) for i in frozen_idx]
        qpos_before = d.qpos.copy()
        # physics
        n_own = self.n * len(self.layout.force_sensors)
        fsum = np.zeros((n_own, 3))
        psum = np.zeros((n_own, 3))
        wsum = np.zeros(n_own)
        cnt = np.zeros(n_own)
        self._wake_contact[:] = False
        h = cfg.timestep_s
        budget = self._torque_budget()
        mode = cfg.motor_budget
        if mode != "cycle":
            step_budget = self.torque_limit_nm[self._jvalid] * h
            budget = np.zeros_like(step_budget)
        for _ in range(cfg.substeps):
            if mode == "substep":
                budget = step_budget.copy()
            elif mode == "carry":  # unused impulse carries over, never spent ahead
                budget += step_budget
            self._motor_substep(cmd, h, budget)
            if d.ncon:
                self._foot_contacts(fsum, psum, wsum, cnt)
        for i, qs in zip(frozen_idx, saved):
            d.qpos[slice(*self._q_range[i])] = qs
            d.qvel[slice(*self._v_range[i])] = 0.0
        self._guard_divergence(qpos_before)
        self._kin_dirty = True
        # sensors of this cycle
        sl = len(self.layout.force_sensors)
        k = cfg.substeps
        on = (cnt > 0).reshape(self.n, sl) & self._svalid
        f_avg = (fsum / k).reshape(self.n, sl, 3)
        c_avg = (psum / np.maximum(wsum, 1e-12)[:, None]).reshape(self.n, sl, 3)
        if frozen_idx.size:
            live = ~self.frozen
            self._frp_on[live] = on[live]
            self._frp_f[live] = np.where(on[..., None], f_avg, 0.0)[live]
            self._frp_c[live] = np.where(on[..., None], c_avg, 0.0)[live]
            acc[self.frozen] = (0.0, 0.0, GRAVITY_MPS2)
        else:
            self._frp_on[:] = on
            self._frp_f[:] = np.where(on[..., None], f_avg, 0.0)
            self._frp_c[:] = np.where(on[..., None], c_avg, 0.0)
        self._acc = acc
        self.cycle += 1
        self.vision_phase += 1
        if cfg.autodisable:
            self._update_autodisable(cmd_nonzero)

    def _apply_drag(self) -> None:
        """Server drag: F = -c v, T = -c w on every body (robots and ball).

        Uses the body velocities MuJoCo computed at the start of the previous cycle's last
        substep (``cvel``; no extra kinematics pass), i.e. one substep older than the
        server's pre-physics pass -- irrelevant at c = 0.01.

        Set once per cycle (the server's pre-physics pass) in ``xfrc_applied``; zero for
        a robot (or the ball) whose velocities were reset since (``place``)."""
        d = self.data
        b = self._drag_b
        cv = d.cvel[b]
        w = cv[:, :3]
        r = d.xipos[b] - d.subtree_com[self._drag_root]
        out = np.empty((b.size, 6))
        # v = v_c + w x r (cvel is the velocity of the point at the tree's com)
        out[:, 3] = cv[:, 3] + w[:, 1] * r[:, 2] - w[:, 2] * r[:, 1]
        out[:, 4] = cv[:, 4] + w[:, 2] * r[:, 0] - w[:, 0] * r[:, 2]
        out[:, 5] = cv[:, 5] + w[:, 0] * r[:, 1] - w[:, 1] * r[:, 0]
        out[:, 3:] *= self._drag_lin
        np.multiply(w, self._drag_ang, out=out[:, :3])
        f = d.xfrc_applied
        f[b, :3] = -out[:, 3:]
        f[b, 3:] = -out[:, :3]
        if self._drag_skip.any():
            f[b[self._drag_skip[self._drag_robot]]] = 0.0
            self._drag_skip[:] = False

    def _foot_contacts(self, fsum: np.ndarray, psum: np.ndarray, wsum: np.ndarray, cnt: np.ndarray) -> None:
        """Add this substep's foot contact forces (foot frame) to the per-sensor sums."""
        d = self.data
        con = d.contact
        g = con.geom
        o1 = self._geom_owner[g[:, 0]]
        o2 = self._geom_owner[g[:, 1]]
        if not self.independent:
            r1, r2 = self._geom_robot[g[:, 0]], self._geom_robot[g[:, 1]]
            other = (r1 >= 0) & (r2 >= 0) & (r1 != r2) | ((r1 >= 0) & (g[:, 1] == self._ball_g)) | (
                (r2 >= 0) & (g[:, 0] == self._ball_g)
            )
            if other.any():
                self._wake_contact[r1[other & (r1 >= 0)]] = True
                self._wake_contact[r2[other & (r2 >= 0)]] = True
        is1 = o1 >= 0
        sel = np.nonzero(is1 | (o2 >= 0))[0]
        _count_contacts(is1, o2 >= 0, con.efc_address)  # checker statistics only
        if sel.size == 0:
            return
        adr = con.efc_address[sel]
        ok = adr >= 0
        if not ok.all():
            sel, adr = sel[ok], adr[ok]
            if sel.size == 0:
                return
        ef = d.efc_force
        f_c = ef[adr[:, None] + self._ar3]
        frame = con.frame[sel].reshape(-1, 3, 3)
        f_on_g2 = np.einsum("cji,cj->ci", frame, f_c)  # contact frame -> world, force on geom2
        is1 = is1[sel]
        owner = np.where(is1, o1[sel], o2[sel])
        force = np.where(is1[:, None], -f_on_g2, f_on_g2)
        body = self._foot_b_flat[owner]
        f, p, w, c = _ref_reduce_foot_contacts(owner, fsum.shape[0], force, con.pos[sel], d.xpos[body], d.xmat[body].reshape(-1, 3, 3))
        fsum += f
        psum += p
        wsum += w
        cnt += c

    def _motor_substep(self, cmd: np.ndarray, h: float, budget: np.ndarray) -> None:
        """One MuJoCo substep with ODE-like velocity motors.

        Each hinge's motor is an equality row (reference q + v*h, reaches ``v`` within the
        substep). Like ODE's motor row (FMax 10 N*m over a 0.02 s step) a motor may spend at
        most ``torque_limit * cycle`` of impulse per cycle (``budget``, per motor, N*m*s,
        updated in place). A motor whose row would need more than its remaining budget
        is switched off for this substep and applies exactly the remaining budget
        instead (re-solved before integrating, so the limit is never exceeded).
        """
        m, d = self.model, self.data
        ref = d.qpos[self._jq_flat] + cmd * h
        if self._motor_comp is not None:
            ref += self._motor_comp
        m.eq_data[self._eq_flat, 0] = ref
        limit = np.maximum(budget, 0.0) * (1.0 / h)  # N*m allowed in this substep
        active = limit > 0.0
        all_active = bool(active.all())
        if all_active:
            if not self._eq_all_on:
                d.eq_active[self._eq_flat] = 1
                self._eq_all_on = True
        else:
            d.eq_active[self._eq_flat] = active
            self._eq_all_on = False
        if self._sat_applied:
            d.qfrc_applied[self._jv_flat] = 0.0
            self._sat_applied = False
        mujoco.mj_forward(m, d)
        neq = self._eq_flat.size
        if all_active and d.nefc >= neq and d.efc_type[neq - 1] == self._efc_equality:
            # fast path: the motor rows are the first efc rows, in equality-id order
            f = d.efc_force[:neq]
            over = np.abs(f) > limit[self._eq_row_flat]
            if not over.any():
                budget[self._eq_row_flat] -= np.abs(f) * h
                if self._motor_comp is not None:
                    # the soft row reaches aref - R*f: shift the next reference by R*f/k
                    self._motor_comp[self._eq_row_flat] = d.efc_R[:neq] * f * self._motor_k_inv
                self._integrate(m, d)
                return
        if self._motor_comp is not None:
            self._motor_comp[:] = 0.0
        sat_torque = np.zeros_like(cmd)
        eq = self._efc_equality
        applied = d.qfrc_applied.copy()
        for it in range(6):
            if it:
                self._resolve(applied)
            nefc = d.nefc
            rows = np.nonzero(d.efc_type[:nefc] == eq)[0]
            flat = self._eq_to_flat[d.efc_id[rows]]
            f = d.efc_force[rows]
            ok = flat >= 0
            flat, f = flat[ok], f[ok]
            over = np.abs(f) > limit[flat]
            # active set: a switched-off motor whose limit torque would carry the joint past
            # its target speed needs less than the limit -> switch its row back on
            sat = np.nonzero(sat_torque != 0.0)[0]
            back = np.zeros(0, np.int64)
            if sat.size:
                jv = self._jv_flat[sat]
                v_end = d.qvel[jv] + h * d.qacc[jv]
                back = sat[(v_end - cmd[sat]) * np.sign(sat_torque[sat]) > 0.0]
            if not over.any() and back.size == 0:
                break
            if it == 5:
                break
            if back.size:
                sat_torque[back] = 0.0
                active[back] = True
                d.eq_active[self._eq_flat[back]] = 1
                d.qfrc_applied[self._jv_flat[back]] = 0.0
            hit = flat[over]
            sat_torque[hit] = np.sign(f[over]) * limit[hit]
            active[hit] = False
            d.eq_active[self._eq_flat[hit]] = 0
            d.qfrc_applied[self._jv_flat[hit]] = sat_torque[hit]
            self._eq_all_on = False
            self._sat_applied = True
        used = np.zeros_like(cmd)
        used[flat] = np.abs(f)
        used[~active] = np.abs(sat_torque[~active])
        budget -= used * h
        self._integrate(m, d)

    def joint_deg(self) -> np.ndarray:
        """(N, J) joint angles in layout order, deg (unrounded; 0 for missing columns)."""
        out = np.degrees(self.data.qpos[self._jq])
        out[~self._jvalid] = 0.0
        return out

    def perceive(self, players: Any = None, own_index: np.ndarray | None = None) -> PerceptionBatch:
        """The perception of every robot after the last ``step()`` (see class docstring).

        ``players``/``own_index`` are passed to ``simulator.vision.observe`` (shared field);
        the full vision result of the last vision cycle is kept in ``self.last_vision``.
        """
        n = self.n
        b = PerceptionBatch.zeros(n, self.layout)
        b.time_s[:] = round(self.cycle * CYCLE_S, 2)
        b.game_time_s[:] = self.game_time_s
        b.play_mode[:] = self.play_mode
        gyr = np.degrees(self.data.qvel[self._root_v3 + 3])
        gyr[self.frozen] = 0.0
        b.gyro_dps[:] = np.round(gyr, 2)
        b.acc_mps2[:] = np.round(self._acc, 2)
        b.joint_deg[:] = np.round(self.joint_deg(), 2)
        b.force_contact[:] = self._frp_on
        b.force_f_n[:] = np.round(self._frp_f, 2)
        b.force_c_m[:] = np.round(self._frp_c, 2)
        if self._vision_mod is not None:
            see = (self.vision_phase % VISION_INTERVAL) == 0
            if see.any():
                idx = np.nonzero(see)[0]
                self._kin()
                obs = self._vision_mod.observe(
                    self.head_pos_m()[idx],
                    self.head_rotation()[idx],
                    np.broadcast_to(self.ball_pos_m(), (idx.size, 3)),
                    self.rng,
                    self.cal_offset_m[idx],
                    self.vision_noise,
                    players=players,
                    own_index=None if own_index is None else np.asarray(own_index)[idx],
                )
                b.vision[idx] = True
                for key in _VISION_KEYS:
                    getattr(b, key)[idx] = obs[key]
                obs["robots"] = idx
                self.last_vision = obs
        return b



# ====================================================================== comparison
def _same(a: Any, b: Any) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _state(w: World) -> dict[str, Any]:
    d = w.data
    out = {
        "qpos": d.qpos, "qvel": d.qvel, "qacc": d.qacc, "qacc_warmstart": d.qacc_warmstart,
        "qfrc_applied": d.qfrc_applied, "xfrc_applied": d.xfrc_applied, "eq_active": d.eq_active,
        "efc_force": d.efc_force[: d.nefc], "time": np.array(d.time),
        "acc": w._acc, "v_prev": w._v_prev, "frp_f": w._frp_f, "frp_c": w._frp_c, "frp_on": w._frp_on,
        "frozen": w.frozen, "idle": w._idle, "wake_contact": w._wake_contact, "diverged": w.diverged,
        "vision_phase": w.vision_phase, "cmd": w._cmd,
    }
    if w._motor_comp is not None:
        out["motor_comp"] = w._motor_comp
    return out


def _diff_batch(a: PerceptionBatch, b: PerceptionBatch) -> list[str]:
    return [f.name for f in dataclasses.fields(PerceptionBatch) if not _same(getattr(a, f.name), getattr(b, f.name))]


def _diff_vision(a: dict | None, b: dict | None) -> list[str]:
    if a is None or b is None:
        return [] if a is b else ["last_vision"]
    if a.keys() != b.keys():
        return ["last_vision keys"]
    return [k for k in a if not (a[k] == b[k] if k == "players" else _same(a[k], b[k]))]


def _players(w: World) -> tuple[Players, np.ndarray]:
    """Every robot as a seen player, like ``simulator.game`` builds them."""
    parts = np.stack([w.body_pos_m(p) for p in SEEN_PARTS], axis=1)
    return Players(pos_m=parts, team=tuple("AB"[k % 2] for k in range(w.n)), unum=tuple(range(1, w.n + 1))), np.arange(w.n)


def run_pair(name: str, types_: list[int], cycles: int, seed: int, commands, setup=None, independent: bool = True,
             vision_noise: bool = True, with_players: bool = False) -> int:
    """Step a library World and a RefWorld alike; count the cycles with a mismatch."""
    worlds = [cls(types_, independent=independent, seed=seed, vision_noise=vision_noise) for cls in (World, RefWorld)]
    for w in worlds:
        if setup is not None:
            setup(w)
    bad = 0
    for t in range(cycles):
        outs = []
        for w in worlds:
            cmd = commands(t, w)
            if cmd is not None:
                w.set_joint_speeds(cmd)
            w.step()
            if with_players:
                players, own = _players(w)
                outs.append(w.perceive(players=players, own_index=own))
            else:
                outs.append(w.perceive())
        bad_fields = _diff_batch(outs[0], outs[1])
        sa, sb = _state(worlds[0]), _state(worlds[1])
        bad_fields += [k for k in sa if not _same(sa[k], sb[k])]
        if worlds[0].rng.bit_generator.state != worlds[1].rng.bit_generator.state:
            bad_fields.append("rng")
        bad_fields += _diff_vision(worlds[0].last_vision, worlds[1].last_vision)
        if bad_fields:
            bad += 1
            if bad <= 3:
                print(f"  {name}: cycle {t}: MISMATCH in {bad_fields}")
    w = worlds[0]
    print(f"  {name:34s} {w.n:2d} robots x {cycles:3d} cycles: {'ok' if not bad else f'{bad} cycles differ'}"
          f"  (frozen {int(w.frozen.sum())}, fallen {int((w.torso_pos_m()[:, 2] < 0.25).sum())},"
          f" diverged {int(w.diverged.sum())})")
    return bad


def _bench_setup(w: World) -> None:
    for i in range(w.n):
        w.place_facing(i, -14.0 + 0.0 * i, 3.0 * (i % 6) - 7.5, 0.4, 0.0)


def _scatter_setup(seed: int, z: float = 0.4, tilt: bool = False):
    """Robots anywhere on the field, any heading (some tipped over), vision phases staggered."""

    def setup(w: World) -> None:
        r = np.random.default_rng(seed)
        for i in range(w.n):
            w.place_facing(i, r.uniform(-15.5, 15.5), r.uniform(-10.5, 10.5), z, r.uniform(-180, 180))
            if tilt:
                a = w.qpos_range(i)[0]
                q = r.standard_normal(4)
                w.data.qpos[a + 3 : a + 7] = q / np.linalg.norm(q)
            w.vision_phase[i] = i
        w.place_ball(r.uniform(-3, 3, 3) * (1, 1, 0) + (0, 0, 0.042))

    return setup


def _head_sweep(seed: int, amp: float = 1.0):
    """Marching with the head yawing and pitching (hj1/hj2), so lines cross the view edges."""

    def cmds(t: int, w: World) -> np.ndarray:
        jn = w.layout.joint_names
        c = _march_speeds(t, w.n, jn) * amp
        ph = np.arange(w.n) * 0.7 + seed
        c[:, jn.index("hj1")] = 4.0 * np.sin(t * 0.11 + ph)
        c[:, jn.index("hj2")] = 3.0 * np.sin(t * 0.07 + 2 * ph)
        return c

    return cmds


def _random_cmds(seed: int, scale: float):
    """New random joint speeds every 7th cycle (they persist in between)."""

    def cmds(t: int, w: World) -> np.ndarray | None:
        if t % 7:
            return None
        return np.random.default_rng(seed * 1000 + t).uniform(-scale, scale, (w.n, len(w.layout.joint_names)))

    return cmds


def world_checks(cycles: int) -> int:
    march = lambda t, w: _march_speeds(t, w.n, w.layout.joint_names)  # noqa: E731
    still = lambda t, w: None  # noqa: E731
    bad = 0
    bad += run_pair("bench (32 marching, seed 0)", [0] * 32, cycles, 0, march, _bench_setup)
    bad += run_pair("bench, seed 7", [0] * 32, cycles, 7, march, _bench_setup)
    bad += run_pair("standing still (freeze)", [0] * 6, max(cycles, 60), 1, still)
    bad += run_pair("falling (random speeds, tipped)", [0, 1, 2, 3, 4, 0, 1, 2], max(cycles, 120), 2,
                    _random_cmds(2, 6.0), _scatter_setup(2, z=0.45, tilt=True))
    bad += run_pair("types 0-4, toes, marching", [0, 1, 2, 3, 4, 4], cycles, 3, march, _scatter_setup(3))
    bad += run_pair("head sweep, FOV edges", [0] * 16, max(cycles, 90), 4, _head_sweep(4), _scatter_setup(4))
    bad += run_pair("head sweep, no vision noise", [4, 1] * 4, cycles, 5, _head_sweep(5), _scatter_setup(5), vision_noise=False)
    bad += run_pair("shared field, players seen", [0, 1, 2, 3, 4, 0, 4], max(cycles, 90), 6, _head_sweep(6, 0.5),
                    _crowd_setup(6), independent=False, with_players=True)
    bad += run_pair("shared field, robots piled up", [0, 4, 1, 4], max(cycles, 150), 8, _random_cmds(8, 5.0),
                    _pile_setup, independent=False, with_players=True)
    return bad


def _pile_setup(w: World) -> None:
    """Robots dropped onto each other (feet touch other robots: the foot is then geom1 too)."""
    for i in range(w.n):
        w.place_facing(i, 0.18 * (i % 2), 0.3 * (i // 2), 0.4 + 0.25 * i, 90.0 * i)


def _crowd_setup(seed: int):
    """Robots close together around the ball (they see each other, and collide)."""

    def setup(w: World) -> None:
        r = np.random.default_rng(seed)
        for i in range(w.n):
            a = 2 * np.pi * i / w.n
            w.place_facing(i, 1.2 * np.cos(a), 1.2 * np.sin(a), 0.4, np.degrees(a) + 180 + r.uniform(-40, 40))
            w.vision_phase[i] = i
        w.place_ball((0.0, 0.0, 0.042))

    return setup


# ---------------------------------------------------------------------- vision on random heads
def _rand_rot(r: np.random.Generator, n: int) -> np.ndarray:
    q = r.standard_normal((n, 4))
    return quat_to_mat(q / np.linalg.norm(q, axis=1, keepdims=True))


def _level_rot(r: np.random.Generator, n: int) -> np.ndarray:
    """Heads upright, any yaw, pitch within +-70 deg (most lines then touch the view edges)."""
    yaw, pitch = r.uniform(-np.pi, np.pi, n), r.uniform(-1.2, 1.2, n)
    cz, sz, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    rz = np.zeros((n, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = cz, -sz, sz, cz, 1.0
    rx = np.zeros((n, 3, 3))
    rx[:, 0, 0], rx[:, 1, 1], rx[:, 1, 2], rx[:, 2, 1], rx[:, 2, 2] = 1.0, cp, -sp, sp, cp
    return rz @ rx


def vision_checks(frames: int) -> int:
    r = np.random.default_rng(12345)
    segs = LINE_SEGMENTS_M.reshape(-1, 3)
    bad = 0
    for t in range(frames):
        n = int(r.integers(1, 40))
        kind = t % 4
        if kind == 0:  # anywhere, any rotation
            pos = np.column_stack([r.uniform(-17, 17, n), r.uniform(-12, 12, n), r.uniform(-0.3, 1.2, n)])
            rot = _rand_rot(r, n)
        elif kind == 1:  # on / next to line endpoints (lines through the camera, behind it, at 0.1 m)
            pos = segs[r.integers(0, segs.shape[0], n)] + r.choice([0.0, 0.02, 0.1, 0.3], (n, 1)) * r.standard_normal((n, 3))
            rot = _rand_rot(r, n)
        else:  # standing heights, level-ish heads: lines cut by the view edges
            pos = np.column_stack([r.uniform(-15, 15, n), r.uniform(-10, 10, n), r.uniform(0.3, 0.6, n)])
            rot = _level_rot(r, n)
        cal = r.uniform(-0.005, 0.005, (n, 3))
        m = int(r.integers(0, 6))
        players = own = None
        if m:
            base = np.column_stack([r.uniform(-15, 15, m), r.uniform(-10, 10, m), r.uniform(0, 0.5, m)])
            players = Players(pos_m=base[:, None, :] + r.normal(0, 0.3, (m, N_PARTS, 3)),
                              team=tuple("ab"[i % 2] for i in range(m)), unum=tuple(range(1, m + 1)))
            own = r.integers(-1, m, n)
        ball = r.uniform(-10, 10, 3) if t % 2 else r.uniform(-10, 10, (n, 3))
        kw = dict(noise=bool(t % 3), players=players, own_index=own, include_self=bool(t % 5 < 3), player_lists=bool(t % 7))
        ra, rb = np.random.default_rng(t), np.random.default_rng(t)
        a = vision.observe(pos, rot, ball, ra, cal, **kw)
        b = _ref_observe(pos, rot, ball, rb, cal, **kw)
        diff = [] if a.keys() == b.keys() else ["keys"]
        diff += [k for k in b if not (a[k] == b[k] if k == "players" else _same(a[k], b[k]))]
        if ra.bit_generator.state != rb.bit_generator.state:
            diff.append("rng")
        for c in (cal, None):  # the unreported (unseen) rows of _lines too
            la, lb = vision._lines(pos, rot, c), _ref_lines(pos, rot, c)
            if not (_same(la[0], lb[0]) and _same(la[1], lb[1])):
                diff.append("_lines" + ("" if c is not None else " (no cal)"))
        if diff:
            bad += 1
            if bad <= 3:
                print(f"  random frame {t} (n={n}, m={m}, kind {kind}): MISMATCH in {diff}")
    print(f"  {frames} random vision frames: {'ok' if not bad else f'{bad} differ'}")
    return bad


# ---------------------------------------------------------------------- timing
def _bench_world(cls: type) -> tuple[World, Any]:
    w = cls([0] * 32, independent=True, seed=0)
    _bench_setup(w)
    jn = w.layout.joint_names
    state = {"t": 0}

    def run(cycles: int) -> float:
        c0 = time.process_time()
        for _ in range(cycles):
            w.set_joint_speeds(_march_speeds(state["t"], w.n, jn))
            w.step()
            w.perceive()
            state["t"] += 1
        return time.process_time() - c0

    run(5)  # warm-up (first contacts)
    return w, run


def timing(rounds: int, cycles: int) -> None:
    """Reference and library alternate in short blocks (the machine's load changes slowly);
    reports the min over the blocks of each and the median of the paired ratios."""
    (_, run_new), (_, run_ref) = _bench_world(World), _bench_world(RefWorld)
    ref_t, new_t = [], []
    for k in range(rounds):
        pair = ((ref_t, run_ref), (new_t, run_new)) if k % 2 == 0 else ((new_t, run_new), (ref_t, run_ref))
        for times, run in pair:
            times.append(run(cycles) / (cycles * 32))
    ref, new = min(ref_t) * 1e6, min(new_t) * 1e6
    ratio = float(np.median(np.array(new_t) / np.array(ref_t)))
    print(f"bench (1 World, 32 NAOs, march, step+perceive), CPU per robot-cycle, {rounds} alternating blocks of {cycles} cycles:")
    print(f"  reference {ref:7.2f} us   library {new:7.2f} us (min)   {100 * (1 - new / ref):+.1f} % less CPU"
          f" (median of the paired blocks {100 * (1 - ratio):+.1f} %)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=60, help="cycles per world scenario")
    ap.add_argument("--frames", type=int, default=600, help="random vision frames")
    ap.add_argument("--rounds", type=int, default=40, help="timing blocks of each implementation")
    ap.add_argument("--timing-cycles", type=int, default=25, help="cycles per timing block")
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--timing-only", action="store_true", help="skip the checks")
    args = ap.parse_args()
    if args.timing_only:
        timing(args.rounds, args.timing_cycles)
        return 0
    print("vision on random heads:")
    bad = vision_checks(args.frames)
    print("worlds, library vs reference:")
    bad += world_checks(args.cycles)
    print("clipping cases in the reference _lines (lines):", CLIP_STATS)
    print("contacts in the reference _foot_contacts:", CONTACT_STATS)
    if not args.no_timing:
        timing(args.rounds, args.timing_cycles)
    print("RESULT:", "bitwise identical" if not bad else f"{bad} MISMATCHES")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
