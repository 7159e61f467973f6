"""Micro-benchmark of the perception codec over every real-server trace message.

Run: ``.venv/bin/python benchmarks/bench_parser.py [--repeat N]``. Prints the median time
per message (us) for ``parse_perception`` (fast path with tree fallback), the general tree
parser alone, the bare S-expression parser and ``encode_perception``; split into vision
and non-vision messages, plus the largest message.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Callable

from agent.paths import traces_dir
from agent.protocol import encode_perception, parse_perception, sexp
from agent.protocol.perception_codec import parse_perception_tree
from agent.robot import RobotSpec, nao


def _load() -> list[tuple[str, RobotSpec]]:
    out = []
    for path in sorted(traces_dir().glob("nao*.jsonl")):
        lines = path.read_text().splitlines()
        robot = nao(json.loads(lines[0])["robot_type"])
        out += [(json.loads(line)["recv"], robot) for line in lines[1:]]
    return out


def _median_us(fn: Callable[[], object], repeat: int) -> float:
    """Median over ``repeat`` runs of the mean time of 3 back-to-back calls, us."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        fn(); fn(); fn()
        times.append((time.perf_counter_ns() - t0) / 3e3)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per message")
    args = ap.parse_args()
    msgs = _load()
    if not msgs:
        raise SystemExit(f"no traces under {traces_dir()}")
    parsed = [parse_perception(t) for t, _ in msgs]
    cases: dict[str, Callable[[int], Callable[[], object]]] = {
        "parse_perception": lambda i: lambda: parse_perception(msgs[i][0]),
        "parse_perception_tree": lambda i: lambda: parse_perception_tree(msgs[i][0]),
        "sexp.parse": lambda i: lambda: sexp.parse(msgs[i][0]),
        "encode_perception": lambda i: lambda: encode_perception(parsed[i], msgs[i][1]),
    }
    vision = [i for i, p in enumerate(parsed) if p.vision is not None]
    other = [i for i, p in enumerate(parsed) if p.vision is None]
    largest = max(range(len(msgs)), key=lambda i: len(msgs[i][0]))
    print(f"{len(msgs)} messages ({len(vision)} with See), largest {len(msgs[largest][0])} chars; median us/message")
    print(f"{'':24s}{'all':>9s}{'vision':>9s}{'no See':>9s}{'largest':>9s}")
    for name, make in cases.items():
        per = [_median_us(make(i), args.repeat) for i in range(len(msgs))]
        row = [statistics.median(per), statistics.median(per[i] for i in vision),
               statistics.median(per[i] for i in other), per[largest]]
        print(f"{name:24s}" + "".join(f"{x:9.1f}" for x in row))


if __name__ == "__main__":
    main()
