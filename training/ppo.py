"""Building, loading and saving the PPO learner (stable-baselines3) for one run.

The learner is SB3's ``PPO`` with an ``MlpPolicy`` of separate policy and value
networks (two hidden layers of 64 tanh units each, as OpenAI baselines' MuJoCo
humanoid solution the paper starts from), behind a ``VecNormalize`` that keeps the
running observation statistics (folded into the exported ONNX graph).
"""

from __future__ import annotations

import logging
import math
import pickle
from collections.abc import Callable
from pathlib import Path

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from training.config import PPOConfig

log = logging.getLogger(__name__)

MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"


class LinearSchedule:
    """``value * progress_remaining`` (baselines' ``schedule='linear'``); picklable."""

    def __init__(self, value: float) -> None:
        self.value = float(value)

    def __call__(self, progress_remaining: float) -> float:
        return self.value * max(progress_remaining, 0.0)


def _schedule(value: float, linear: bool) -> float | Callable[[float], float]:
    return LinearSchedule(value) if linear else value


def wrap_normalize(venv: VecEnv, cfg: PPOConfig, gamma: float | None = None) -> VecNormalize:
    """A fresh ``VecNormalize`` around ``venv`` configured by ``cfg``."""
    return VecNormalize(venv, norm_obs=cfg.norm_obs, norm_reward=cfg.norm_reward, clip_obs=cfg.clip_obs, gamma=cfg.gamma if gamma is None else gamma)


def build_ppo(venv: VecNormalize, cfg: PPOConfig, seed: int, tensorboard_dir: str | None) -> PPO:
    """A new PPO learner on ``venv``."""
    torch.set_num_threads(1)
    policy_kwargs = dict(net_arch=dict(pi=list(cfg.hidden), vf=list(cfg.hidden)), activation_fn=torch.nn.Tanh, log_std_init=0.0)
    return PPO(
        "MlpPolicy",
        venv,
        learning_rate=_schedule(cfg.learning_rate, cfg.linear_lr_schedule),
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=_schedule(cfg.clip_range, cfg.linear_lr_schedule),
        ent_coef=cfg.ent_coef,
        vf_coef=cfg.vf_coef,
        max_grad_norm=cfg.max_grad_norm,
        target_kl=cfg.target_kl,
        policy_kwargs=policy_kwargs,
        tensorboard_log=tensorboard_dir,
        seed=seed,
        device="cpu",
        verbose=0,
    )


def save_learner(model: PPO, directory: Path) -> None:
    """Model (weights + optimiser state + hyper-parameters) and normalisation stats."""
    directory.mkdir(parents=True, exist_ok=True)
    model.save(directory / MODEL_FILE)
    venv = model.get_env()
    if isinstance(venv, VecNormalize):
        venv.save(str(directory / VECNORM_FILE))


def read_normalization(directory: Path) -> VecNormalize | None:
    """The ``VecNormalize`` saved in a checkpoint directory (statistics only, no env attached),
    or None when the run had none."""
    path = Path(directory) / VECNORM_FILE
    if not path.is_file():
        return None
    with path.open("rb") as f:
        return pickle.load(f)


#: PPOConfig fields a resumed run may change (the rest are fixed by the saved networks).
RESUMABLE_FIELDS = ("learning_rate", "linear_lr_schedule", "clip_range", "target_kl", "ent_coef", "vf_coef",
                    "max_grad_norm", "n_epochs", "batch_size", "n_steps", "gamma", "gae_lambda")


def set_action_std(model: PPO, std: float) -> None:
    """Set the Gaussian policy's action std (x units) of every action dimension to ``std``."""
    with torch.no_grad():
        model.policy.log_std.fill_(math.log(std))


def load_learner(directory: Path, venv: VecEnv, tensorboard_dir: str | None, cfg: PPOConfig | None = None) -> PPO:
    """Resume: wrap ``venv`` with the saved ``VecNormalize`` stats and load the model onto it;
    with ``cfg`` its ``RESUMABLE_FIELDS`` replace the saved hyper-parameters."""
    torch.set_num_threads(1)
    vn = VecNormalize.load(str(directory / VECNORM_FILE), venv)
    vn.training = True
    custom = None
    if cfg is not None:
        custom = {f: getattr(cfg, f) for f in RESUMABLE_FIELDS if f != "linear_lr_schedule"}
        custom["learning_rate"] = _schedule(cfg.learning_rate, cfg.linear_lr_schedule)
        custom["clip_range"] = _schedule(cfg.clip_range, cfg.linear_lr_schedule)
    model = PPO.load(directory / MODEL_FILE, env=vn, device="cpu", tensorboard_log=tensorboard_dir, custom_objects=custom)
    if cfg is not None:
        vn.gamma = cfg.gamma
    return model
