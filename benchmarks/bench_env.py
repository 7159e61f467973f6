"""Training-environment throughput, end to end, in control (policy) steps per second.

One control step = 3 server cycles of one robot: simulation (MuJoCo), perception
(sensors + vision), the agent's world model, observation and action mapping, plus the
policy forward pass (an SB3 PPO MlpPolicy of the training size, sampling actions as
during rollouts). PPO updates are timed separately (one update on a 4096-step rollout).

    .venv/bin/python benchmarks/bench_env.py [--envs 32] [--workers 2] [--seconds 20] [--json out.json]
    .venv/bin/python benchmarks/bench_env.py --envs 32 --workers 2 --checkpoint runs/sprint_type0_gait

A fresh (random) policy falls within a few steps, so its rollouts are dominated by
episode resets; ``--checkpoint`` samples from a trained learner instead (a policy that
runs, as the envs see once training works). ``episodes_per_1k_steps`` says which case a
figure is.

Measured on the shared 2-core development machine; numbers depend on its load.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import numpy as np


def _policy(venv, checkpoint: str = ""):
    import torch
    from stable_baselines3 import PPO

    from training.config import PPOConfig
    from training.ppo import build_ppo, wrap_normalize

    torch.set_num_threads(1)
    if checkpoint:
        from training.checkpoint import checkpoint_dir
        from training.ppo import load_learner

        return load_learner(checkpoint_dir(checkpoint), venv, None)
    cfg = PPOConfig(n_envs=venv.num_envs, n_steps=max(1, -(-4096 // venv.num_envs)), n_workers=1)
    model: PPO = build_ppo(wrap_normalize(venv, cfg), cfg, seed=0, tensorboard_dir=None)
    return model


def bench_rollout(envs: int, workers: int, seconds: float, checkpoint: str = "") -> dict:
    """Control steps/s of env + policy inference (SB3 rollout loop without the update)."""
    import torch

    from training.config import RandomizationConfig, SprintConfig
    from training.envs import make_vec_env

    task = SprintConfig()
    if checkpoint:  # the run's own task (its fall rule decides how often episodes reset)
        from training.checkpoint import read_state
        from training.config import from_dict

        task = from_dict(SprintConfig, read_state(checkpoint)["task_config"])
    venv = make_vec_env("sprint", 0, envs, workers, 0, task, RandomizationConfig())
    model = _policy(venv, checkpoint)
    env = model.get_env()
    env.training = False  # a benchmark must not move a checkpoint's normalisation statistics
    obs = env.reset()
    t_env = t_pol = 0.0
    steps = episodes = 0
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        t0 = time.perf_counter()
        with torch.no_grad():
            actions, _, _ = model.policy(torch.as_tensor(obs))
        a = np.clip(actions.numpy(), -1, 1)
        t1 = time.perf_counter()
        obs, _, dones, _ = env.step(a)
        t2 = time.perf_counter()
        episodes += int(np.sum(dones))
        t_pol += t1 - t0
        t_env += t2 - t1
        steps += envs
    total = t_env + t_pol
    env.close()
    return {"envs": envs, "workers": workers, "policy": checkpoint or "fresh", "control_steps": steps,
            "control_steps_per_s": round(steps / total, 1), "episodes_per_1k_steps": round(1000 * episodes / max(steps, 1), 2),
            "env_s_per_1k_steps": round(1000 * t_env / steps, 4), "policy_s_per_1k_steps": round(1000 * t_pol / steps, 4)}


def bench_update(envs: int = 32) -> dict:
    """Seconds of one PPO update (10 epochs, batch 64) on a 4096-step rollout."""
    from training.config import RandomizationConfig, SprintConfig
    from training.envs import make_vec_env

    venv = make_vec_env("sprint", 0, envs, 0, 0, SprintConfig(), RandomizationConfig())
    model = _policy(venv)
    model.learn(total_timesteps=4096)  # fills the buffer once (and updates once)
    t0 = time.perf_counter()
    model.train()
    dt = time.perf_counter() - t0
    venv.close()
    return {"ppo_update_s_per_4096_steps": round(dt, 2)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, nargs="+", default=[16, 32, 64])
    p.add_argument("--workers", type=int, nargs="+", default=[0, 2])
    p.add_argument("--seconds", type=float, default=15.0)
    p.add_argument("--json", type=str, default="")
    p.add_argument("--no-update", action="store_true")
    p.add_argument("--checkpoint", default="", help="run/checkpoint dir whose learner samples the actions (default: a fresh policy)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    from training.envs import install_mujoco_warning_counter

    install_mujoco_warning_counter()
    results = []
    for w in args.workers:
        for n in args.envs:
            r = bench_rollout(n, w, args.seconds, args.checkpoint)
            print(json.dumps(r), flush=True)
            results.append(r)
    out = {"rollout": results}
    if not args.no_update:
        out["update"] = bench_update()
        print(json.dumps(out["update"]), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
