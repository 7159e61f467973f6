"""Configuration dataclasses for the training environments and PPO.

Everything a run depends on lives here, as frozen dataclasses that serialise to
plain dicts (``asdict``) for the run's JSON files and the exported metadata.
"""

from __future__ import annotations

import json
import numbers
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RandomizationConfig:
    """Domain-randomisation hooks (all off by default = the official match setup).

    Every field is a magnitude; the environment samples uniformly in ``[-m, m]``
    (or ``[1-m, 1+m]`` for scales) per robot at each reset. Fields the simulator
    cannot honour are reported by ``training.envs.unsupported_randomization``.

    mass_scale           relative body-mass spread (0.05 = +-5 %)
    com_offset_m         centre-of-mass shift per body, m
    joint_offset_deg     constant calibration offset added to each joint reading, deg
    friction_scale       relative ground-friction spread
    motor_torque_scale   relative spread of the 10 N*m torque limit
    motor_speed_scale    relative spread of the joint speed limit
    sensor_noise         std of extra Gaussian noise on gyro (deg/s) / acc (m/s^2) / joints (deg), as a
                         multiple of one reading quantum (0.01); 0 = only the server's rounding
    extra_latency_cycles maximum extra action latency (0..2 cycles, sampled per episode)
    vision_drop_prob     probability that a vision message is lost
    beam_noise           apply the server's beam noise (+-0.05 m, +-10 deg)
    heading_deg          extra uniform initial-heading spread, deg
    """

    mass_scale: float = 0.0
    com_offset_m: float = 0.0
    joint_offset_deg: float = 0.0
    friction_scale: float = 0.0
    motor_torque_scale: float = 0.0
    motor_speed_scale: float = 0.0
    sensor_noise: float = 0.0
    extra_latency_cycles: int = 0
    vision_drop_prob: float = 0.0
    beam_noise: bool = False
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(v, (bool, np.bool_)):
                    raise ValueError(f"RandomizationConfig.{f.name} must be true or false, got {v!r}")
                continue
            integral = f.type in ("int", int)
            ok = isinstance(v, numbers.Integral if integral else numbers.Real) and not isinstance(v, (bool, np.bool_))
            if not ok or v < 0:
                kind = "integer" if integral else "number"
                raise ValueError(f"RandomizationConfig.{f.name} must be a non-negative {kind}, got {v!r}")

    def active(self) -> dict[str, Any]:
        """The fields that differ from their defaults."""
        default = RandomizationConfig()
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) != getattr(default, f.name)}


#: How a sprint episode can start (``SprintEnv``, ``agent-eval sprint --start``).
SPRINT_START_MODES = ("placed", "keyframe")
#: ``SprintConfig.start_mode`` for training: an episode's start, or "mixed" (both, side by side).
SPRINT_TRAINING_START_MODES = SPRINT_START_MODES + ("mixed",)


@dataclass(frozen=True)
class SprintConfig:
    """Sprint task (paper §3.5)."""

    start_x_m: float = -14.0
    start_y_m: float = 0.0
    start_heading_deg: float = 0.0  # facing +x
    fall_z_m: float = 0.27
    finish_x_m: float = 14.0
    time_limit_s: float = 15.0
    # How an episode starts (training.envs.SprintEnv): "placed" = placed in the sprint start
    # pose at rest (the default, what every run so far trained on); "keyframe" = placed
    # standing in the zero pose, then the runtime's own ``sprint_pose`` keyframe behaviour
    # crouches it until settled, as the agent starts on a real server (beam, then prepare);
    # "mixed" = both side by side (training.envs.MixedStartSprintEnv), ``keyframe_fraction`` of
    # the envs on the keyframe start, so that a policy keeps both starts.
    start_mode: str = "placed"
    keyframe_pool: int = 0  # "keyframe": extra robots running start preludes (0 = as many as envs)
    keyframe_fraction: float = 0.5  # "mixed": share of the envs on the keyframe start
    # Reward shaping (all 0 = the paper's reward, pure x progress). ``alive_bonus`` is added
    # per env step that does not end in a fall, ``fall_penalty`` subtracted on the falling step.
    alive_bonus: float = 0.0
    fall_penalty: float = 0.0
    # Also end the episode as a fall when the torso's up-vector z drops below this (0 = off;
    # 0.6 = the evaluation's fall rule, so training stops rewarding a run that eval calls a fall).
    fall_up_z: float = 0.0
    # Torso steadiness shaping (0 = off): ``tilt_rate_penalty * (w_pitch^2 + w_roll^2)`` is
    # subtracted on every step, with w the torso's pitch and roll rates (rad/s, torso frame,
    # ground truth at the end of the step); the yaw rate is free.
    tilt_rate_penalty: float = 0.0
    # Heading shaping (0 = off): ``heading_penalty * yaw_err^2`` is subtracted on every step,
    # yaw_err the torso's facing minus ``start_heading_deg`` (rad, wrapped to +-pi, ground
    # truth), so a policy that crabs (torso turned off the run) pays for it.
    heading_penalty: float = 0.0


@dataclass(frozen=True)
class StopConfig:
    """Stop task (paper §3.5). See ``training.poses`` for the target pose."""

    sprint_model: str = ""  # ONNX sprint policy run before the hand-over
    run_min_s: float = 0.42
    run_max_s: float = 1.80
    takeover_after_s: float = 1.0  # the weighted-average take-over starts 1 s after the hand-over
    takeover_ramp_s: float = 1.0  # weight of the forced target pose ramps 0 -> 1 over this time
    stable_for_s: float = 2.0  # success when stable this long
    stable_joint_err_deg: float = 5.0  # max |joint - target| over the body joints (deg) to count as stable
    stable_gyro_dps: float = 30.0  # max |torso angular velocity component| (deg/s) to count as stable
    pool: int = 0  # extra robots running sprint preludes (0 = as many as envs)
    fall_z_m: float = 0.27
    time_limit_s: float = 6.0
    survive_bonus: float = 1.0
    # v3: the falling step pays ``-fall_penalty`` instead of the survive bonus, and the
    # succeeding step also pays ``survive_bonus`` for every step left to ``time_limit_s``,
    # so ending in success is never worth less than standing on to the time limit
    fall_penalty: float = 300.0
    success_pays_remaining: bool = True
    # prelude mixture: with probability ``focus_prob`` a prelude's length is drawn from
    # [``focus_min_s``, ``focus_max_s``] instead of [``run_min_s``, ``run_max_s``], to weight a
    # phase of the run-up (e.g. the acceleration at 1.0-1.5 s); 0 = the uniform preludes
    focus_prob: float = 0.0
    focus_min_s: float = 0.0
    focus_max_s: float = 0.0
    # hard hand-overs: with probability ``lean_pick_prob`` a hand-over takes, of the prelude
    # robots that are due, the one leaning forward most (the evaluation's stop falls come
    # from the larger leans) instead of the most overdue; 0 = always the most overdue
    lean_pick_prob: float = 0.0
    # stopping distance: every step also pays ``-travel_penalty_per_m`` per metre of horizontal
    # torso path, so an episode pays it per metre travelled after the hand-over (the stop
    # needs 0.8-0.9 m from ~2 m/s; the target is 0.72 m); 0 = off
    travel_penalty_per_m: float = 0.0

    def __post_init__(self) -> None:
        if self.travel_penalty_per_m < 0.0:
            raise ValueError(f"travel_penalty_per_m must be >= 0, got {self.travel_penalty_per_m}")
        for name in ("focus_prob", "lean_pick_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.focus_prob > 0.0 and not (self.run_min_s <= self.focus_min_s <= self.focus_max_s <= self.run_max_s):
            raise ValueError(f"the focus range [{self.focus_min_s}, {self.focus_max_s}] s must lie inside "
                             f"[run_min_s, run_max_s] = [{self.run_min_s}, {self.run_max_s}] s")


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters: OpenAI baselines' MuJoCo humanoid solution + paper §3.4."""

    n_envs: int = 32
    n_steps: int = 128  # per env; n_envs * n_steps >= 4096 (paper: 4096 steps per actor batch)
    batch_size: int = 64
    n_epochs: int = 10
    learning_rate: float = 3e-4
    linear_lr_schedule: bool = True  # baselines' schedule='linear'
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    # Stop an update's epochs once the approximate KL to the rollout policy exceeds
    # 1.5 * target_kl (SB3). None = never (baselines' setting, the paper's). Without it,
    # once the action std has shrunk (~0.2) 10 epochs of 64-sample minibatches move the
    # policy by KL ~0.8 per update and clip ~80 % of the samples: learning stalls.
    target_kl: float | None = None
    hidden: tuple[int, ...] = (64, 64)
    norm_obs: bool = True
    norm_reward: bool = False
    clip_obs: float = 5.0  # baselines' RunningMeanStd policies clip to +-5
    n_workers: int = 2  # processes, each holding a batched World of n_envs / n_workers robots
    total_steps: int = 200_000_000

    def __post_init__(self) -> None:
        for name in ("learning_rate", "clip_range", "ent_coef", "vf_coef", "max_grad_norm", "gamma", "gae_lambda", "clip_obs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or v < 0:
                raise ValueError(f"PPOConfig.{name} must be a non-negative number, got {v!r}")
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs", "n_workers", "total_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 0:
                raise ValueError(f"PPOConfig.{name} must be a non-negative integer, got {v!r}")
        if self.target_kl is not None and (isinstance(self.target_kl, bool) or not isinstance(self.target_kl, numbers.Real)
                                           or self.target_kl <= 0):
            raise ValueError(f"PPOConfig.target_kl must be a positive number or null, got {self.target_kl!r}")
        if self.n_envs * self.n_steps < 4096:
            raise ValueError(f"one rollout must be >= 4096 steps, got n_envs*n_steps = {self.n_envs * self.n_steps}")
        if self.n_envs % max(1, self.n_workers):
            raise ValueError(f"n_envs ({self.n_envs}) must be a multiple of n_workers ({self.n_workers})")


def to_dict(obj: Any) -> dict[str, Any]:
    """A JSON-friendly dict of a config dataclass."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(obj).items()}


def parse_overrides(flag: str, text: str, config: Any) -> dict[str, Any]:
    """The JSON object a command-line flag gives for ``config`` (a config dataclass or instance), its keys
    checked against the fields; ValueError names the flag and, for unknown keys, the known ones."""
    try:
        over = json.loads(text)
    except ValueError as e:
        raise ValueError(f"{flag}: not valid JSON ({e})") from None
    if not isinstance(over, dict):
        raise ValueError(f"{flag} must be a JSON object")
    names = [f.name for f in fields(config)]
    unknown = sorted(set(over) - set(names))
    if unknown:
        raise ValueError(f"{flag}: unknown keys {unknown} (known: {', '.join(names)})")
    return over


def from_dict(cls: type, data: dict[str, Any]) -> Any:
    """Rebuild a config dataclass, ignoring unknown keys (older/newer files)."""
    names = {f.name for f in fields(cls)}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items() if k in names}
    return cls(**kw)
