"""Units of work for the worker processes: one batch of episodes -> per-episode metrics.

Module-level functions with plain arguments (picklable for ``multiprocessing`` spawn).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from evaluation import summary as S
from evaluation.embedded import SprintProtocol, run_sprint_batch, run_stop_batch
from evaluation.fall_traces import batch_record
from evaluation.policy import load_batch_policy


@dataclass(frozen=True)
class SprintTask:
    """``n`` episodes of protocol ``kind`` ("paper" | "magma") with ``model``."""

    model: str
    kind: str
    n: int
    seed: int
    max_time_s: float = 20.0
    want_trace: bool = False
    randomize: tuple[tuple[str, Any], ...] = ()  # RandomizationConfig fields (picklable pairs)
    start_mode: str = "placed"  # or "keyframe": the runtime's sprint_pose crouch first (run_sprint_batch)
    fall_traces: bool = False  # also return the batch's fall traces (evaluation.fall_traces.batch_record)


@dataclass(frozen=True)
class StopTask:
    """``n`` stop episodes after sprinting ``extent_s``."""

    sprint_model: str
    stop_model: str
    extent_s: float
    n: int
    seed: int
    want_trace: bool = False
    randomize: tuple[tuple[str, Any], ...] = ()


def _rand(task: SprintTask | StopTask) -> Any:
    from training.config import RandomizationConfig

    return RandomizationConfig(**dict(task.randomize))


def run_task(task: SprintTask | StopTask) -> dict[str, Any]:
    """Run one task; returns {"task", "episodes": [metrics...], "trace": Fig. 4a data or None,
    "fall_traces": ``fall_traces.batch_record`` or None}."""
    if isinstance(task, SprintTask):
        policy = load_batch_policy(task.model, "sprint")
        proto = SprintProtocol.paper(task.max_time_s) if task.kind == "paper" else SprintProtocol.magma()
        eps = run_sprint_batch(policy, task.n, task.seed, proto, _rand(task), task.start_mode, keep_steps=task.fall_traces)
        if task.kind == "paper":
            lines = S.start_lines_m()
            metrics = [S.paper_episode_metrics(e, lines) for e in eps]
        else:
            metrics = [S.magma_episode_metrics(e) for e in eps]
        for m, e in zip(metrics, eps):
            m["early_handover"] = e.early_handover
    else:
        sprint = load_batch_policy(task.sprint_model, "sprint")
        stop = load_batch_policy(task.stop_model, "stop")
        eps = run_stop_batch(sprint, stop, task.n, task.seed, task.extent_s, _rand(task))
        metrics = [S.stop_episode_metrics(e) for e in eps]
    trace = S.episode_trace(eps[0]) if task.want_trace and eps else None
    falls = batch_record(eps) if isinstance(task, SprintTask) and task.fall_traces else None
    return {"task": task, "episodes": metrics, "trace": trace, "fall_traces": falls}
