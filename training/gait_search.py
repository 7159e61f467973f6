"""Optimise the parametric gait (``training.gait``) for the sprint task with CMA-ES.

    python -m training.gait_search --out runs/gait_type0 --generations 150
    python -m training.gait_search --out runs/gait_type0 --resume      # continue
    python -m training.gait_search --out runs/gait_type0_20s --init runs/gait_type0/best.json --episode-s 20 --sigma 0.15
    python -m training.gait_search --out runs/gait_type0_f4 --fix freq_hz=4.0   # search the others at a set cadence

Every candidate runs ``--repeats`` episodes of the sprint env (``training.envs.SprintEnv``:
the agent's world model, action mapping, delay and noise in the loop, placed start) for
``--episode-s`` seconds. Fitness (maximised; in m)::

    f = dx - lateral_w * |dy| - fall_w * fell + survive_w * t_survived_s

averaged over the repeats. Writes ``search.csv`` (one row per generation), ``state.json``
(CMA-ES state, to resume) and ``best.json`` (the best mean gait so far, re-evaluated on
``--repeats`` fresh episodes each generation). ``--fix NAME=VALUE`` (repeatable) holds a
parameter at a value and searches the others (``best.json`` and ``state.json`` list them under
``fixed``; a resume must name the same ones; ``state.json`` keeps the search's origin too, so
a resume needs no ``--init``).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from agent.cli_args import robot_type
from agent.robot import nao
from training.cmaes import CMAES
from training.config import RandomizationConfig, SprintConfig, parse_overrides
from training.envs import STEP_S, make_vec_env
from training.gait import PARAM_NAMES, PeriodicGait, initial_params, param_scales

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

log = logging.getLogger("training.gait_search")


@dataclass(frozen=True)
class GaitFitness:
    """Weights of the fitness (see the module docstring)."""

    lateral_w: float = 0.5
    fall_w: float = 2.0
    survive_w: float = 0.1


def rollout_gaits(venv: VecEnv, params: np.ndarray, robot_type: int, episode_s: float, action_noise: float = 0.0,
                  rng: np.random.Generator | None = None) -> dict[str, np.ndarray]:
    """Run one episode per row of ``params`` (rows = env slots) and return per-row ``dx``,
    ``dy`` (m), ``fell`` and ``t_s`` (time until the fall or the end). ``action_noise``: std of
    Gaussian noise added to every executed action (x units), to score robustness: without
    it the gait is open loop and every repeat of a candidate is the same deterministic run."""
    n = venv.num_envs
    if len(params) != n:
        raise ValueError(f"{len(params)} gaits for {n} envs")
    gait = PeriodicGait(params, nao(robot_type))
    venv.reset()
    steps = int(round(episode_s / STEP_S))
    done = np.zeros(n, bool)
    out = {"dx": np.zeros(n), "dy": np.zeros(n), "fell": np.zeros(n, bool), "t_s": np.full(n, steps * STEP_S)}
    rng = rng if rng is not None else np.random.default_rng(0)
    for k in range(steps):
        x = gait.actions(k * STEP_S)
        if action_noise > 0:
            x = np.clip(x + rng.normal(0.0, action_noise, x.shape), -1.0, 1.0)
        _, _, dones, infos = venv.step(x.astype(np.float32))
        for i in np.flatnonzero(dones & ~done):
            info = infos[i]
            if "displacement_m" in info:
                out["dx"][i], out["dy"][i] = info["displacement_m"]
            out["fell"][i] = bool(info.get("fell", False))
            out["t_s"][i] = (k + 1) * STEP_S
        done |= dones
        if done.all():
            break
    return out


def score(r: dict[str, np.ndarray], w: GaitFitness) -> np.ndarray:
    """Fitness of each ``rollout_gaits`` row (higher is better)."""
    return r["dx"] - w.lateral_w * np.abs(r["dy"]) - w.fall_w * r["fell"] + w.survive_w * r["t_s"]


def build_parser() -> argparse.ArgumentParser:
    """The gait search's argument parser."""
    p = argparse.ArgumentParser(prog="python -m training.gait_search", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--resume", action="store_true", help="continue from OUT/state.json")
    p.add_argument("--robot-type", type=robot_type, default=0)
    p.add_argument("--generations", type=int, default=150)
    p.add_argument("--popsize", type=int, default=24)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--episode-s", type=float, default=8.0)
    p.add_argument("--sigma", type=float, default=0.5, help="initial step size in units of each parameter's scale")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--action-noise", type=float, default=0.0, help="std of Gaussian noise on the executed actions (x units)")
    p.add_argument("--init", type=Path, default=None, help="start from the gait of this best.json (new search)")
    p.add_argument("--randomize", default="", help="JSON of RandomizationConfig fields for the evaluation episodes")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help=f"hold a gait parameter at a value (repeatable); names: {', '.join(PARAM_NAMES)}")
    return p


def parse_fixed(specs: list[str]) -> dict[str, float]:
    """``["freq_hz=4.0", ...]`` -> {name: value}; unknown names and bad numbers raise ValueError."""
    out: dict[str, float] = {}
    for spec in specs:
        name, sep, value = spec.partition("=")
        if not sep or name not in PARAM_NAMES:
            raise ValueError(f"--fix {spec!r}: expected NAME=VALUE with NAME one of {', '.join(PARAM_NAMES)}")
        if name in out:
            raise ValueError(f"--fix {spec!r}: {name} is already fixed")
        try:
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"--fix {spec!r}: {value!r} is not a number") from None
    if len(out) == len(PARAM_NAMES):
        raise ValueError("--fix: every parameter is fixed, nothing is left to search")
    return out


def main(argv: list[str] | None = None) -> int:
    """Run (or resume) the CMA-ES gait search; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        fixed = parse_fixed(args.fix)
        rand = RandomizationConfig(**parse_overrides("--randomize", args.randomize, RandomizationConfig)) if args.randomize \
            else RandomizationConfig()
        x0, scale = initial_params(), param_scales()
        if args.init is not None:
            from training.clone import load_gait_params

            x0 = load_gait_params(args.init)
    except (OSError, ValueError) as e:  # a bad flag, or an --init that is not a gait file
        parser.error(str(e))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    free = np.array([n not in fixed for n in PARAM_NAMES])
    for name, value in fixed.items():
        x0[PARAM_NAMES.index(name)] = value
    es = CMAES(np.zeros(int(free.sum())), args.sigma, popsize=args.popsize, seed=args.seed)
    state_file, csv_file, best_file = args.out / "state.json", args.out / "search.csv", args.out / "best.json"
    best = {"fitness": -np.inf}
    if args.resume and state_file.exists():
        state = json.loads(state_file.read_text())
        started_fixed = state.get("fixed", {})  # searches before --fix existed fixed nothing
        if started_fixed != fixed:
            parser.error(f"{state_file} was searched with --fix {started_fixed or 'none'}, this command has "
                         f"{fixed or 'none'}: resume with the --fix options the search started with")
        if "x0" in state:  # the search's origin (--init and --fix): not needed again on resume
            x0 = np.array(state["x0"], float)
        es.load_state(state)
        if best_file.exists():
            best = json.loads(best_file.read_text())
        log.info("resumed at generation %d (best %.3f)", es.generation, best["fitness"])
    w = GaitFitness()
    cfg = SprintConfig(time_limit_s=args.episode_s)  # truncation on the last step reports the displacement
    n_rows = (es.lam + 1) * args.repeats  # candidates + the current mean
    n_envs = -(-n_rows // max(args.workers, 1)) * max(args.workers, 1)  # padded with copies of the mean
    venv = make_vec_env("sprint", args.robot_type, n_envs, args.workers, args.seed + es.generation, cfg, rand)
    new_csv = not csv_file.exists() or not args.resume
    with csv_file.open("w" if new_csv else "a", newline="") as fh:
        writer = csv.writer(fh)
        if new_csv:
            writer.writerow(["generation", "wall_s", "sigma", "best_candidate", "mean_fitness", "mean_dx_m", "mean_dy_m",
                             "mean_falls", "mean_t_s"])
        t0 = time.time()
        noise_rng = np.random.default_rng(args.seed + 1000 * es.generation)
        try:
            for _ in range(args.generations):
                z = es.ask()
                cand = np.zeros((es.lam + 1, x0.size))
                cand[:, free] = np.vstack([z, es.mean[None]])
                params = x0 + cand * scale
                rows = np.repeat(params, args.repeats, axis=0)
                rows = np.vstack([rows, np.repeat(params[-1:], n_envs - n_rows, axis=0)])
                r = rollout_gaits(venv, rows, args.robot_type, args.episode_s, args.action_noise, noise_rng)
                r = {k: v[:n_rows] for k, v in r.items()}
                f = score(r, w).reshape(-1, args.repeats).mean(axis=1)
                es.tell(-f[:-1])
                mean_rows = slice(es.lam * args.repeats, None)
                stats = {k: float(np.mean(v[mean_rows])) for k, v in r.items()}
                writer.writerow([es.generation, round(time.time() - t0, 1), round(es.sigma, 4), round(float(f[:-1].max()), 3),
                                 round(float(f[-1]), 3), round(stats["dx"], 3), round(stats["dy"], 3), stats["fell"], round(stats["t_s"], 2)])
                fh.flush()
                log.info("gen %d: best cand %.3f, mean %.3f (dx %.2f m, falls %.2f, t %.1f s), sigma %.3f", es.generation,
                         f[:-1].max(), f[-1], stats["dx"], stats["fell"], stats["t_s"], es.sigma)
                if f[-1] > best["fitness"]:
                    best = {"fitness": float(f[-1]), "generation": es.generation, "params": dict(zip(PARAM_NAMES, params[-1].tolist())),
                            "episode_s": args.episode_s, "repeats": args.repeats, "action_noise": args.action_noise, "robot_type": args.robot_type,
                            "dx_m": stats["dx"], "dy_m": stats["dy"], "falls": stats["fell"], "weights": asdict(w), "fixed": fixed}
                    best_file.write_text(json.dumps(best, indent=1))
                state_file.write_text(json.dumps(dict(es.state(), fixed=fixed, x0=x0.tolist())))
        except KeyboardInterrupt:
            log.info("interrupted at generation %d", es.generation)
        finally:
            venv.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
