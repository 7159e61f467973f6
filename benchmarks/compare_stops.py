"""Stop models side by side on the same hand-overs from top speed.

    .venv/bin/python benchmarks/compare_stops.py --sprint-model models/sprint_type0.onnx \
        --stop-models models/stop_type0.onnx runs/R/stop_XM.onnx [--episodes 500] [--extent 4.0] \
        --out benchmarks/compare_stops_X.json

Every stop model runs the same ``--episodes`` episodes (``agent-eval stop --extents 4.0
--episodes-per-extent N --seed S``): the same seeds give the same sprint preludes, noise and
randomisation up to the hand-over, so the comparison is paired. 100 episodes are two batches
of 50 robots that share their hand-over time and run-up, which is why a figure out of 100
moves by several falls between seeds (session 17); 500 are ten batches. Prints a markdown
table; ``--out`` also writes the JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from evaluation.evaluate import evaluate_stop, json_safe

ROW_KEYS = ("falls", "sprint_falls", "episodes", "successes", "max_speed_mps", "stop_distance_m",
            "stop_distance_sd_m", "rotation_deg", "rotation_sd_deg", "fall_times_s", "fall_sides")


def compare_stops(sprint_model: str, stop_models: list[str], episodes: int = 500, extent_s: float = 4.0,
                  seed: int = 0, workers: int = 2) -> dict[str, Any]:
    """One ``evaluate_stop`` row per stop model, all on the same seeds (hand-over ungated)."""
    rows = []
    for stop in stop_models:
        res = evaluate_stop(sprint_model, stop, [extent_s], episodes, workers, seed=seed, progress=False,
                            model_gate=False)
        row = res["extents"][0]
        rows.append({"stop_model": stop, **{k: row[k] for k in ROW_KEYS}, "wall_time_s": res["wall_time_s"]})
    return {"sprint_model": sprint_model, "extent_s": extent_s, "episodes": episodes, "seed": seed, "rows": rows}


def markdown(result: dict[str, Any]) -> str:
    """The comparison as a markdown table."""
    lines = [f"Stop from {result['extent_s']} s of sprint ({result['sprint_model']}), {result['episodes']} episodes, "
             f"seed {result['seed']}:", "",
             "| stop model | falls (sprint falls) | distance m | rotation deg | falls after hand-over (s) |",
             "|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['stop_model']} | {r['falls']} ({r['sprint_falls']}) | {r['stop_distance_m']:.3f} ± "
                     f"{r['stop_distance_sd_m']:.3f} | {r['rotation_deg']:.1f} ± {r['rotation_sd_deg']:.1f} | "
                     f"{', '.join(f'{t:.2f}' for t in r['fall_times_s']) or '-'} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sprint-model", required=True)
    ap.add_argument("--stop-models", nargs="+", required=True)
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--extent", type=float, default=4.0, help="seconds of sprint before the hand-over")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    for m in [args.sprint_model, *args.stop_models]:
        if not Path(m).is_file():
            ap.error(f"no model file {m}")
    result = compare_stops(args.sprint_model, args.stop_models, args.episodes, args.extent, args.seed, args.workers)
    print(markdown(result))
    if args.out:
        args.out.write_text(json.dumps(json_safe(result), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
