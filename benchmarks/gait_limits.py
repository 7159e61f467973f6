"""Where a sprint policy meets the robot's limits: joint speed clamp, motor torque, cadence.

    .venv/bin/python benchmarks/gait_limits.py --models models/sprint_type0.onnx [MORE.onnx ...] \
        [--episodes 8] [--seconds 12] [--steady-from 4] --out benchmarks/gait_limits_type0.json

For each model, runs ``--episodes`` deterministic sprint episodes from the placed start on the embedded
simulator (no randomisation, the evaluation's setup) and, over the steady part of the run
(``--steady-from`` s to ``--seconds`` s), measures per server cycle (0.02 s):

* ``at_speed_clamp``: the fraction of cycles in which a joint's command sits at the
  server's speed clamp (``speed_clamp_rad_s``: 351.77 deg/s = 6.1395 rad/s, ``JointMaxSpeed1``,
  for all joints but some types' ankles);
* ``blocked``: the fraction in which the joint's motion missed its command by more than
  0.5 rad/s (the 10 N*m motor limit, or the joint's range stop; a velocity motor within
  its torque limit moves by exactly command x cycle);
* ``mean_abs_cmd_rad_s`` / ``mean_abs_speed_rad_s``: mean |command| and |achieved speed|;
  ``swing_deg``: the median peak-to-peak swing per gait cycle; ``range_deg``: the extremes
  over all runs and cycles;
* ``leg_pitch_at_clamp``: ``at_speed_clamp`` averaged over both legs' hip, knee and ankle pitch;
* the gait: steady speed (m/s), cadence (full gait cycles per second, from the left hip
  pitch), stride (m per gait cycle = speed / cadence) and the flight fraction (cycles with
  no foot force sensor in contact).

Runs that fall or are reset inside the window are left out and counted (``runs_left_out``). A joint that
swings ``S`` deg per half cycle covers ``2 S`` deg per cycle, so at cadence ``f`` its mean
speed is ``2 S f`` <= 351.77 deg/s: near the clamp, speed = stride / S x S f <= stride per
degree of swing x 176 deg/s, and a faster gait needs more ground per degree of hip swing
(flight, push-off) rather than a higher cadence -- the question this answers.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from agent.constants import CYCLE_S
from evaluation.evaluate import json_safe
from evaluation.metrics import is_fallen
from evaluation.policy import load_batch_policy
from evaluation.recorder import CycleRecorder

BLOCKED_RAD_S = 0.5  # |command - achieved speed| above which a joint counts as held back, rad/s
CLAMP_TOL_RAD_S = 1e-4  # commands travel rounded to 4 decimals of rad/s


def _upward_crossings(angle_deg: np.ndarray) -> np.ndarray:
    """Indices k where the series crosses its mean upwards between samples k and k + 1."""
    a = angle_deg - angle_deg.mean()
    return np.flatnonzero((a[:-1] < 0) & (a[1:] >= 0))


def cadence_hz(angle_deg: np.ndarray) -> float:
    """Gait cycles per second of one joint's angle series (one sample per cycle): upward
    crossings of its mean, timed to a fraction of a cycle by linear interpolation."""
    a = angle_deg - angle_deg.mean()
    k = _upward_crossings(angle_deg)
    if k.size < 2:
        return 0.0
    t = (k + a[k] / (a[k] - a[k + 1])) * CYCLE_S
    return float((k.size - 1) / (t[-1] - t[0]))


def swing_deg(angle_deg: np.ndarray) -> float:
    """Median peak-to-peak swing of one joint's angle series over its gait cycles (deg): the
    series is cut at the upward crossings of its mean; 0 with fewer than two cycles."""
    k = _upward_crossings(angle_deg) + 1
    if k.size < 3:
        return 0.0
    return float(np.median([np.ptp(angle_deg[b:e]) for b, e in zip(k[:-1], k[1:])]))


def measure(model: str, episodes: int, seconds: float, steady_from_s: float, seed: int = 0) -> dict[str, Any]:
    """Run the episodes and return the figures described in the module docstring.

    Runs that fall (torso z < 0.25 m or up-vector z < 0.6) or are reset inside the window are
    left out (``runs_left_out``); RuntimeError if that is all of them, ValueError for a steady
    window outside (0, ``seconds`` - 1 s)."""
    from training.config import RandomizationConfig, SprintConfig
    from training.envs import STEP_S, SprintEnv

    if not CYCLE_S <= steady_from_s < seconds - 1.0:
        raise ValueError(f"the steady window must start at >= {CYCLE_S} s and end >= 1 s before {seconds} s, "
                         f"got {steady_from_s} s")
    policy = load_batch_policy(model, behavior="sprint")
    meta = policy.metadata
    cfg = SprintConfig(fall_z_m=-math.inf, finish_x_m=math.inf, time_limit_s=seconds + 10.0)
    env = SprintEnv(meta.robot_type, episodes, seed, cfg, RandomizationConfig())
    env.sim.orientation_bias_deg = meta.orientation_bias_deg
    w = env.sim.world
    names = list(w.layout.joint_names)
    max_rad_s = np.array([w.specs[0].joint(n).max_speed_rad_s for n in names])
    rec = CycleRecorder(w, extra={"cmd_rad_s": lambda w: w.joint_speed_commands(), "joint_deg": lambda w: w.joint_deg()})
    obs = env.reset(seed=seed)
    rec.start()  # sample 0: the first cycle after the placement
    ended = np.zeros(episodes, bool)
    try:
        for _ in range(int(round(seconds / STEP_S))):
            obs, _, term, trunc, _ = env.step(policy(obs))
            ended |= term | trunc
    finally:
        rec.detach()
        env.close()
    data = rec.snapshot()
    cmd, q = data.extra["cmd_rad_s"], data.extra["joint_deg"]
    x, contact = data.torso_xyz_m[..., 0], data.feet_contact.any(axis=2)
    fell = is_fallen(data.torso_xyz_m[..., 2], data.up_z)
    a = int(round(steady_from_s / CYCLE_S))
    keep = ~(ended | fell[a:].any(axis=0))
    if not keep.any():
        raise RuntimeError(f"{model}: all {episodes} runs fell or were reset")
    cmd, q, x, contact = cmd[:, keep], q[:, keep], x[:, keep], contact[:, keep]
    achieved = np.radians(np.diff(q[a - 1:], axis=0)) / CYCLE_S  # motion during each steady cycle
    x = x[a - 1:]  # torso x at the window's start, then after each of its cycles
    cmd, q, contact = cmd[a:], q[a:], contact[a:]
    clamp = np.abs(np.abs(cmd) - max_rad_s) < CLAMP_TOL_RAD_S
    blocked = np.abs(achieved - cmd) > BLOCKED_RAD_S
    span_s = (len(x) - 1) * CYCLE_S
    speed = (x[-1] - x[0]) / span_s
    hip = q[:, :, names.index("llj3")]
    runs = int(keep.sum())
    cadence = np.array([cadence_hz(hip[:, i]) for i in range(runs)])
    joints = {}
    for c, n in enumerate(names):
        if not (np.abs(cmd[:, :, c]) > 0.05).any():
            continue  # head keep-alive (0.01 rad/s), unused joints
        joints[n] = {"speed_clamp_rad_s": float(max_rad_s[c]),
                     "at_speed_clamp": float(clamp[:, :, c].mean()), "blocked": float(blocked[:, :, c].mean()),
                     "mean_abs_cmd_rad_s": float(np.abs(cmd[:, :, c]).mean()),
                     "mean_abs_speed_rad_s": float(np.abs(achieved[:, :, c]).mean()),
                     "swing_deg": float(np.median([swing_deg(q[:, i, c]) for i in range(runs)])),
                     "range_deg": [float(q[:, :, c].min()), float(q[:, :, c].max())]}
    return {
        "model": model, "robot_type": meta.robot_type, "episodes": episodes, "seed": seed,
        "runs_left_out": episodes - runs,  # fell or were reset inside the window
        "steady_window_s": [steady_from_s, round(data.n_samples * CYCLE_S, 6)],
        "speed_mps": float(np.median(speed)), "cadence_hz": float(np.median(cadence)),
        "stride_m": float(np.median(speed / np.maximum(cadence, 1e-9))),
        "flight_fraction": float((~contact).mean()),
        "joints": joints,
        "leg_pitch_at_clamp": float(np.mean([joints[n]["at_speed_clamp"] for n in joints if n[-1] in "345" and "lj" in n])),
    }


def report(r: dict[str, Any]) -> None:
    """Print one ``measure`` result: the gait line, then one line per joint."""
    print(f"{r['model']} ({r['episodes'] - r['runs_left_out']} runs): {r['speed_mps']:.2f} m/s = cadence {r['cadence_hz']:.2f} Hz x stride {r['stride_m']:.3f} m; "
          f"flight {100 * r['flight_fraction']:.1f} % of cycles; leg pitch joints at the speed clamp "
          f"{100 * r['leg_pitch_at_clamp']:.0f} % of cycles")
    print(f"{'joint':6s} {'clamp %':>8s} {'blocked %':>9s} {'|cmd| rad/s':>11s} {'|speed| rad/s':>13s} {'swing deg':>9s} "
          f"{'range deg':>16s}")
    for n, j in r["joints"].items():
        print(f"{n:6s} {100 * j['at_speed_clamp']:8.1f} {100 * j['blocked']:9.1f} {j['mean_abs_cmd_rad_s']:11.2f} "
              f"{j['mean_abs_speed_rad_s']:13.2f} {j['swing_deg']:9.1f} {j['range_deg'][0]:8.1f} {j['range_deg'][1]:7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="+", required=True)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--steady-from", type=float, default=4.0, help="start of the steady window, s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    try:
        results = [measure(m, args.episodes, args.seconds, args.steady_from, args.seed) for m in args.models]
    except ValueError as e:  # a steady window outside the run, or a model refused (ModelError names the file)
        ap.error(str(e))
    for r in results:
        report(r)
    if args.out:
        args.out.write_text(json.dumps(json_safe({"runs": results}), indent=1) + "\n")


if __name__ == "__main__":
    main()
