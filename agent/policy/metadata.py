"""The metadata every policy model carries, and the checks made when loading one.

A policy is an ONNX file with one float32 input ``obs`` (batch, obs_dim) and one
float32 output ``action`` (batch, act_dim) in [-1, 1] (the deterministic action).
Its ``metadata_props`` hold the keys of ``PolicyMetadata`` as strings; list-valued
and dict-valued fields are JSON. Training writes it (``agent-export``), the runtime
checks it against the robot and the observation layout it is about to run.
"""

from __future__ import annotations

import json
import math
from dataclasses import MISSING, asdict, dataclass, field, fields

FORMAT = "robocup-policy/1"


class ModelError(ValueError):
    """A model file that cannot be used: missing, corrupt, or made for something else."""


@dataclass(frozen=True)
class PolicyMetadata:
    """What an exported policy records about how it was trained and how it must be run."""

    behavior: str  # "sprint", "stop", ...
    robot_type: int
    obs_layout_version: str
    obs_dim: int
    act_dim: int
    joint_order: tuple[str, ...]  # perceptor names of the action outputs, in order
    k: float = 7.0  # indirect-control divisor: speed = (target - angle) / k, deg per 20 ms
    action_period_cycles: int = 3  # the policy acts when vision arrives, every 3rd cycle
    orientation_bias_deg: float = 0.0  # added to the orientation observation (paper §4.1)
    physics_hash: str = ""  # simulator physics configuration it was trained with
    zpredictor: str = ""  # file name (in the model's folder) of the z-predictor it was trained with
    # stop models: the hand-over gate measured with them (``agent.scheduler.Plan``): once a stop is
    # due the sprint goes on until the forward lean is at most this (deg) ...
    handover_gate_lean_deg: float | None = None
    # ... and the accelerometer's forward (torso y) value at most this (m/s^2); None = no such term
    handover_gate_acc_y_mps2: float | None = None
    # ... waiting at most this many policy steps; None = ``agent.handover_gate.MAX_WAIT_STEPS``
    handover_gate_max_steps: int | None = None
    training: dict = field(default_factory=dict)  # command, steps, wall time, seed, ...
    format: str = FORMAT

    def to_props(self) -> dict[str, str]:
        """Strings for ONNX ``metadata_props``."""
        out: dict[str, str] = {}
        for k, v in asdict(self).items():
            out[k] = json.dumps(list(v) if isinstance(v, tuple) else v) if isinstance(v, (tuple, list, dict)) else str(v)
        return out

    @classmethod
    def from_props(cls, props: dict[str, str], source: str = "model") -> "PolicyMetadata":
        """Parse ``metadata_props``; raises ModelError naming ``source`` and the problem."""
        if props.get("format") != FORMAT:
            raise ModelError(f"{source}: not a policy model of format {FORMAT!r} (format={props.get('format')!r})")
        kwargs: dict = {}
        for f in fields(cls):
            if f.name not in props:
                if f.default is MISSING and f.default_factory is MISSING:
                    raise ModelError(f"{source}: metadata key {f.name!r} is missing")
                continue
            raw = props[f.name]
            try:
                if f.name == "joint_order":
                    kwargs[f.name] = tuple(json.loads(raw))
                elif f.name == "training":
                    kwargs[f.name] = json.loads(raw)
                elif f.name in ("robot_type", "obs_dim", "act_dim", "action_period_cycles"):
                    kwargs[f.name] = int(raw)
                elif f.name == "handover_gate_max_steps":
                    kwargs[f.name] = None if raw in ("", "None") else int(raw)
                    if kwargs[f.name] is not None and kwargs[f.name] < 0:
                        raise ValueError("negative")
                elif f.name in ("k", "orientation_bias_deg"):
                    kwargs[f.name] = float(raw)
                elif f.name in ("handover_gate_lean_deg", "handover_gate_acc_y_mps2"):
                    kwargs[f.name] = None if raw in ("", "None") else float(raw)
                    if kwargs[f.name] is not None and math.isnan(kwargs[f.name]):
                        raise ValueError("NaN")  # a NaN gate would never open
                else:
                    kwargs[f.name] = raw
            except (ValueError, TypeError) as e:
                raise ModelError(f"{source}: metadata key {f.name!r} has a bad value {raw!r} ({e})") from None
        return cls(**kwargs)

    def check(self, *, robot_type: int, obs_layout_version: str, obs_dim: int, joint_order: tuple[str, ...], source: str = "model") -> None:
        """Raise ModelError if this model was made for another robot or observation."""
        problems = []
        if self.robot_type != robot_type:
            problems.append(f"robot type {self.robot_type} != {robot_type}")
        if self.obs_layout_version != obs_layout_version:
            problems.append(f"observation layout {self.obs_layout_version!r} != {obs_layout_version!r}")
        if self.obs_dim != obs_dim:
            problems.append(f"obs_dim {self.obs_dim} != {obs_dim}")
        if tuple(self.joint_order) != tuple(joint_order):
            problems.append("joint order differs from the robot's")
        if self.act_dim != len(self.joint_order):
            problems.append(f"act_dim {self.act_dim} != {len(self.joint_order)} joints")
        if problems:
            raise ModelError(f"{source}: made for something else: " + "; ".join(problems))
