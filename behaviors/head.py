"""Head control: hold the head at a set yaw/pitch; never leaves every joint still.

It drives only hj1/hj2 and runs as a layer over the body behaviour. When the head is
on target it alternates the yaw speed +-``keepalive_rad_s`` every cycle: the real server
freezes a robot whose joint speeds are all exactly 0 (physics auto-disable).
"""

from __future__ import annotations

import numpy as np

from behaviors.base import Behavior, BehaviorContext, BuildOptions, MotorCommand, p_control_rad_s
from behaviors.registry import BehaviorSpec, spec_for_class

KEEPALIVE_RAD_S = 0.01


class HeadHold(Behavior):
    """Hold the head straight (yaw 0) looking slightly down (pitch ``pitch_deg``)."""

    name = "head"

    def __init__(self, options: BuildOptions, yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> None:
        self.robot = options.robot
        self.k = options.k
        self.yaw_deg, self.pitch_deg = yaw_deg, pitch_deg
        self._i_yaw = self.robot.joint_index("hj1")
        self._i_pitch = self.robot.joint_index("hj2")
        self._sign = 1.0

    def reset(self) -> None:
        self._sign = 1.0

    def step(self, ctx: BehaviorContext) -> MotorCommand:
        out = MotorCommand.idle(len(self.robot.joint_names))
        target = np.array([self.yaw_deg, self.pitch_deg])
        current = ctx.joint_deg[[self._i_yaw, self._i_pitch]]
        speed = p_control_rad_s(target, current, self.k)
        if abs(speed[0]) < KEEPALIVE_RAD_S:
            speed[0] = self._sign * KEEPALIVE_RAD_S
            self._sign = -self._sign
        out.speed_rad_s[self._i_yaw], out.speed_rad_s[self._i_pitch] = speed
        return out


def provide_behaviors() -> list[BehaviorSpec]:
    """This module's behaviours for ``behaviors.registry``: HeadHold."""
    return [spec_for_class(HeadHold)]
