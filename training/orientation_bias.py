"""Heading bias of a trained sprint policy and its correction (paper §4.1).

After training, the sprint policy tends to drift by a small constant angle (the paper
measured -3 deg). We run it deterministically for many episodes in ``SprintEnv`` and
take the direction of each episode's torso displacement, atan2(dy, dx) (episodes that
travelled less than ``min_distance_m`` are ignored). The mean is the bias; the agent's
observation adds ``orientation_bias_deg`` to its orientation input
(``agent.observation.build_observation``), and setting it to the measured mean makes the
policy steer the drift away (it then "sees" the drift it produces).

    python -m training.orientation_bias models/sprint_type0.onnx --episodes 200 --write
    agent-export runs/sprint_type0 models/sprint_type0.onnx --measure-bias 200
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BiasMeasurement:
    """Direction of the sprint episodes' displacement (mean and std, deg), speed and falls."""

    mean_deg: float
    std_deg: float
    episodes: int
    mean_speed_mps: float
    fall_rate: float


def measure(policy: Callable[[np.ndarray], np.ndarray], robot_type: int, episodes: int = 200, num_envs: int = 16,
            seed: int = 123, orientation_bias_deg: float = 0.0, min_distance_m: float = 1.0, max_steps: int = 100_000) -> BiasMeasurement:
    """Run ``policy`` (obs -> action, deterministic) until ``episodes`` sprint episodes ended."""
    from training.envs import SprintEnv, install_mujoco_warning_counter

    install_mujoco_warning_counter()
    env = SprintEnv(robot_type, num_envs, seed=seed)
    env.sim.orientation_bias_deg = float(orientation_bias_deg)
    obs = env.reset()
    angles, speeds, falls, done_eps = [], [], 0, 0
    for _ in range(max_steps):
        obs, _, _, _, infos = env.step(policy(obs))
        for info in infos:
            if "episode" not in info or info.get("sim_error"):
                continue
            done_eps += 1
            falls += int(info["fell"])
            speeds.append(info["speed_mps"])
            dx, dy = info["displacement_m"]
            if np.hypot(dx, dy) >= min_distance_m:
                angles.append(np.degrees(np.arctan2(dy, dx)))
        if done_eps >= episodes:
            break
    a = np.asarray(angles)
    return BiasMeasurement(
        mean_deg=float(a.mean()) if a.size else 0.0, std_deg=float(a.std()) if a.size else 0.0, episodes=int(a.size),
        mean_speed_mps=float(np.mean(speeds)) if speeds else 0.0, fall_rate=falls / max(done_eps, 1),
    )


def write_bias_to_onnx(path: Path, bias_deg: float, out: Path | None = None) -> None:
    """Set ``orientation_bias_deg`` in an exported policy's metadata (in place or to ``out``;
    through the policy metadata writer, ``agent.policy.onnx_policy.update_metadata``)."""
    from agent.policy.onnx_policy import update_metadata

    update_metadata(path, out, orientation_bias_deg=float(bias_deg))


def measure_and_store(path: Path, episodes: int, num_envs: int = 16, seed: int = 123,
                      write: bool = True) -> BiasMeasurement | None:
    """Measure the heading bias of the sprint policy file ``path`` with its current correction
    applied and (``write``) store the corrected value; None (logged) if no episode travelled far
    enough. The correction adds up: measured with ``old`` applied, the new one is old + mean."""
    from training.envs import OnnxBatchPolicy

    pol = OnnxBatchPolicy(str(path))
    if pol.metadata.get("behavior") != "sprint":
        log.error("%s: a heading bias is measured on sprint policies, this one is %r", path, pol.metadata.get("behavior"))
        return None
    old = float(pol.metadata.get("orientation_bias_deg", 0.0))
    m = measure(pol, int(pol.metadata.get("robot_type", 0)), episodes, num_envs, seed, orientation_bias_deg=old)
    log.info("heading deviation %.2f +- %.2f deg over %d episodes with bias %.2f (speed %.2f m/s, falls %.0f%%)",
             m.mean_deg, m.std_deg, m.episodes, old, m.mean_speed_mps, 100 * m.fall_rate)
    if m.episodes == 0:
        log.error("%s: no sprint episode travelled far enough to measure a heading bias", path)
        return None
    if write:
        write_bias_to_onnx(path, old + m.mean_deg)
        log.info("orientation_bias_deg = %.2f written to %s", old + m.mean_deg, path)
    return m


def main(argv: list[str] | None = None) -> int:
    """Measure (and with ``--write`` store) a policy's heading bias; returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m training.orientation_bias", description="Measure a sprint policy's heading bias.")
    p.add_argument("model", type=Path, help="exported sprint policy (.onnx)")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--seed", type=int, default=123)
    p.add_argument("--write", action="store_true", help="store the measured bias in the model's metadata")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    m = measure_and_store(args.model, args.episodes, args.envs, args.seed, write=args.write)
    return 0 if m is not None else 1  # nothing measured (not a sprint, no long enough run): an error either way


if __name__ == "__main__":
    raise SystemExit(main())
