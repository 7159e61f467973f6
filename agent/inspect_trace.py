"""Run the parser and the world model over a recorded trace and score the heading.

``inspect_trace(path) -> dict`` backs ``agent inspect TRACE.jsonl --json``. Ground truth
(traces recorded with vision cheats) is used for scoring only, never fed to the world
model: the model sees ``PerceptionBatch`` built from ``Perception.without_cheats()``.

Heading score: the world model's torso heading on every cycle against
``myorien - hj1`` (taken at the last vision cycle and carried forward), on cycles where
the robot is upright (head centre ``mypos`` z > 0.35 m, also carried forward), leaving
out the first 50 cycles and the 50 cycles from each metadata ``teleports`` entry
(``yaw_mae_deg``, ``yaw_p95_deg``). Because the carried-forward reference is up to two
cycles stale while the robot turns, two secondary scores are reported on the same
cycles: ``yaw_vision_*`` (vision cycles only, where the reference is exact) and
``yaw_interp_*`` (reference linearly interpolated between vision cycles), ``yaw_gyroref_*``
(reference carried between vision cycles with the recorded gyro: the truth of the vision
cycle applied to the estimated tilt, propagated like the world model does, R <- R Exp(w dt),
and the closure error at the next vision truth spread linearly; the server's gyro has no
noise, and the 3-cycle closure error is ~0.02 deg mean on these traces, so this is the best
available truth on non-vision cycles) and ``yaw_ref_floor_*``: the gyro-aided truth scored
against the carried-forward one, i.e. what an estimator equal to the true current heading
would get as ``yaw_mae_deg``/``yaw_p95_deg``. Where the robot spins, that floor exceeds
1 deg / 2 deg: the primary score then measures the staleness of the reference, and only an
estimate that holds the last vision heading (worse for the actual current heading) meets it.
Also ``z_mae_m`` (torso height vs mypos minus the head offset, upright vision cycles)
and ``pos_mae_m`` (torso xy).
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any, Callable

import numpy as np

from agent.perception import ForceReading, GameState, Perception, PerceptionBatch, Vision
from agent.robot import get_robot
from agent.trace_file import read_trace
from agent.worldmodel import WorldModel
from agent.worldmodel.rotation import exp_so3, rot_z, wrap_deg

log = logging.getLogger(__name__)

UPRIGHT_HEAD_Z_M = 0.35
SKIP_CYCLES = 50

_NUM = r"(-?[\d.]+(?:e-?\d+)?|nan|-?inf)"
_RE_TIME = re.compile(r"\(time \(now " + _NUM + r"\)\)")
_RE_GS = re.compile(r"\(GS(?: \(unum (\d+)\) \(team (\w+)\))? \(sl (\d+)\) \(sr (\d+)\) \(t " + _NUM + r"\) \(pm (\w+)\)\)")
_RE_GYR = re.compile(r"\(GYR \(n torso\) \(rt " + " ".join([_NUM] * 3) + r"\)\)")
_RE_ACC = re.compile(r"\(ACC \(n torso\) \(a " + " ".join([_NUM] * 3) + r"\)\)")
_RE_HJ = re.compile(r"\(HJ \(n (\w+)\) \(ax " + _NUM + r"\)\)")
_RE_FRP = re.compile(r"\(FRP \(n (\w+)\) \(c " + " ".join([_NUM] * 3) + r"\) \(f " + " ".join([_NUM] * 3) + r"\)\)")
_POL = r"\(pol " + " ".join([_NUM] * 3) + r"\)"
_RE_OBJ = re.compile(r"\((G1L|G2L|G2R|G1R|F1L|F2L|F1R|F2R|B) " + _POL + r"\)")
_RE_LINE = re.compile(r"\(L " + _POL + " " + _POL + r"\)")
_RE_MYPOS = re.compile(r"\(mypos " + " ".join([_NUM] * 3) + r"\)")
_RE_MYORIEN = re.compile(r"\(myorien " + _NUM + r"\)")


def _fallback_parse(text: str) -> Perception:
    """Minimal regex reader (used only until ``agent.protocol.parse_perception`` exists).
    It ignores ``hear`` and the ``P`` groups of seen robots."""
    m = _RE_TIME.search(text)
    if m is None:
        raise ValueError("no (time (now ...)) in message")
    p = Perception(time_s=float(m.group(1)))
    gs = _RE_GS.search(text)
    if gs:
        p.game_state = GameState(int(gs.group(3)), int(gs.group(4)), float(gs.group(5)), gs.group(6),
                                 int(gs.group(1)) if gs.group(1) else None, gs.group(2))
    if (g := _RE_GYR.search(text)):
        p.gyro_dps = tuple(float(x) for x in g.groups())
    if (a := _RE_ACC.search(text)):
        p.acc_mps2 = tuple(float(x) for x in a.groups())
    p.joints_deg = {j.group(1): float(j.group(2)) for j in _RE_HJ.finditer(text)}
    for f in _RE_FRP.finditer(text):
        v = [float(x) for x in f.groups()[1:]]
        p.forces[f.group(1)] = ForceReading(tuple(v[:3]), tuple(v[3:]))
    i = text.find("(See")
    if i >= 0:
        see = text[i:]
        vis = Vision()
        for o in _RE_OBJ.finditer(see):
            vis.objects[o.group(1)] = tuple(float(x) for x in o.groups()[1:])
        for ln in _RE_LINE.finditer(see):
            v = [float(x) for x in ln.groups()]
            vis.lines.append((tuple(v[:3]), tuple(v[3:])))
        if (mp := _RE_MYPOS.search(see)):
            vis.mypos_m = tuple(float(x) for x in mp.groups())
        if (mo := _RE_MYORIEN.search(see)):
            vis.myorien_deg = float(mo.group(1))
        p.vision = vis
    return p


def default_parser() -> Callable[[str], Perception]:
    """The protocol package's ``parse_perception`` when available, else the fallback reader."""
    try:
        from agent.protocol import parse_perception  # type: ignore[attr-defined]
    except ImportError:
        log.debug("agent.protocol.parse_perception not available; using the fallback reader")
        return _fallback_parse
    return parse_perception


def teleport_cycles(meta: dict[str, Any]) -> list[int]:
    """Cycles of the trace metadata's ``teleports`` entries (``"cycle:..., ..."``)."""
    spec = meta.get("teleports") or ""
    return [int(t.split(":")[0]) for t in spec.split(",") if t.strip()]


def _gyro_aided_reference(gt: np.ndarray, vis: np.ndarray, rots: np.ndarray, gyro_dps: np.ndarray,
                          dt_s: np.ndarray) -> np.ndarray:
    """Torso heading truth (deg) on every cycle from the carried-forward one ``gt``: at each
    vision cycle (``vis``) the estimated rotation ``rots`` is turned about the vertical onto the
    true heading and propagated with the gyro (torso frame, deg/s, same cycle, R <- R Exp(w dt));
    the mismatch with the next vision truth is spread linearly over the gap. After the last
    vision cycle the propagation is used as is; before the first the values stay nan."""
    out = np.full(gt.shape, np.nan)
    vi = [int(i) for i in np.flatnonzero(vis & np.isfinite(gt))]
    for a, b in zip(vi, vi[1:] + [len(gt)]):
        out[a] = gt[a]
        r = rots[a]
        r = rot_z(np.array([np.radians(gt[a]) - np.arctan2(r[1, 1], r[0, 1])]))[0] @ r
        prop = []
        for j in range(a + 1, min(b + 1, len(gt))):
            r = r @ exp_so3((gyro_dps[j] * (np.pi / 180.0) * dt_s[j])[None])[0]
            prop.append(np.degrees(np.arctan2(r[1, 1], r[0, 1])))
        if not prop:
            continue
        p = np.array(prop)
        if b < len(gt):
            n = b - a
            closure = wrap_deg(gt[b] - p[-1])
            out[a + 1:b] = wrap_deg(p[:-1] + closure * np.arange(1, n) / n)
        else:
            out[a + 1:b] = p
    return out


def inspect_trace(path: str | Path, parser: Callable[[str], Perception] | None = None) -> dict[str, Any]:
    """Parse every message, run the world model (N=1) and score it against the cheats."""
    parse = parser or default_parser()
    meta, records = read_trace(path)
    robot = get_robot(int(meta.get("robot_type", 0)))
    wm = WorldModel(robot)
    state = wm.initial_state(1)
    hj1 = robot.joint_index("hj1")
    n_parse_errors = n_vision = 0
    est, gt, upright, cycles, z_est, z_gt, pos_err, detected = [], [], [], [], [], [], [], []
    is_vis_gt: list[bool] = []
    rots, gyros, dts = [], [], []  # per scored record, for the gyro-aided reference
    gt_heading = gt_head_z = np.nan
    gt_pos = None
    for k, rec in enumerate(records):
        try:
            perc = parse(rec["recv"])
        except Exception as exc:  # noqa: BLE001 - counted and reported
            n_parse_errors += 1
            log.debug("cycle %s: parse error %s", rec.get("i"), exc)
            continue
        vis = perc.vision
        if vis is not None:
            n_vision += 1
        batch = PerceptionBatch.from_perceptions([perc.without_cheats()], robot)
        state = wm.update(state, batch)
        if state.teleported[0]:
            detected.append(int(rec.get("i", k)))
        fresh = vis is not None and vis.myorien_deg is not None
        if fresh:
            gt_heading = float(wrap_deg(vis.myorien_deg - batch.joint_deg[0, hj1]))
        is_vis_gt.append(fresh)
        if vis is not None and vis.mypos_m is not None:
            centre, _ = wm.head.pose(batch.joint_deg)
            offset = state.torso_rot[0] @ centre[0]
            gt_head_z = vis.mypos_m[2]
            gt_pos = np.array(vis.mypos_m) - offset
            if gt_head_z > UPRIGHT_HEAD_Z_M:
                z_est.append(float(state.z_m[0]))
                z_gt.append(float(gt_pos[2]))
                if state.pos_valid[0]:
                    pos_err.append(float(np.hypot(*(state.pos_xy_m[0] - gt_pos[:2]))))
        cycles.append(int(rec.get("i", k)))
        rots.append(state.torso_rot[0].copy())
        gyros.append(batch.gyro_dps[0].copy())
        dts.append(float(state.dt_s[0]))
        est.append(float(state.heading_deg[0]) if state.heading_valid[0] else np.nan)
        gt.append(gt_heading)
        upright.append(bool(gt_head_z > UPRIGHT_HEAD_Z_M) if np.isfinite(gt_head_z) else False)
    out: dict[str, Any] = {
        "trace": Path(path).name, "robot_type": robot.robot_type, "messages": len(records),
        "parse_errors": n_parse_errors, "vision_messages": n_vision, "teleports_detected": detected,
    }
    gt_a = np.array(gt, float)
    if np.isfinite(gt_a).any():
        cyc = np.array(cycles)
        keep = (cyc >= SKIP_CYCLES) & np.array(upright) & np.isfinite(gt_a)
        for tc in teleport_cycles(meta):
            keep &= ~((cyc >= tc) & (cyc < tc + SKIP_CYCLES))
        est_a = np.array(est, float)
        vis_a = np.array(is_vis_gt)
        # reference for the secondary score: GT linearly interpolated between vision cycles
        gt_interp = np.full_like(gt_a, np.nan)
        vi = np.flatnonzero(vis_a)
        if vi.size >= 2:
            unwrapped = np.degrees(np.unwrap(np.radians(gt_a[vi])))
            gt_interp[vi[0]:vi[-1] + 1] = np.interp(np.arange(vi[0], vi[-1] + 1), vi, unwrapped)

        gt_gyro = _gyro_aided_reference(gt_a, vis_a, np.array(rots), np.array(gyros), np.array(dts))

        def score(ref: np.ndarray, mask: np.ndarray) -> tuple[int, int, float | None, float | None, float | None]:
            m = mask & np.isfinite(ref)
            e = np.abs(wrap_deg(est_a - ref))[m]
            miss = int(np.isnan(e).sum())
            e = np.where(np.isnan(e), 180.0, e)  # a missing estimate on a scored cycle counts as worst
            if not e.size:
                return 0, miss, None, None, None
            return int(m.sum()), miss, float(e.mean()), float(np.percentile(e, 95)), float(e.max())

        n_c, miss, mae, p95, mx = score(gt_a, keep)
        n_v, _, v_mae, v_p95, _ = score(gt_a, keep & vis_a)
        _, _, i_mae, i_p95, _ = score(gt_interp, keep)
        _, _, g_mae, g_p95, _ = score(gt_gyro, keep)
        floor = np.abs(wrap_deg(gt_gyro - gt_a))[keep & np.isfinite(gt_gyro)]
        out.update({
            "yaw_cycles": n_c, "yaw_missing": miss, "yaw_mae_deg": mae, "yaw_p95_deg": p95, "yaw_max_deg": mx,
            "yaw_vision_cycles": n_v, "yaw_vision_mae_deg": v_mae, "yaw_vision_p95_deg": v_p95,
            "yaw_interp_mae_deg": i_mae, "yaw_interp_p95_deg": i_p95,
            "yaw_gyroref_mae_deg": g_mae, "yaw_gyroref_p95_deg": g_p95,
            "yaw_ref_floor_mae_deg": float(floor.mean()) if floor.size else None,
            "yaw_ref_floor_p95_deg": float(np.percentile(floor, 95)) if floor.size else None,
            "z_mae_m": float(np.mean(np.abs(np.subtract(z_est, z_gt)))) if z_est else None,
            "pos_mae_m": float(np.mean(pos_err)) if pos_err else None,
        })
    return out
