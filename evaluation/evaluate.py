"""The test protocols on the embedded simulator: ``evaluate_sprint`` and ``evaluate_stop``.

Both split the episodes into batches (one batched env each), run them on ``workers``
processes and aggregate with ``evaluation.summary``. Results are plain dicts (JSON-ready
after ``json_safe``).
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from agent.handover_gate import resolve_gate
from evaluation import summary as S
from evaluation.fall_traces import ESTIMATE_ERRORS, merge_records
from evaluation.parallel import run_parallel, split_batches
from evaluation.policy import load_batch_policy
from evaluation.tasks import SprintTask, StopTask, run_task
from simulator.physics_config import engine_version
from training.config import SPRINT_START_MODES

log = logging.getLogger(__name__)

DEFAULT_BATCH = 50


def parse_extents(spec: str) -> list[float]:
    """``"a:b:step"`` (inclusive of b) or ``"a,b,c"`` -> running extents in s."""
    if ":" in spec:
        a, b, step = (float(v) for v in spec.split(":"))
        n = int(math.floor((b - a) / step + 1e-6)) + 1
        return [round(a + i * step, 6) for i in range(n)]
    return [float(v) for v in spec.split(",") if v.strip()]


def evaluate_sprint(model: str, episodes: int = 1000, workers: int = 2, batch: int = DEFAULT_BATCH, seed: int = 0,
                    max_time_s: float = 20.0, magma_episodes: int | None = None, progress: bool = True,
                    niceness: int = 0, randomize: dict[str, Any] | None = None, start_mode: str = "placed",
                    fall_traces: bool = False) -> dict[str, Any]:
    """Sprint protocols: ``episodes`` from (-14, 0) (Fig. 3/4a, 28 m, heading, flight) and
    ``magma_episodes`` (default the same number) of the magmaChallenge run benchmark.
    ``randomize``: ``training.config.RandomizationConfig`` fields applied to every robot
    (robustness; default none = the official setup). ``start_mode``: "placed" in the start
    pose (the paper's), or "keyframe", crouched into it by the runtime's ``sprint_pose``
    behaviour as in a match (``embedded.run_sprint_batch``)."""
    if start_mode not in SPRINT_START_MODES:  # fail early, in this process (SprintEnv checks it in the workers)
        raise ValueError(f"start_mode must be one of {SPRINT_START_MODES}, got {start_mode!r}")
    meta = load_batch_policy(model, "sprint").metadata  # fail early, in this process
    rand = _randomize_pairs(randomize)
    magma_n = episodes if magma_episodes is None else magma_episodes
    tasks: list[SprintTask] = []
    for j, n in enumerate(split_batches(episodes, batch)):
        tasks.append(SprintTask(str(model), "paper", n, seed + 1000 * j, max_time_s, want_trace=(j == 0), randomize=rand,
                                start_mode=start_mode, fall_traces=fall_traces))
    for j, n in enumerate(split_batches(magma_n, batch)):
        tasks.append(SprintTask(str(model), "magma", n, seed + 500_000 + 1000 * j, randomize=rand, start_mode=start_mode,
                                fall_traces=fall_traces))
    tasks.sort(key=lambda t: -t.n)
    t0 = time.time()
    paper, magma, trace, fall_records = [], [], None, []
    for out in run_parallel(run_task, tasks, workers, progress, niceness):
        task = out["task"]
        (paper if task.kind == "paper" else magma).extend(out["episodes"])
        if out["trace"] is not None:
            trace = out["trace"]
        if out["fall_traces"] is not None:
            fall_records.append((task.kind, task.seed, out["fall_traces"]))
    early = sum(e.pop("early_handover") for e in paper + magma)  # keyframe: a slot took a robot still crouching
    result = S.sprint_summary(paper, magma, S.start_lines_m())
    result.update({"model": str(model), "robot_type": meta.robot_type, "orientation_bias_deg": meta.orientation_bias_deg,
                   "simulator": "embedded", "mujoco": engine_version(), "trace": trace, "wall_time_s": round(time.time() - t0, 1), "seed": seed,
                   "randomization": dict(rand), "start_mode": start_mode,
                   "early_handovers": early})
    if fall_traces:
        from agent.observation import observation_layout
        from agent.robot import nao

        names = [n for n, _ in observation_layout(nao(meta.robot_type))] + list(ESTIMATE_ERRORS)
        result["fall_traces"] = merge_records(fall_records, names)
    return result


def evaluate_stop(sprint_model: str, stop_model: str, extents_s: list[float], episodes_per_extent: int = 100,
                  workers: int = 2, batch: int = DEFAULT_BATCH, seed: int = 0, progress: bool = True,
                  niceness: int = 0, randomize: dict[str, Any] | None = None, gate_lean_deg: float | None = None,
                  gate_max_steps: int | None = None, gate_acc_y_mps2: float | None = None, model_gate: bool = True,
                  keep_episodes: bool = False) -> dict[str, Any]:
    """The Fig. 5 sweep: ``episodes_per_extent`` stop episodes after each running extent
    (``randomize`` as in ``evaluate_sprint``). ``keep_episodes``: each row also keeps its
    episodes' metrics under ``episode_metrics``, each with its batch's ``batch_seed``.

    ``gate_lean_deg``: the hand-over is asked for at the extent and happens at the first
    policy step whose world-model forward lean is at most this (deg), at the latest
    ``gate_max_steps`` steps later (None: the stop model's, else ``MAX_WAIT_STEPS``) (and, with ``gate_acc_y_mps2``, whose forward specific
    force is at most this, m/s^2), as the runtime's gated hand-over (``agent.scheduler.Plan``)
    does. Measured exactly: the same robots are handed over at each of those steps (same
    seeds, so the same preludes) and each takes its first open step (``summary.gated_episodes``);
    that costs ``gate_max_steps + 1`` times the simulation. Without ``gate_lean_deg`` the gate
    the stop model's metadata records (``handover_gate_*``) applies unless ``model_gate`` is False."""
    from training.envs import STEP_S

    rand = _randomize_pairs(randomize)
    load_batch_policy(sprint_model, "sprint")
    meta = load_batch_policy(stop_model, "stop").metadata
    # as the runtime: the explicit gate, else the one stored with the stop model (inf: none)
    gate = resolve_gate(gate_lean_deg, gate_acc_y_mps2, gate_max_steps, meta if model_gate else None)
    phases = 1 if gate is None else gate.max_steps + 1
    sizes = split_batches(episodes_per_extent, batch)
    tasks, where = [], {}
    for i, e in enumerate(extents_s):
        for j, n in enumerate(sizes):
            for k in range(phases):  # phase k: k whole policy steps after the extent's (StopEnv rounds with rint)
                ext = float(e) if k == 0 else round(float(np.rint(float(e) / STEP_S) + k) * STEP_S, 4)
                t = StopTask(str(sprint_model), str(stop_model), ext, n, seed + 100_000 * i + 1000 * j, randomize=rand)
                if (t.extent_s, t.seed) in where:
                    raise ValueError(f"{len(sizes)} batches per extent: their seeds would collide (at most 99)")
                tasks.append(t)
                where[(t.extent_s, t.seed)] = (i, j, k)
    t0 = time.time()
    got: dict[tuple[int, int, int], list[dict[str, Any]]] = {}
    for out in run_parallel(run_task, tasks, workers, progress, niceness):
        task = out["task"]
        got[where[(task.extent_s, task.seed)]] = ([{**m, "batch_seed": task.seed} for m in out["episodes"]]
                                                  if keep_episodes else out["episodes"])
    rows = []
    for i, e in enumerate(extents_s):
        eps: list[dict[str, Any]] = []
        for j in range(len(sizes)):
            by_phase = [got[(i, j, k)] for k in range(phases)]
            eps.extend(by_phase[0] if gate is None else S.gated_episodes(by_phase, gate, STEP_S))
        rows.append(S.stop_extent_summary(e, eps))
        if keep_episodes:
            rows[-1]["episode_metrics"] = eps
    result = S.stop_summary(rows)
    result.update({"sprint_model": str(sprint_model), "stop_model": str(stop_model), "robot_type": meta.robot_type,
                   "simulator": "embedded", "mujoco": engine_version(), "wall_time_s": round(time.time() - t0, 1), "seed": seed,
                   "randomization": dict(rand)})
    if gate is not None:
        result["gate"] = gate.record()
    return result


def _randomize_pairs(randomize: dict[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """Validated ``RandomizationConfig`` fields as sorted pairs (ValueError naming a bad key)."""
    from training.config import RandomizationConfig

    try:
        cfg = RandomizationConfig(**(randomize or {}))
    except TypeError as e:
        raise ValueError(f"bad --randomize: {e}") from None
    return tuple(sorted(cfg.active().items()))


def json_safe(obj: Any) -> Any:
    """NaN/inf -> None, numpy scalars/arrays -> Python, recursively."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
