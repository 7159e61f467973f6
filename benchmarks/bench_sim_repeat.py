"""``agent-sim bench`` repeated: the median of N runs (the README quotes this).

    .venv/bin/python benchmarks/bench_sim_repeat.py --runs 3 --robots 64 --seconds 10 \
        --out benchmarks/sim_bench.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--robots", type=int, default=64)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args()
    exe = Path(sys.executable).with_name("agent-sim")
    runs = []
    for _ in range(a.runs):
        out = subprocess.run([str(exe), "bench", "--robots", str(a.robots), "--seconds", str(a.seconds), "--json"],
                             check=True, capture_output=True, text=True).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    result = dict(runs[0])
    for key in ("robot_cycles_per_s", "robot_cycles_per_cpu_s", "load_avg"):
        result[key] = statistics.median(r[key] for r in runs)
    result["runs"] = [{k: r[k] for k in ("robot_cycles_per_s", "robot_cycles_per_cpu_s", "load_avg")} for r in runs]
    text = json.dumps(result, sort_keys=True)
    if a.out is not None:
        a.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
