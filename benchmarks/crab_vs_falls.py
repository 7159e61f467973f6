"""How far a sprint export's torso faces off its run, against its falls: a table over eval JSONs.

    .venv/bin/python benchmarks/crab_vs_falls.py benchmarks/eval_sprint_type0_*_placed_1000_seed0.json

Reads ``agent-eval sprint`` outputs and prints, per file, the mean torso heading deviation
(``heading_dev_mean_deg``: the facing's circular mean over the 28-m runs, deg, 0 = +x), the
travel direction (``travel_dir_mean_deg``), the stored orientation-bias correction, the 28-m and
magma falls and the magma speed, sorted by heading deviation. A torso that faces well off the
line it travels on runs crabwise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def crab_row(path: Path) -> dict[str, Any]:
    """The heading, travel direction, falls and magma speed of one eval JSON."""
    d = json.loads(path.read_text())
    d = d.get("summary", d)
    return {"model": d.get("model", "?"), "episodes": d["episodes"],
            "start": d.get("start_mode", "?"), "seed": d.get("seed", "?"),
            "heading_dev_deg": d["heading_dev_mean_deg"], "travel_dir_deg": d.get("travel_dir_mean_deg", float("nan")),
            "bias_deg": d["orientation_bias_deg"], "falls": d["falls"], "magma_falls": d["magma_falls"],
            "magma_mps": d["magma_speed_mps"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("evals", nargs="+", type=Path, help="agent-eval sprint JSON files")
    args = ap.parse_args()
    rows = sorted((crab_row(p) for p in args.evals), key=lambda r: -r["heading_dev_deg"])
    print(f"{'model':48s} {'start':>8s} {'seed':>4s} {'runs':>5s} {'heading':>8s} {'travel':>7s} {'bias':>5s} {'falls':>9s} {'magma m/s':>9s}")
    for r in rows:
        print(f"{r['model']:48s} {r['start']:>8s} {r['seed']!s:>4s} {r['episodes']:5d} {r['heading_dev_deg']:7.2f}° {r['travel_dir_deg']:6.2f}° "
              f"{r['bias_deg']:4.1f}° {r['falls']:3d} + {r['magma_falls']:<3d} {r['magma_mps']:9.3f}")


if __name__ == "__main__":
    main()
