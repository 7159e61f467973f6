"""Heading accuracy of the world model on every real-server trace with myorien, and the
cost of world-model update + observation (N=1 and N=64).

Run: ``python benchmarks/bench_heading.py`` -> table on the log, benchmarks/heading_results.json.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from agent.inspect_trace import default_parser, inspect_trace, read_trace
from agent.observation import build_observation
from agent.perception import PerceptionBatch
from agent.paths import traces_dir
from agent.robot import get_robot
from agent.worldmodel import WorldModel

log = logging.getLogger("bench_heading")
MAE_TARGET_DEG, P95_TARGET_DEG = 1.0, 2.0


def heading_table() -> list[dict]:
    rows = []
    for path in sorted(traces_dir().glob("nao*.jsonl")):
        r = inspect_trace(path)
        rows.append(r)
    return rows


def _stack(batches: list[PerceptionBatch], n: int) -> list[PerceptionBatch]:
    """Every cycle's batch tiled to n robots."""
    out = []
    for b in batches:
        out.append(PerceptionBatch(**{k: np.repeat(v, n, axis=0) for k, v in vars(b).items()}))
    return out


def timing(trace: str = "nao0_march_s1.jsonl", sizes: tuple[int, ...] = (1, 64), repeats: int = 3) -> dict:
    meta, records = read_trace(traces_dir() / trace)
    robot = get_robot(int(meta["robot_type"]))
    parse = default_parser()
    batches = [PerceptionBatch.from_perceptions([parse(r["recv"]).without_cheats()], robot) for r in records]
    res = {}
    for n in sizes:
        bs = _stack(batches, n) if n > 1 else batches
        wm = WorldModel(robot)
        per_cycle, vision = [], []
        for _ in range(repeats):
            st = wm.initial_state(n)
            for b in bs:
                t0 = time.perf_counter()
                st = wm.update(st, b)
                build_observation(st, robot)
                per_cycle.append(time.perf_counter() - t0)
                vision.append(bool(b.vision[0]))
        us = np.array(per_cycle) * 1e6
        v = np.array(vision)
        res[f"N={n}"] = {
            "mean_us": float(us.mean()), "p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "vision_mean_us": float(us[v].mean()), "non_vision_mean_us": float(us[~v].mean()),
            "per_robot_mean_us": float(us.mean() / n),
        }
    return res


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = heading_table()
    cols = ("yaw_mae_deg", "yaw_p95_deg", "yaw_max_deg", "yaw_vision_mae_deg", "yaw_vision_p95_deg",
            "yaw_interp_mae_deg", "yaw_interp_p95_deg", "z_mae_m", "pos_mae_m")
    log.info("| trace | msgs | vision | parse err | scored | %s | teleports detected | target |", " | ".join(cols))
    log.info("|%s", "---|" * (len(cols) + 7))
    for r in rows:
        if "yaw_mae_deg" not in r:
            log.info("| %s | %d | %d | %d | (no myorien) |%s | %s | |", r["trace"], r["messages"], r["vision_messages"],
                     r["parse_errors"], " |" * len(cols), r["teleports_detected"])
            continue
        ok = r["yaw_mae_deg"] <= MAE_TARGET_DEG and r["yaw_p95_deg"] <= P95_TARGET_DEG
        vals = " | ".join(f"{r[c]:.3f}" if r[c] is not None else "-" for c in cols)
        log.info("| %s | %d | %d | %d | %d | %s | %s | %s |", r["trace"], r["messages"], r["vision_messages"],
                 r["parse_errors"], r["yaw_cycles"], vals, r["teleports_detected"], "ok" if ok else "MISS")
    t = timing()
    for k, v in t.items():
        log.info("timing %s: %s", k, {a: round(b, 1) for a, b in v.items()})
    out = Path(__file__).with_name("heading_results.json")
    out.write_text(json.dumps({"targets": {"yaw_mae_deg": MAE_TARGET_DEG, "yaw_p95_deg": P95_TARGET_DEG},
                               "traces": rows, "timing": t}, indent=1))
    log.info("wrote %s", out)


if __name__ == "__main__":
    main()
