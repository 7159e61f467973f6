"""Keyframe (pose) behaviours: drive the body joints through a list of poses.

Each keyframe gives target angles (deg) for named joints (perceptor names; joints not
named are 0) and a duration: the joints move so the error closes as the keyframe's time
runs out, never faster than 1/k of the error per cycle near the end (the stable P-control
of the recordings). The last keyframe is finished once every body joint is within
``tolerance_deg`` (or after ``timeout_s``). A behaviour with ``settle_cycles > 0`` is
finished only once the robot has *settled* in the last pose: every body joint within
``tolerance_deg`` and every torso angular-velocity component within ``settle_gyro_dps``
for ``settle_cycles`` consecutive cycles (``timeout_s`` still bounds the wait). The
sprint start pose uses it: the learned sprint was trained from the pose at rest, and a
policy handed a still-swaying robot falls (the runtime's scheduler and the training
env's optional keyframe start both finish on this test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.robot import RobotSpec
from behaviors.base import (CYCLE_S, MAX_STEP_DEG, Behavior, BehaviorContext, BuildOptions,
                            MotorCommand)
from behaviors.registry import BehaviorSpec, spec_for_class

#: Crouched sprint start pose (paper Fig. 2a), perceptor names, deg.
SPRINT_START_POSE: dict[str, float] = {
    "rlj4": -60.0, "llj4": -60.0,  # knees
    "rlj3": 30.0, "llj3": 30.0,  # hip pitch
    "rlj5": 30.0, "llj5": 30.0,  # ankle pitch
    "raj1": -90.0, "laj1": -90.0,  # shoulders: arms down
    "laj3": -90.0, "raj3": 90.0,  # elbow yaw
}
#: Upright stand: slightly bent legs (hip + knee + ankle = 0 keeps the torso upright), arms down.
STAND_POSE: dict[str, float] = {
    "rlj3": 15.0, "llj3": 15.0, "rlj4": -30.0, "llj4": -30.0, "rlj5": 15.0, "llj5": 15.0,
    "raj1": -90.0, "laj1": -90.0, "raj2": -5.0, "laj2": 5.0,
}


@dataclass(frozen=True)
class Keyframe:
    """One step of a keyframe motion: joint targets (deg, by name) reached over ``duration_s``."""

    pose_deg: dict[str, float]
    duration_s: float


def pose_vector(robot: RobotSpec, pose_deg: dict[str, float], *, head: bool = False) -> np.ndarray:
    """Targets in robot joint order; unnamed body joints 0, head joints NaN unless ``head``.

    Values are clipped to each joint's range (a pose written for all types stays legal)."""
    out = np.zeros(len(robot.joint_names))
    for i, j in enumerate(robot.joints):
        if j.perceptor in robot.head_joints and not head:
            out[i] = np.nan
            continue
        out[i] = np.clip(pose_deg.get(j.perceptor, 0.0), j.min_deg, j.max_deg)
    unknown = set(pose_deg) - set(robot.joint_names)
    if unknown - {"rlj7", "llj7"}:
        raise KeyError(f"pose names joints the robot type {robot.robot_type} lacks: {sorted(unknown)}")
    return out


class KeyframeBehavior(Behavior):
    """Play ``keyframes`` once, then hold the last pose."""

    keyframes: tuple[Keyframe, ...] = ()
    tolerance_deg: float = 3.0
    timeout_s: float = 4.0  # after the last keyframe's duration
    settle_cycles: int = 0  # > 0: also require this many consecutive still cycles in the last pose
    settle_gyro_dps: float = 5.0  # "still": every torso gyro component within this

    def __init__(self, options: BuildOptions, keyframes: tuple[Keyframe, ...] | None = None,
                 name: str | None = None) -> None:
        self.robot = options.robot
        self.k = options.k
        if keyframes is not None:
            self.keyframes = keyframes
        if name is not None:
            self.name = name
        self._targets = [pose_vector(self.robot, kf.pose_deg) for kf in self.keyframes]
        self._max_step = np.array([min(MAX_STEP_DEG, np.rad2deg(j.max_speed_rad_s) * CYCLE_S) for j in self.robot.joints])
        self.reset()

    def reset(self) -> None:
        self._index = 0
        self._elapsed_s = 0.0
        self._settled = 0  # consecutive settled cycles in the last pose

    @property
    def final_target_deg(self) -> np.ndarray:
        return self._targets[-1]

    def step(self, ctx: BehaviorContext) -> MotorCommand:
        kf = self.keyframes[self._index]
        target = self._targets[self._index]
        remaining_s = max(kf.duration_s - self._elapsed_s, self.k * CYCLE_S)
        step_deg = (target - ctx.joint_deg) * (CYCLE_S / remaining_s)
        step_deg = np.clip(step_deg, -self._max_step, self._max_step)
        if self.settle_cycles > 0:
            self._update_settled(ctx)
        self._elapsed_s += CYCLE_S
        if self._elapsed_s >= kf.duration_s and self._index < len(self.keyframes) - 1:
            self._index += 1
            self._elapsed_s = 0.0
        return MotorCommand(np.deg2rad(step_deg) / CYCLE_S)

    def pose_error_deg(self, joint_deg: np.ndarray) -> float:
        err = np.abs(self.final_target_deg - joint_deg)
        return float(np.nanmax(err))

    def _update_settled(self, ctx: BehaviorContext) -> None:
        """Count consecutive cycles in the last keyframe with small joint error and gyro."""
        last = self._index == len(self.keyframes) - 1 and self._elapsed_s >= self.keyframes[-1].duration_s
        still = float(np.max(np.abs(ctx.gyro_dps))) <= self.settle_gyro_dps
        ok = last and still and self.pose_error_deg(ctx.joint_deg) <= self.tolerance_deg
        self._settled = self._settled + 1 if ok else 0

    @property
    def settled_cycles(self) -> int:
        return self._settled

    def is_finished(self, ctx: BehaviorContext) -> bool:
        if self._index < len(self.keyframes) - 1:
            return False
        if self._elapsed_s >= self.keyframes[-1].duration_s + self.timeout_s:
            return True
        if self.settle_cycles > 0:
            return self._settled >= self.settle_cycles
        return self._elapsed_s >= self.keyframes[-1].duration_s and self.pose_error_deg(ctx.joint_deg) <= self.tolerance_deg


class SprintStartPose(KeyframeBehavior):
    """Crouch into the sprint start pose (knees -60, hips 30, ankles 30, arms down)."""

    name = "sprint_pose"
    keyframes = (Keyframe(SPRINT_START_POSE, 1.0),)
    # settled at rest before the learned sprint starts (see the module docstring)
    tolerance_deg = 0.5
    settle_cycles = 5
    settle_gyro_dps = 5.0
    timeout_s = 3.0


class Stand(KeyframeBehavior):
    """Stand upright with slightly bent knees and the arms down."""

    name = "stand"
    keyframes = (Keyframe(STAND_POSE, 0.6),)


def provide_behaviors() -> list[BehaviorSpec]:
    """This module's behaviours for ``behaviors.registry``: the sprint start pose and stand."""
    return [spec_for_class(SprintStartPose), spec_for_class(Stand)]
