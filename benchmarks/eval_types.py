"""Sprint and stop of every robot type's shipped models, in one table.

    .venv/bin/python benchmarks/eval_types.py [--types 0 1 2 3 4] [--episodes 100] [--stop-per-extent 10]

For each type with ``models/sprint_type<T>.onnx``: ``agent-eval sprint`` (``--episodes``
28 m runs + as many magmaChallenge runs) and, with ``models/stop_type<T>.onnx``, the stop
sweep (``--stop-per-extent`` episodes per extent of 0.42-1.80 s). Writes
``benchmarks/eval_types.json`` and ``benchmarks/eval_types.md``; the training steps and
wall time come from each model's metadata. The rows of types not given in ``--types`` are
kept from the existing ``--out`` file, so ``--types 4`` re-measures type 4 alone.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from agent.paths import models_dir
from evaluation.evaluate import evaluate_sprint, evaluate_stop, parse_extents
from evaluation.policy import load_batch_policy

HERE = Path(__file__).resolve().parent


def _wall_h(meta: dict) -> float | None:
    return round(meta["wall_time_s"] / 3600, 2) if meta.get("wall_time_s") is not None else None


def _row(t: int, sprint: dict, stop: dict | None, meta: dict, stop_meta: dict | None) -> dict:
    return {
        "robot_type": t,
        "ppo_steps": meta.get("steps"),
        "train_wall_h": _wall_h(meta),
        "stop_ppo_steps": stop_meta.get("steps") if stop_meta else None,
        "stop_train_wall_h": _wall_h(stop_meta) if stop_meta else None,
        "stop_init_from": (stop_meta.get("init_from") or {}).get("run") if stop_meta else None,
        "sprint_falls": sprint["falls"], "sprint_episodes": sprint["episodes"],
        "magma_speed_mps": sprint["magma_speed_mps"], "magma_falls": sprint["magma_falls"],
        "mean_distance_x_m": sprint["mean_distance_x_m"],
        "stop_falls": stop["falls"] if stop else None, "stop_episodes": stop["episodes"] if stop else None,
    }


def _merge(old_path: Path, new_rows: list[dict]) -> list[dict]:
    """``new_rows`` with the rows of ``old_path`` (if readable) for the types they do not cover, by type."""
    try:
        old = json.loads(old_path.read_text())
    except (OSError, ValueError):
        old = []
    done = {r["robot_type"] for r in new_rows}
    return sorted([r for r in old if r.get("robot_type") not in done] + new_rows, key=lambda r: r["robot_type"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--types", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--stop-per-extent", type=int, default=10)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=HERE / "eval_types.json")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    rows = []
    for t in args.types:
        sprint_m, stop_m = models_dir() / f"sprint_type{t}.onnx", models_dir() / f"stop_type{t}.onnx"
        if not sprint_m.is_file():
            continue
        sprint = evaluate_sprint(str(sprint_m), args.episodes, args.workers, progress=False)
        stop = stop_meta = None
        if stop_m.is_file():
            stop_meta = load_batch_policy(stop_m, "stop").metadata.training
            stop = evaluate_stop(str(sprint_m), str(stop_m), parse_extents("0.42:1.80:0.06"), args.stop_per_extent,
                                 args.workers, progress=False)
        rows.append(_row(t, sprint, stop, load_batch_policy(sprint_m, "sprint").metadata.training, stop_meta))
        print(json.dumps(rows[-1]), flush=True)
    rows = _merge(args.out, rows)
    args.out.write_text(json.dumps(rows, indent=1))
    md = ["| type | sprint PPO steps | sprint falls | magma speed (m/s) | magma falls | mean 28 m-run distance (m) | stop PPO steps | stop falls |",
          "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        stop = f"{r['stop_falls']} / {r['stop_episodes']}" if r["stop_falls"] is not None else "–"
        stop_steps = "–" if r["stop_ppo_steps"] is None else f"{r['stop_ppo_steps']}" + (
            f" (from {r['stop_init_from']})" if r["stop_init_from"] else "")
        md.append(f"| {r['robot_type']} | {r['ppo_steps']} | {r['sprint_falls']} / {r['sprint_episodes']} | "
                  f"{r['magma_speed_mps']:.2f} | {r['magma_falls']} / {r['sprint_episodes']} | {r['mean_distance_x_m']:.1f} | "
                  f"{stop_steps} | {stop} |")
    args.out.with_suffix(".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
