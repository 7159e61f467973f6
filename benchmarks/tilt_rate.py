"""How hard a sprint policy rocks its torso: squared pitch + roll rate per env step.

Calibrates ``SprintConfig.tilt_rate_penalty`` against the progress reward:

    .venv/bin/python benchmarks/tilt_rate.py runs/sprint_type0_lr15/sprint_253.9M.onnx [MORE.onnx ...]

Runs each export deterministically in ``SprintEnv`` (placed start, the eval's fall rule, no
randomisation) on 16 robots for 200 env steps, skips the first 20 (the start), and prints the
mean / median / 99th percentile of ``w_pitch^2 + w_roll^2`` ((rad/s)^2, ground truth, torso
frame) and the mean progress reward per step (m).
"""

from __future__ import annotations

import argparse

import numpy as np

from evaluation.policy import load_batch_policy
from training.config import SprintConfig
from training.envs import SprintEnv


def tilt_rate_stats(model: str, envs: int = 16, steps: int = 200, skip: int = 20, seed: int = 11) -> dict[str, float]:
    """Squared torso pitch + roll rate ((rad/s)^2) and progress (m) per env step of one export."""
    policy = load_batch_policy(model, "sprint")
    env = SprintEnv(0, envs, seed=seed, cfg=SprintConfig(fall_up_z=0.6))
    obs = env.reset()
    rate_sq, progress = [], []
    for _ in range(steps):
        obs, rew, _, _, _ = env.step(policy(obs))
        w = env.sim.world.torso_angvel_rad_s()
        rate_sq.append(w[:, 0] ** 2 + w[:, 1] ** 2)
        progress.append(rew)
    sq, pr = np.array(rate_sq[skip:]), np.array(progress[skip:])
    return {"rate_sq_mean": float(sq.mean()), "rate_sq_median": float(np.median(sq)),
            "rate_sq_p99": float(np.percentile(sq, 99)), "rms_rad_s": float(np.sqrt(sq.mean())),
            "progress_m_per_step": float(pr.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", help="sprint ONNX exports")
    args = ap.parse_args()
    for m in args.models:
        s = tilt_rate_stats(m)
        print(f"{m}: w^2 mean {s['rate_sq_mean']:.2f} median {s['rate_sq_median']:.2f} p99 {s['rate_sq_p99']:.2f} "
              f"(rms {s['rms_rad_s']:.2f} rad/s); progress {s['progress_m_per_step']:.4f} m/step")


if __name__ == "__main__":
    main()
