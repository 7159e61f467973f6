"""What each domain randomisation costs a sprint policy, on the embedded simulator.

For every ``training.config.RandomizationConfig`` field at the magnitude the training issue
asks to randomise (table ``CASES``), runs the paper's 28 m sprint protocol
(``evaluation.evaluate.evaluate_sprint``, the same code as ``agent-eval sprint
--randomize``) and reports the policy's mean x distance, mean episode duration, average
speed (distance / duration), falls and the magmaChallenge speed, next to the baseline
without randomisation. A policy trained without randomisation shows what the replica's
uncertainty could cost it on the real server; one trained with it shows what robustness
costs in speed.

    .venv/bin/python benchmarks/bench_randomization.py --model models/sprint_type0.onnx \
        --episodes 100 --out benchmarks/randomization_type0.json
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import Any

from evaluation.evaluate import evaluate_sprint, json_safe

#: (name, RandomizationConfig fields): the issue's list, at the magnitudes it names or
#: ones a real-vs-replica gap plausibly reaches.
CASES: list[tuple[str, dict[str, Any]]] = [
    ("none", {}),
    ("mass ±5 %", {"mass_scale": 0.05}),
    ("centre of mass ±1 cm", {"com_offset_m": 0.01}),
    ("joint offsets ±1°", {"joint_offset_deg": 1.0}),
    ("friction ±20 %", {"friction_scale": 0.2}),
    ("motor torque ±10 %", {"motor_torque_scale": 0.1}),
    ("motor speed −10 %", {"motor_speed_scale": 0.1}),
    ("sensor noise ×1 quantum", {"sensor_noise": 1.0}),
    ("latency +1..2 cycles", {"extra_latency_cycles": 2}),
    ("vision lost 10 %", {"vision_drop_prob": 0.1}),
    ("beam noise ±5 cm ±10°", {"beam_noise": True}),
    ("initial heading ±10°", {"heading_deg": 10.0}),
]


def run(model: str, episodes: int, magma_episodes: int, workers: int, seed: int) -> list[dict[str, Any]]:
    rows = []
    for name, fields in CASES:
        r = evaluate_sprint(model, episodes, workers=workers, seed=seed, magma_episodes=magma_episodes,
                            progress=False, randomize=fields)
        dist, dur = r["mean_distance_x_m"], r["mean_duration_s"]
        rows.append({"case": name, "randomize": fields, "episodes": r["episodes"], "falls": r["falls"],
                     "mean_distance_x_m": dist, "mean_duration_s": dur,
                     "mean_speed_mps": dist / dur if dist is not None and dur else None,
                     "magma_speed_mps": r["magma_speed_mps"], "speed_28m_mps": r["speed_28m_mps"],
                     "wall_time_s": r["wall_time_s"]})
        logging.info("%-26s falls %d/%d  distance %.2f m  duration %.2f s", name, r["falls"], r["episodes"], dist, dur)
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    def f(v: Any, fmt: str) -> str:
        return "–" if v is None else format(v, fmt)

    out = ["| randomisation | falls | distance (m) | duration (s) | speed (m/s) | magma (m/s) |", "|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['case']} | {r['falls']}/{r['episodes']} | {f(r['mean_distance_x_m'], '.2f')} | "
                   f"{f(r['mean_duration_s'], '.2f')} | {f(r['mean_speed_mps'], '.2f')} | {f(r['magma_speed_mps'], '.2f')} |")
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--model", default="models/sprint_type0.onnx")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--magma-episodes", type=int, default=20)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="JSON result file (a .md table is written beside it)")
    a = p.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = json_safe(run(a.model, a.episodes, a.magma_episodes, a.workers, a.seed))
    table = markdown(rows)
    if a.out is not None:
        a.out.write_text(json.dumps({"model": a.model, "rows": rows}, indent=1) + "\n")
        a.out.with_suffix(".md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
