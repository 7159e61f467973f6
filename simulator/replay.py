"""Open-loop replay of a real-server recording (``shared/traces/*.jsonl``) in the World.

The recorded ``send`` strings are fed cycle by cycle with the real timing and the
simulated perceptions are compared with the recorded ones (:func:`run_replay`).

Timing (reference §3.2): ``recv`` of line n is the state after physics step n-1; the reply
``send`` n first acts in physics step n+1. So physics step k runs with the commands of
``send`` k-1, and the perception after step k is compared with ``recv`` k+1.

Placement: the trainer ``move`` from the metadata (re-sent for 5 cycles) and the
``teleports`` reach the robot at cycles the recording shows but the metadata does not
(the monitor port is served every other cycle), so the cycles at which the robot was
moved are read from the trace itself: the first message without foot contact marks the
first move, and further velocity resets during the drop show as ACC z near 9.81 or
19.6 (instead of ~0 in free fall). BeforeKickOff rule: after a step in which the robot
reaches into x > 0, it is moved (x only, velocities zeroed) back to the x that the
recording shows afterwards (the server draws it in [-4.4, -2.2]); a trainer move in the
same cycle wins.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agent.robot import nao
from agent.trace_file import TraceError, read_trace
from simulator.physics_config import DEFAULT_PHYSICS, PhysicsConfig, config_hash
from simulator.world import World

log = logging.getLogger(__name__)

FALL_HEAD_Z_M = 0.35
_RE_NUM = r"(-?[\d.]+(?:e-?\d+)?)"
_RE_HJ = re.compile(r"\(HJ \(n (\w+)\) \(ax " + _RE_NUM + r"\)\)")
_RE_FRP = re.compile(r"\(FRP \(n (\w+)\) \(c ([^)]*)\) \(f ([^)]*)\)\)")
_RE_GYR = re.compile(r"\(GYR \(n torso\) \(rt ([^)]*)\)\)")
_RE_ACC = re.compile(r"\(ACC \(n torso\) \(a ([^)]*)\)\)")
_RE_MYPOS = re.compile(r"\(mypos ([^)]*)\)")
_RE_MYORIEN = re.compile(r"\(myorien " + _RE_NUM + r"\)")
_RE_CMD = re.compile(r"\((\w+) " + _RE_NUM + r"\)")
_RE_MOVE = re.compile(r"\(move " + r" ".join([_RE_NUM] * 4) + r"\)")


def _vec(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()])


@dataclass
class TraceCycle:
    """The parts of one recorded message the replay compares."""

    joints_deg: dict[str, float]
    gyro_dps: np.ndarray
    acc_mps2: np.ndarray
    forces: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> (c, f)
    mypos_m: np.ndarray | None
    myorien_deg: float | None
    commands: dict[str, float]


@dataclass
class Trace:
    """A parsed real-server recording: its metadata line and the cycles."""

    meta: dict
    cycles: list[TraceCycle] = field(default_factory=list)

    @property
    def robot_type(self) -> int:
        return int(self.meta.get("robot_type", 0))


def _cycle(rec: dict) -> TraceCycle:
    r, s = rec["recv"], rec.get("send", "")
    gyr, acc = _RE_GYR.search(r), _RE_ACC.search(r)
    if gyr is None or acc is None:
        raise ValueError("no GYR/ACC perceptor in 'recv'")
    mp, mo = _RE_MYPOS.search(r), _RE_MYORIEN.search(r)
    return TraceCycle(
        joints_deg={n: float(v) for n, v in _RE_HJ.findall(r)},
        gyro_dps=_vec(gyr.group(1)),
        acc_mps2=_vec(acc.group(1)),
        forces={n: (_vec(c), _vec(f)) for n, c, f in _RE_FRP.findall(r)},
        mypos_m=_vec(mp.group(1)) if mp else None,
        myorien_deg=float(mo.group(1)) if mo else None,
        commands={n: float(v) for n, v in _RE_CMD.findall(s or "") if n not in ("syn",)},
    )


def load_trace(path: str | Path) -> Trace:
    """Parse a recording (regex; only the predicates the replay needs).

    Raises :class:`agent.trace_file.TraceError` (file, cycle, reason) on a record that is not
    a trace cycle: an open-loop replay cannot skip a cycle without shifting every later one.
    """
    meta, records = read_trace(path)
    tr = Trace(meta=meta)
    for k, rec in enumerate(records):
        try:
            tr.cycles.append(_cycle(rec))
        except (ValueError, TypeError) as e:
            raise TraceError(f"{path}: record {k} (cycle {rec.get('i', '?')}): not a replayable cycle ({e})") from None
    return tr


def _placements(tr: Trace) -> list[tuple[int, float, float, float]]:
    """(metadata cycle, x, y, facing_deg) of the initial move and every teleport."""
    m = _RE_MOVE.search(tr.meta.get("placement", ""))
    x, y, _z, a = (float(v) for v in m.groups()) if m else (-14.0, 0.0, 0.4, -90.0)
    out = [(0, x, y, a + 90.0)]
    for item in filter(None, (tr.meta.get("teleports") or "").split(",")):
        c, tx, ty, th = item.split(":")
        out.append((int(c), float(tx), float(ty), float(th)))
    return out


def infer_reset_steps(tr: Trace, from_cycle: int, window: int = 8) -> list[int]:
    """Physics steps (before which the robot was moved) of the placement starting near ``from_cycle``."""
    cyc = tr.cycles
    first = None
    for n in range(max(from_cycle, 1), min(len(cyc), from_cycle + 20)):
        if not cyc[n].forces and cyc[n - 1].forces:
            first = n
            break
    if first is None:
        return []
    steps = [first - 1]
    for k in range(first, first + window):
        if k + 1 >= len(cyc) or cyc[k].forces or cyc[k + 1].forces:
            break
        if cyc[k + 1].acc_mps2[2] > 5.0 and abs(cyc[k + 1].acc_mps2[1]) < 0.5:
            steps.append(k)
    return steps


def _heading_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def run_replay(trace_path: str | Path, config: PhysicsConfig = DEFAULT_PHYSICS, keep_series: bool = False) -> dict:
    """Replay one recording open-loop and compare; returns the metrics (see module docstring).

    Keys: trace, cycles, joint_rmse_deg, joint_rmse_after_fall_deg, head_z_rmse_m,
    fall_cycle_real, fall_cycle_sim, stand_force_error_n, gyro_rmse_dps, acc_rmse_mps2,
    foot_force_rmse_n, yaw_drift_error_deg, xy_drift_error_m, config_hash.
    """
    tr = load_trace(trace_path)
    spec = nao(tr.robot_type)
    cyc = tr.cycles
    n = len(cyc)
    w = World([tr.robot_type], independent=True, seed=0, config=config, vision=False)
    # initial state: standing where the first messages show the robot (init position)
    first_pos = next((c.mypos_m for c in cyc[:3] if c.mypos_m is not None), np.array([-14.0, 0.0, 0.54]))
    first_or = next((c.myorien_deg for c in cyc[:3] if c.myorien_deg is not None), 0.0)
    w.place_facing(0, first_pos[0], first_pos[1], spec.sole_below_torso_m + 0.0002, first_or, keep_joints=False)

    moves: dict[int, tuple[float, float, float]] = {}
    reset_steps: list[int] = []
    for c0, x, y, facing in _placements(tr):
        steps = infer_reset_steps(tr, max(c0 - 1, 1))
        if x > 0 and len(steps) > 1:
            steps = steps[:-1]  # the last reset of the burst is the BeforeKickOff push
        for k in steps:
            moves[k] = (x, y, facing)
        reset_steps += steps
    push_x = [(k, c.mypos_m[0]) for k, c in enumerate(cyc) if c.mypos_m is not None]

    names = spec.joint_names
    eff_to_col = {j.effector: w.layout.joint_names.index(j.perceptor) for j in spec.joints}
    sim_j = np.zeros((n, len(names)))
    sim_gyr = np.zeros((n, 3))
    sim_acc = np.zeros((n, 3))
    sim_head = np.full((n, 3), np.nan)
    sim_orien = np.full(n, np.nan)
    sim_f = np.zeros((n, len(spec.force_sensors), 3))
    sim_on = np.zeros((n, len(spec.force_sensors)), bool)
    push_pending = False
    pushes: list[int] = []
    for k in range(n - 1):
        if k in moves:
            x, y, facing = moves[k]
            w.place_facing(0, x, y, 0.4, facing, keep_joints=True)
            push_pending = False
        elif push_pending:
            target = next((px for kk, px in push_x if kk > k and px < 0), -3.3)
            w.shift_robot_x(0, target - w.head_pos_m()[0, 0])
            pushes.append(k)
            push_pending = False
        if k >= 1:
            for eff, v in cyc[k - 1].commands.items():
                if eff in eff_to_col:
                    w.set_joint_speed(0, eff, v)
        w.step()
        p = w.perceive()
        r = k + 1
        sim_j[r] = p.joint_deg[0, [w.layout.joint_names.index(nm) for nm in names]]
        sim_gyr[r] = p.gyro_dps[0]
        sim_acc[r] = p.acc_mps2[0]
        sim_head[r] = w.head_pos_m()[0]
        hr = w.head_rotation()[0]
        sim_orien[r] = math.degrees(math.atan2(hr[1, 1], hr[0, 1]))
        sim_f[r] = p.force_f_n[0, : len(spec.force_sensors)]
        sim_on[r] = p.force_contact[0, : len(spec.force_sensors)]
        if w.body_pos_m("torso")[0, 0] + 0.1 > 0.0 or sim_head[r, 0] > 0.0:
            push_pending = True

    real_j = np.array([[c.joints_deg.get(nm, 0.0) for nm in names] for c in cyc])
    real_gyr = np.array([c.gyro_dps for c in cyc])
    real_acc = np.array([c.acc_mps2 for c in cyc])
    real_on = np.array([[s in c.forces for s in spec.force_sensors] for c in cyc])
    real_f = np.array([[c.forces[s][1] if s in c.forces else np.zeros(3) for s in spec.force_sensors] for c in cyc])
    vis = np.array([c.mypos_m is not None for c in cyc])
    real_head = np.array([c.mypos_m if c.mypos_m is not None else np.full(3, np.nan) for c in cyc])
    real_orien = np.array([c.myorien_deg if c.myorien_deg is not None else np.nan for c in cyc])

    def first_fall(z: np.ndarray, mask: np.ndarray) -> int | None:
        idx = np.nonzero(mask & (z < FALL_HEAD_Z_M))[0]
        return int(idx[0]) if idx.size else None

    fall_real = first_fall(real_head[:, 2], vis)
    fall_sim = first_fall(sim_head[:, 2], np.isfinite(sim_head[:, 2]))
    has_vis = vis.any()
    ends = [f for f in (fall_real, fall_sim) if f is not None]
    end = min(ends) if ends else n
    pre = np.zeros(n, bool)
    pre[1:end] = True
    post = np.zeros(n, bool)
    if ends:
        post[max(ends):] = True

    def rmse(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(a)))) if a.size else float("nan")

    res: dict = {"trace": Path(trace_path).name, "cycles": n, "robot_type": tr.robot_type}
    res["joint_rmse_deg"] = rmse(sim_j[pre] - real_j[pre])
    res["joint_rmse_after_fall_deg"] = rmse(sim_j[post] - real_j[post]) if post.any() else None
    hz = pre & vis
    res["head_z_rmse_m"] = rmse(sim_head[hz, 2] - real_head[hz, 2]) if has_vis else None
    res["fall_cycle_real"] = fall_real
    res["fall_cycle_sim"] = fall_sim
    stand = pre & real_on.all(axis=1) & sim_on.all(axis=1)
    res["stand_force_error_n"] = (
        float(abs(sim_f[stand][..., 2].sum(1).mean() - real_f[stand][..., 2].sum(1).mean())) if stand.any() else None
    )
    res["gyro_rmse_dps"] = rmse(sim_gyr[pre] - real_gyr[pre])
    res["acc_rmse_mps2"] = rmse(sim_acc[pre] - real_acc[pre])
    both = pre[:, None] & real_on & sim_on
    per_foot = [rmse(np.linalg.norm(sim_f[both[:, s], s] - real_f[both[:, s], s], axis=1)) for s in range(both.shape[1]) if both[:, s].any()]
    res["foot_force_rmse_n"] = float(max(per_foot)) if per_foot else None
    res["contact_agreement"] = float((real_on[1:] == sim_on[1:]).mean())
    # drift per segment between resets (heading = myorien - hj1, head xy), before a fall
    if has_vis:
        hj1 = names.index("hj1")
        bounds = sorted(set(reset_steps + pushes)) + [n]
        yaw_err, xy_err = 0.0, 0.0
        for a, b in zip(bounds[:-1], bounds[1:]):
            lo, hi = a + 12, min(b, end)
            idx = np.nonzero(vis[lo:hi])[0] + lo
            if idx.size < 2:
                continue
            i0, i1 = idx[0], idx[-1]
            dyaw_r = _heading_deg((real_orien[i1] - real_j[i1, hj1]) - (real_orien[i0] - real_j[i0, hj1]))
            dyaw_s = _heading_deg((sim_orien[i1] - sim_j[i1, hj1]) - (sim_orien[i0] - sim_j[i0, hj1]))
            yaw_err = max(yaw_err, abs(_heading_deg(dyaw_s - dyaw_r)))
            dxy_r = real_head[i1, :2] - real_head[i0, :2]
            dxy_s = sim_head[i1, :2] - sim_head[i0, :2]
            xy_err = max(xy_err, float(np.linalg.norm(dxy_s - dxy_r)))
        res["yaw_drift_error_deg"] = yaw_err
        res["xy_drift_error_m"] = xy_err
    else:
        res["yaw_drift_error_deg"] = None
        res["xy_drift_error_m"] = None
    res["reset_steps"] = reset_steps
    res["push_steps"] = pushes
    res["config_hash"] = config_hash(config)
    if keep_series:
        res["series"] = {
            "sim_joint_deg": sim_j, "real_joint_deg": real_j, "sim_head_m": sim_head, "real_head_m": real_head,
            "sim_gyro": sim_gyr, "real_gyro": real_gyr, "sim_acc": sim_acc, "real_acc": real_acc,
            "sim_force": sim_f, "real_force": real_f, "sim_on": sim_on, "real_on": real_on, "joint_names": names,
        }
    return res
