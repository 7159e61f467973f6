"""Would a hand-over gated on the gait phase make the stop safer? A measurement, not a model.

A stop episode of ``agent-eval stop`` runs the sprint for an extent, then the stop policy.
This runs the same episodes (``evaluation.embedded.run_stop_batch``, same seeds) for
``--phases`` consecutive extents one policy step (60 ms) apart, i.e. over one gait
period. With equal seeds the prelude of a robot is the same run in every phase (checked:
its torso position at the earlier hand-over is identical), so the phases are the same
sprint handed over at successive policy steps. A gate ``g`` (a rule on what the agent
knows at a policy step: the world model's forward lean, its pitch rate, a fall risk learnt
from the observation) then hands each robot over at the first phase where ``g`` holds (the
last phase if none does), and its outcome is that phase's episode. Reported per gate: falls
per 100 and the mean delay (s); for reference, the fall rate at every fixed phase.

    .venv/bin/python benchmarks/handover_gate.py \
        --sprint-model runs/sprint_type0_explore/sprint_90.5M.onnx --stop-model STOP.onnx \
        --extent 4.0 --phases 5 --episodes 200 --out benchmarks/handover_gate.json
"""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.parallel import run_parallel, split_batches
from evaluation.summary import first_open_phase
from training.envs import STEP_S  # one policy step (3 cycles of 20 ms)

#: observation entry of the torso's pitch rate (deg/s; x = right)
GYRO_PITCH = "gyro_x"


@dataclass(frozen=True)
class PhaseTask:
    sprint_model: str
    stop_model: str
    extent_s: float
    n: int
    seed: int
    batch: int  # index of the batch within the phase (robots are matched across phases by it)


def run_phase_task(task: PhaseTask) -> dict[str, Any]:
    """One batch of stop episodes; compact per-robot arrays."""
    from agent.observation import observation_layout
    from agent.robot.nao import nao
    from evaluation.embedded import run_stop_batch
    from evaluation.policy import load_batch_policy

    stop = load_batch_policy(task.stop_model, "stop")
    eps = run_stop_batch(load_batch_policy(task.sprint_model, "sprint"), stop, task.n, task.seed, task.extent_s)
    pitch = [name for name, _ in observation_layout(nao(stop.metadata.robot_type))].index(GYRO_PITCH)
    return {"task": task,
            "fell": np.array([e.fell for e in eps]),
            "lean_deg": np.array([e.handover_lean_deg for e in eps]),
            "gyro_pitch_dps": np.array([float(e.handover_obs[pitch]) for e in eps]),
            "obs": np.stack([e.handover_obs for e in eps]),
            "handover": np.array([e.handover for e in eps]),
            "xyz_m": [e.xyz_m for e in eps]}


def gated_outcome(fell: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fell, phase) per robot: the first phase (axis 0) where ``ok`` holds, else the last."""
    first = first_open_phase(ok)
    return fell[first, np.arange(fell.shape[1])], first


def simulate(a: argparse.Namespace) -> dict[str, np.ndarray | bool]:
    """Per-phase (K, N) arrays: fell, lean_deg, gyro_pitch_dps, obs (K, N, D); and the prelude check."""
    sizes = split_batches(a.episodes, a.batch)
    tasks = [PhaseTask(a.sprint_model, a.stop_model, round(a.extent + j * STEP_S, 4), n, a.seed + 1000 * b, b)
             for j in range(a.phases) for b, n in enumerate(sizes)]
    res: dict[tuple[float, int], dict[str, Any]] = {}
    for out in run_parallel(run_phase_task, tasks, a.workers, progress=True):
        res[(out["task"].extent_s, out["task"].batch)] = out
    extents = sorted({t.extent_s for t in tasks})

    def stack(key: str) -> np.ndarray:
        return np.stack([np.concatenate([res[(e, b)][key] for b in range(len(sizes))]) for e in extents])

    # the same sprint in every phase: robot i's torso at phase j's hand-over, as phase j+1 recorded it
    same = True
    for j in range(len(extents) - 1):
        for b in range(len(sizes)):
            a0, a1 = res[(extents[j], b)], res[(extents[j + 1], b)]
            h = int(a0["handover"][0])
            same &= all(np.array_equal(x0[h], x1[h]) for x0, x1 in zip(a0["xyz_m"], a1["xyz_m"]))
    return {"extents_s": np.array(extents), "fell": stack("fell"), "lean_deg": stack("lean_deg"),
            "gyro_pitch_dps": stack("gyro_pitch_dps"), "obs": stack("obs"), "same_prelude": np.array(same)}


def _logistic_fit(x: np.ndarray, y: np.ndarray, l2: float, iters: int = 50) -> np.ndarray:
    """Ridge-penalised logistic regression by Newton steps; weights (D + 1,), bias last."""
    xb = np.c_[x, np.ones(len(x))]
    w = np.zeros(xb.shape[1])
    reg = l2 * np.r_[np.ones(x.shape[1]), 0.0]
    for _ in range(iters):
        p = 1.0 / (1.0 + np.exp(-xb @ w))
        h = (xb * (p * (1 - p))[:, None]).T @ xb + np.diag(reg)
        w -= np.linalg.solve(h, xb.T @ (p - y) + reg * w)
    return w


def risk_gate(fell: np.ndarray, feats: np.ndarray, quantile: float, l2: float = 10.0, seed: int = 0) -> tuple[float, float]:
    """Two-fold cross-validated gate on a learnt fall risk (logistic on ``feats`` (K, N, D)):
    fit on half the robots, hand the other half over at their first phase whose predicted risk
    is in the lowest ``quantile`` %; (falls per 100, mean delay s) over both folds."""
    k, n = fell.shape
    perm = np.random.default_rng(seed).permutation(n)
    mu, sd = feats.reshape(k * n, -1).mean(0), feats.reshape(k * n, -1).std(0) + 1e-6
    z = (feats - mu) / sd
    falls, delay = [], []
    for train, test in ((perm[: n // 2], perm[n // 2:]), (perm[n // 2:], perm[: n // 2])):
        w = _logistic_fit(z[:, train].reshape(-1, z.shape[-1]), fell[:, train].reshape(-1).astype(float), l2)
        logit = np.c_[z[:, test].reshape(-1, z.shape[-1]), np.ones(k * len(test))] @ w
        risk = logit.reshape(k, len(test))
        f, first = gated_outcome(fell[:, test], risk <= np.percentile(risk, quantile))
        falls.append(f)
        delay.append(first * STEP_S)
    return float(100 * np.concatenate(falls).mean()), float(np.concatenate(delay).mean())


def analyse(d: dict[str, Any]) -> dict[str, Any]:
    fell, lean, gyro = d["fell"].astype(bool), d["lean_deg"], d["gyro_pitch_dps"]
    fixed = [{"extent_s": float(e), "falls_per_100": float(100 * fell[j].mean()), "lean_deg": float(lean[j].mean())}
             for j, e in enumerate(d["extents_s"])]
    gates: list[tuple[str, np.ndarray]] = [("none (first phase)", np.ones_like(fell))]
    for q in (20, 40, 60):
        thr = float(np.percentile(lean, q))
        gates.append((f"lean <= {thr:.1f} deg (p{q})", lean <= thr))
    thr40 = float(np.percentile(lean, 40))
    for g in (-50.0, 0.0, 50.0):
        gates.append((f"pitch rate <= {g:.0f} deg/s", gyro <= g))
        gates.append((f"lean <= {thr40:.1f} deg and pitch rate <= {g:.0f} deg/s", (lean <= thr40) & (gyro <= g)))
    rows = []
    for name, ok in gates:
        f, first = gated_outcome(fell, ok)
        rows.append({"gate": name, "falls_per_100": float(100 * f.mean()), "mean_delay_s": float(first.mean() * STEP_S),
                     "never_open_per_100": float(100 * (~ok.any(axis=0)).mean())})
    feats = np.concatenate([d["obs"], lean[..., None]], axis=-1)
    for q in (10, 20, 30, 50):
        f, delay = risk_gate(fell, feats, q)
        rows.append({"gate": f"learnt risk (observation + lean) in its lowest {q} % (2-fold CV)",
                     "falls_per_100": f, "mean_delay_s": delay})
    return {"episodes": int(fell.shape[1]), "same_prelude_in_every_phase": bool(d["same_prelude"]),
            "fixed_phase": fixed, "gates": rows,
            "falls_in_every_phase_per_100": float(100 * fell.all(axis=0).mean()),
            "falls_in_some_phase_per_100": float(100 * fell.any(axis=0).mean()),
            # how long a bad moment lasts: P(fall at step j+1 | fall at j) against P(fall at j+1)
            "next_step_fall_given_fall": [float(fell[j + 1][fell[j]].mean()) if fell[j].any() else float("nan")
                                          for j in range(fell.shape[0] - 1)],
            "next_step_fall": [float(fell[j + 1].mean()) for j in range(fell.shape[0] - 1)],
            "falls_by_lean_quintile_per_100": _by_quintile(lean.ravel(), fell.ravel())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sprint-model", required=True)
    p.add_argument("--stop-model", required=True)
    p.add_argument("--extent", type=float, default=4.0, help="first hand-over time (s)")
    p.add_argument("--phases", type=int, default=5, help="consecutive policy steps to hand over at")
    p.add_argument("--episodes", type=int, default=200, help="robots (the same ones in every phase)")
    p.add_argument("--batch", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--raw", type=Path, default=None, help="save the per-phase arrays as .npz (or, with --from-raw, read them)")
    p.add_argument("--from-raw", action="store_true", help="analyse --raw instead of simulating")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    if a.from_raw:
        d: dict[str, Any] = dict(np.load(a.raw))
    else:
        d = simulate(a)
        if a.raw:
            np.savez_compressed(a.raw, **d)
    out = {"sprint_model": a.sprint_model, "stop_model": a.stop_model, "extent_s": a.extent, "phases": int(len(d["extents_s"])),
           "seed": a.seed, **analyse(d)}
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        a.out.write_text(text + "\n")
    return 0


def _by_quintile(v: np.ndarray, fell: np.ndarray) -> list[float]:
    edges = np.percentile(v, [20, 40, 60, 80])
    q = np.searchsorted(edges, v)
    return [float(100 * fell[q == i].mean()) for i in range(5)]


if __name__ == "__main__":
    raise SystemExit(main())
