"""The behaviour interface: what a behaviour sees each cycle and what it returns.

A behaviour (FC Portugal style) is an object with a ``name``, ``reset()`` (called
whenever the scheduler switches to it), ``step(ctx)`` returning a ``MotorCommand``,
and ``is_ready(ctx)`` / ``is_finished(ctx)`` telling the scheduler whether it may
start now and whether it has done its job.

Units: joint angles deg (as the server reports them), joint speeds rad/s (as the
server expects them), positions m in the team frame, headings deg (0 = +x, CCW).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from agent.action import DEFAULT_K
from agent.constants import CYCLE_S, GRAVITY_MPS2
from agent.robot import RobotSpec

#: Largest P-control step, deg per cycle (paper: clip to +-7 deg per 20 ms).
MAX_STEP_DEG = 7.03


@dataclass
class BehaviorContext:
    """Everything a behaviour may read in one cycle (filled by the runtime from the world model).

    ``joint_deg`` is in ``robot.joint_names`` order. ``acc_mps2`` is the accelerometer
    (torso frame, +9.81 on z when upright). ``position_m``/``heading_deg`` are the world
    model's own estimates (team frame), None until it has one. ``observation`` builds the
    policy observation on demand (None when no builder is available).
    """

    robot: RobotSpec
    cycle: int
    time_s: float
    play_mode: str
    joint_deg: np.ndarray
    acc_mps2: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, GRAVITY_MPS2]))
    gyro_dps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vision: bool = False
    side: str = "left"
    unum: int = 1
    position_m: np.ndarray | None = None
    heading_deg: float | None = None
    torso_z_m: float | None = None
    target_m: tuple[float, float] | None = None
    formation_m: tuple[float, float, float] = (-14.0, 0.0, 0.0)  # x, y, heading deg
    up_torso: np.ndarray | None = None  # world up in the torso frame, unit; None: derive from acc
    time_left_s: float | None = None  # of the run, when it has a length
    observation: Callable[[], np.ndarray] | None = None

    def up_vector(self) -> np.ndarray:
        """World up in the torso frame (unit): the world model's estimate, else the accelerometer."""
        if self.up_torso is not None:
            return self.up_torso
        a = np.asarray(self.acc_mps2, dtype=float)
        n = float(np.linalg.norm(a))
        return a / n if n > 1e-6 else np.array([0.0, 0.0, 1.0])

    def distance_to_target_m(self) -> float | None:
        if self.target_m is None or self.position_m is None:
            return None
        return math.hypot(self.target_m[0] - self.position_m[0], self.target_m[1] - self.position_m[1])


@dataclass
class MotorCommand:
    """One cycle of output. ``speed_rad_s`` has one entry per joint (robot order);
    NaN means "this behaviour does not drive that joint" (another layer may)."""

    speed_rad_s: np.ndarray
    beam: tuple[float, float, float] | None = None  # x m, y m, heading deg (team frame)
    say: str | None = None

    @classmethod
    def idle(cls, n_joints: int) -> "MotorCommand":
        return cls(np.full(n_joints, np.nan))

    def merged_over(self, below: "MotorCommand") -> "MotorCommand":
        """This command on top of ``below``: joints this one drives win."""
        speed = np.where(np.isnan(self.speed_rad_s), below.speed_rad_s, self.speed_rad_s)
        return MotorCommand(speed, self.beam or below.beam, self.say or below.say)


def p_control_rad_s(target_deg: np.ndarray, joint_deg: np.ndarray, k: float = DEFAULT_K,
                    max_step_deg: float = MAX_STEP_DEG) -> np.ndarray:
    """Speeds that close ``1/k`` of the angle error per cycle (NaN targets give NaN)."""
    step_deg = np.clip((np.asarray(target_deg, float) - joint_deg) / k, -max_step_deg, max_step_deg)
    return np.deg2rad(step_deg) / CYCLE_S


class Behavior:
    """Base class. Subclasses set ``name`` and implement ``step``."""

    name: str = ""
    description: str = ""

    def reset(self) -> None:
        """Forget any progress; called each time the scheduler switches to this behaviour."""

    def step(self, ctx: BehaviorContext) -> MotorCommand:
        """This cycle's motor command, called once per cycle while the behaviour runs."""
        raise NotImplementedError

    def is_ready(self, ctx: BehaviorContext) -> bool:
        """Whether the behaviour can start from the current state."""
        return True

    def is_finished(self, ctx: BehaviorContext) -> bool:
        """Whether the behaviour has done its job (a continuous one never finishes)."""
        return False


@dataclass(frozen=True)
class BuildOptions:
    """What a behaviour factory may use: the robot and where the models live."""

    robot: RobotSpec
    models_dir: "object | None" = None  # pathlib.Path; None: agent.paths.models_dir()
    k: float = DEFAULT_K


BehaviorFactory = Callable[[BuildOptions], Behavior]
