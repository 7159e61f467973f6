"""Two ways around a stop that falls from top speed, measured with ``agent-eval stop``'s episodes.

Both run ``evaluation.embedded.run_stop_batch`` (the sprint for an extent, then a stop-phase
policy; falls by the one fall rule) with a composite stop-phase policy:

``ensemble``  the mean action of several stop exports (same observation; the last model's
              metadata, i.e. its orientation bias). Does averaging checkpoints of one run
              cancel their separate mistakes?
``chain``     a slower sprint (``--slow``) for ``--slow-steps`` policy steps, then the stop
              (``--stop``): could the fast sprint hand over to the shipped slow sprint, which
              its own stop can stop? The env's take-over blend starts 1 s after the first
              hand-over, so keep ``--slow-steps`` <= 16 (0.96 s); the observation's counter
              runs on from the first hand-over and both see the stop's orientation correction.

    .venv/bin/python benchmarks/stop_alternatives.py ensemble STOP1.onnx STOP2.onnx ... \
        --extents 4.0:4.24:0.06 --episodes-per-extent 100 --out benchmarks/stop_ensemble.json
    .venv/bin/python benchmarks/stop_alternatives.py chain --slow models/sprint_type0.onnx \
        --stop models/stop_type0.onnx --slow-steps 0 8 16 --extents 4.0 --out benchmarks/stop_chain.json
"""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.evaluate import json_safe, parse_extents
from evaluation.parallel import run_parallel
from evaluation.summary import stop_summary

FAST_SPRINT = "runs/sprint_type0_explore/sprint_90.5M.onnx"


class MeanPolicy:
    """Mean action of ``policies`` (``BatchPolicy``); metadata of the last one."""

    def __init__(self, policies: list[Any]) -> None:
        self.policies = policies
        self.path = policies[-1].path
        self.metadata = policies[-1].metadata

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.mean([p(obs) for p in self.policies], axis=0)


class ChainPolicy:
    """``first`` for the first ``steps`` calls (one call per policy step of the batch), then ``then``."""

    def __init__(self, first: Any, then: Any, steps: int) -> None:
        self.first, self.then, self.steps, self.calls = first, then, int(steps), 0
        self.path = then.path
        self.metadata = then.metadata

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        return (self.first if self.calls <= self.steps else self.then)(obs)


@dataclass(frozen=True)
class Task:
    mode: str
    sprint: str
    models: tuple[str, ...]  # ensemble: the stops; chain: (slow sprint, stop)
    slow_steps: int
    extent_s: float
    n: int
    seed: int


def run_task(t: Task) -> dict[str, Any]:
    """One extent's episodes, summarised as a row of ``agent-eval stop`` (plus ``slow_steps``)."""
    from evaluation import summary as S
    from evaluation.embedded import run_stop_batch
    from evaluation.policy import load_batch_policy

    if t.mode == "ensemble":
        policy: Any = MeanPolicy([load_batch_policy(m, "stop") for m in t.models])
    else:
        policy = ChainPolicy(load_batch_policy(t.models[0], "sprint"), load_batch_policy(t.models[1], "stop"), t.slow_steps)
    eps = run_stop_batch(load_batch_policy(t.sprint, "sprint"), policy, t.n, t.seed, t.extent_s)
    row = S.stop_extent_summary(t.extent_s, [S.stop_episode_metrics(e) for e in eps])
    return {"task": t, "slow_steps": t.slow_steps, **row}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("mode", choices=("ensemble", "chain"))
    p.add_argument("models", nargs="*", help="ensemble: the stop exports to average")
    p.add_argument("--slow", help="chain: the slower sprint")
    p.add_argument("--stop", help="chain: the stop after it")
    p.add_argument("--slow-steps", type=int, nargs="+", default=[8], help="chain: policy steps of the slower sprint")
    p.add_argument("--sprint-model", default=FAST_SPRINT, help="the sprint of the run-up")
    p.add_argument("--extents", default="4.0:4.24:0.06")
    p.add_argument("--episodes-per-extent", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if a.mode == "ensemble" and not a.models:
        p.error("ensemble needs stop models")
    if a.mode == "chain" and not (a.slow and a.stop):
        p.error("chain needs --slow and --stop")
    models = tuple(a.models) if a.mode == "ensemble" else (a.slow, a.stop)
    k_list = [0] if a.mode == "ensemble" else a.slow_steps
    tasks = [Task(a.mode, a.sprint_model, models, k, e, a.episodes_per_extent, a.seed)
             for k in k_list for e in parse_extents(a.extents)]
    rows = sorted(({k: v for k, v in r.items() if k != "task"} for r in run_parallel(run_task, tasks, workers=a.workers)),
                  key=lambda r: (r["slow_steps"], r["extent_s"]))
    out: dict[str, Any] = {"mode": a.mode, "sprint_model": a.sprint_model, "models": list(models), "seed": a.seed,
                           "falls": {}, "rows": rows}
    for k in k_list:
        total = stop_summary([r for r in rows if r["slow_steps"] == k])
        out["falls"][str(k)] = total["falls"]
        logging.info("%s%s: %d / %d falls (%s)", a.mode, f", {k} slow steps" if a.mode == "chain" else "",
                     total["falls"], total["episodes"], [r["falls"] for r in total["extents"]])
    if a.out:
        a.out.write_text(json.dumps(json_safe(out), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
