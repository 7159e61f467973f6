"""Behaviour cloning: start a PPO learner from a scripted teacher.

Teachers map each env's step count since its episode began and its raw observation to an
action (N, B): ``gait_teacher`` (the sprint's ``training.gait``), and for the stop
``pose_teacher`` (hold the target pose) or ``slowdown_teacher`` (the sprint policy's action
blended into the target pose's over ``ramp_s``). ``clone_teacher`` runs the teacher in the learner's own (normalising)
vector env with Gaussian noise on the executed action (DART: the labels stay the clean
teacher action, so the policy also learns to come back from perturbed states), then fits

* the actor's mean to the gait action (MSE on the normalised observation; the policy only
  sees the paper's 80 values -- the gait's phase has to be read from the state),
* the critic to the discounted Monte-Carlo return of the collected rewards,

and sets the action std to ``action_std``. The running observation statistics of the
``VecNormalize`` come from the collection. PPO then continues from this learner
(``agent-train sprint --init-gait runs/gait_type0/best.json``, ``agent-train stop --init-stop slowdown``).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from agent.robot import nao
from training.envs import STEP_S
from training.gait import PARAM_NAMES, PeriodicGait

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CloneConfig:
    """Collection and fitting of ``clone_gait``."""

    collect_steps: int = 120_000  # env steps (all envs together) of gait rollouts
    noise_std: float = 0.05  # std of the DART noise on the executed action (x units)
    epochs: int = 30
    batch_size: int = 512
    learning_rate: float = 1e-3
    action_std: float = 0.1  # the PPO policy's action std after cloning
    gamma: float = 0.99


def load_gait_params(path: Path) -> np.ndarray:
    """The parameter vector of a ``best.json`` written by ``training.gait_search`` (ValueError if malformed)."""
    try:
        data = json.loads(Path(path).read_text())
        return np.array([float(data["params"][k]) for k in PARAM_NAMES])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a gait file of training.gait_search ({e})") from e


#: (N,) env steps since the episode began, (N, D) raw observations -> (N, B) actions
Teacher = Callable[[np.ndarray, np.ndarray], np.ndarray]


def gait_teacher(params: np.ndarray, robot_type: int, n: int) -> Teacher:
    """The periodic gait ``params`` for ``n`` envs, timed from each episode's start."""
    gait = PeriodicGait(np.repeat(np.asarray(params, float)[None], n, axis=0), nao(robot_type))
    return lambda t_steps, obs: gait.actions(t_steps * STEP_S)


def pose_teacher(body_pose_deg: np.ndarray, robot_type: int, n: int) -> Teacher:
    """Always the action whose targets are ``body_pose_deg`` (B,) (body-joint order)."""
    x = _pose_action(body_pose_deg, robot_type)
    return lambda t_steps, obs: np.repeat(x, len(t_steps), axis=0)


def slowdown_teacher(sprint_policy: Callable[[np.ndarray], np.ndarray], body_pose_deg: np.ndarray, robot_type: int,
                     ramp_s: float = 1.0) -> Teacher:
    """``(1 - w) * sprint_policy(obs) + w * pose action`` with w = t / ``ramp_s`` (clipped to 1):
    keep running, with the gait fading into the target pose."""
    x = _pose_action(body_pose_deg, robot_type)

    def teach(t_steps: np.ndarray, obs: np.ndarray) -> np.ndarray:
        w = np.clip(np.asarray(t_steps) * STEP_S / max(ramp_s, 1e-9), 0.0, 1.0)[:, None]
        return (1.0 - w) * np.asarray(sprint_policy(obs), float) + w * x

    return teach


def _pose_action(body_pose_deg: np.ndarray, robot_type: int) -> np.ndarray:
    from agent.action import action_from_targets

    return np.clip(action_from_targets(np.asarray(body_pose_deg, float)[None], nao(robot_type)), -1.0, 1.0)


def collect(venv: Any, teacher: Teacher, cfg: CloneConfig, seed: int = 0) -> dict[str, np.ndarray]:
    """Teacher rollouts in ``venv`` (a ``VecNormalize`` in training mode: its statistics update).

    Returns raw observations, labels (clean teacher actions), rewards and dones, each (T, N, ...)."""
    n = venv.num_envs
    rng = np.random.default_rng(seed)
    venv.reset()
    obs_raw = venv.get_original_obs()
    t_steps = np.zeros(n, np.int64)
    out: dict[str, list] = {"obs": [], "act": [], "rew": [], "done": []}
    for _ in range(max(1, cfg.collect_steps // n)):
        label = teacher(t_steps, obs_raw)
        x = np.clip(label + rng.normal(0.0, cfg.noise_std, label.shape), -1.0, 1.0).astype(np.float32)
        _, _, dones, _ = venv.step(x)
        out["obs"].append(obs_raw.copy())
        out["act"].append(label.astype(np.float32))
        out["rew"].append(venv.get_original_reward().copy())
        out["done"].append(dones.copy())
        obs_raw = venv.get_original_obs()
        t_steps = np.where(dones, 0, t_steps + 1)
    return {k: np.asarray(v) for k, v in out.items()}


def discounted_returns(rew: np.ndarray, done: np.ndarray, gamma: float) -> np.ndarray:
    """(T, N) Monte-Carlo returns, restarting at episode ends (no bootstrap past the data)."""
    ret = np.zeros_like(rew, dtype=np.float64)
    acc = np.zeros(rew.shape[1])
    for t in range(len(rew) - 1, -1, -1):
        acc = rew[t] + gamma * acc * (1.0 - done[t])
        ret[t] = acc
    return ret


def fit_policy(model: Any, obs_norm: np.ndarray, act: np.ndarray, ret: np.ndarray, cfg: CloneConfig, seed: int = 0) -> dict[str, float]:
    """Fit the SB3 ``ActorCriticPolicy`` of ``model``: actor mean -> ``act``, value -> ``ret``."""
    policy = model.policy
    torch.manual_seed(seed)
    o = torch.as_tensor(obs_norm, dtype=torch.float32)
    a = torch.as_tensor(act, dtype=torch.float32)
    r = torch.as_tensor(ret, dtype=torch.float32)
    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    opt = torch.optim.Adam(params, lr=cfg.learning_rate)
    n = len(o)
    g = torch.Generator().manual_seed(seed)
    for epoch in range(cfg.epochs):
        perm = torch.randperm(n, generator=g)
        tot_a = tot_v = 0.0
        for i in range(0, n, cfg.batch_size):
            idx = perm[i:i + cfg.batch_size]
            features = policy.extract_features(o[idx])
            pi, vf = policy.mlp_extractor(features)
            loss_a = torch.mean((policy.action_net(pi) - a[idx]) ** 2)
            loss_v = torch.mean((policy.value_net(vf).squeeze(-1) - r[idx]) ** 2)
            opt.zero_grad()
            (loss_a + 0.5 * loss_v).backward()
            opt.step()
            tot_a += loss_a.item() * len(idx)
            tot_v += loss_v.item() * len(idx)
        log.info("clone epoch %d/%d: action MSE %.5f, value MSE %.4f", epoch + 1, cfg.epochs, tot_a / n, tot_v / n)
    with torch.no_grad():
        policy.log_std.fill_(math.log(cfg.action_std))
    return {"action_mse": tot_a / n, "value_mse": tot_v / n, "samples": n}


def clone_teacher(model: Any, teacher: Teacher, cfg: CloneConfig = CloneConfig(), seed: int = 0) -> dict[str, float]:
    """Collect teacher rollouts in the learner's env and fit the learner to them (see the module docstring)."""
    venv = model.get_env()
    data = collect(venv, teacher, cfg, seed)
    t, n = data["rew"].shape
    obs_norm = venv.normalize_obs(data["obs"].reshape(t * n, -1))
    ret = discounted_returns(data["rew"], data["done"].astype(float), cfg.gamma).reshape(-1)
    stats = fit_policy(model, obs_norm, data["act"].reshape(t * n, -1), ret, cfg, seed)
    episodes = int(data["done"].sum())
    stats.update(episodes=episodes, mean_step_reward=float(data["rew"].mean()))
    return stats
