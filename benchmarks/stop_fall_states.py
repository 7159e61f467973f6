"""What the robot was doing when a stop that then fell took over: hand-over state of the falls
against the stops that stood, from top speed.

    .venv/bin/python benchmarks/stop_fall_states.py --sprint-model models/sprint_type0.onnx \
        --stop-model models/stop_type0.onnx [--episodes 1000] [--extent 4.0] [--seed 0] [--out F.json]

Runs ``evaluate_stop``, i.e. ``agent-eval stop --extents 4.0 --episodes-per-extent N --seed S --no-gate``
(and ``compare_stops.py``), and prints, for torso tilt, world-model forward lean, speed and
forward specific force at the hand-over, the stood episodes' mean, SD and 1st-99th percentiles
beside each fall's value.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.evaluate import evaluate_stop, json_safe

KEYS = ("handover_tilt_deg", "handover_lean_deg", "handover_speed_mps", "handover_acc_y_mps2")


def fall_states(sprint_model: str, stop_model: str, episodes: int = 1000, extent_s: float = 4.0, seed: int = 0,
                workers: int = 2) -> dict[str, Any]:
    """Hand-over state of the stop falls and of the stood stops (sprint falls counted apart)."""
    res = evaluate_stop(sprint_model, stop_model, [extent_s], episodes, workers, seed=seed, progress=False,
                        model_gate=False, keep_episodes=True)
    eps = res["extents"][0]["episode_metrics"]
    handed = [m for m in eps if not m["fell_before_handover"]]
    fell = [m for m in handed if m["fell"]]
    stood = [m for m in handed if not m["fell"]]
    out: dict[str, Any] = {"sprint_model": sprint_model, "stop_model": stop_model, "extent_s": extent_s,
                           "episodes": len(eps), "sprint_falls": len(eps) - len(handed), "stop_falls": len(fell),
                           "stood": {}, "falls": [{k: m[k] for k in (*KEYS, "fall_after_handover_s", "fall_side")}
                                                  | {"seed": m["batch_seed"]} for m in fell]}
    for k in KEYS:
        v = np.array([m[k] for m in stood], float)
        out["stood"][k] = {"mean": float(np.nanmean(v)), "sd": float(np.nanstd(v)),
                           "p1": float(np.nanpercentile(v, 1)), "p99": float(np.nanpercentile(v, 99))}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sprint-model", required=True)
    ap.add_argument("--stop-model", required=True)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--extent", type=float, default=4.0, help="seconds of sprint before the hand-over")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    for m in (args.sprint_model, args.stop_model):
        if not Path(m).is_file():
            ap.error(f"no model file {m}")
    r = fall_states(args.sprint_model, args.stop_model, args.episodes, args.extent, args.seed, args.workers)
    print(f"{r['episodes']} episodes: {r['sprint_falls']} sprint falls, {r['stop_falls']} stop falls")
    for k in KEYS:
        s = r["stood"][k]
        falls = " ".join(f"{f[k]:6.2f}" for f in r["falls"])
        print(f"{k:22s} stood {s['mean']:7.2f} sd {s['sd']:5.2f} [{s['p1']:6.2f}, {s['p99']:6.2f}]  falls: {falls}")
    if args.out:
        args.out.write_text(json.dumps(json_safe(r), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
