"""Beam to the formation position (allowed in BeforeKickOff and Goal_* only, §3.6)."""

from __future__ import annotations

from behaviors.base import Behavior, BehaviorContext, BuildOptions, MotorCommand
from behaviors.registry import BehaviorSpec, spec_for_class

BEAM_MODES = ("BeforeKickOff", "Goal_Left", "Goal_Right")


class Beam(Behavior):
    """Send one ``beam`` to ``ctx.formation_m`` (x, y, heading deg, team frame)."""

    name = "beam"

    def __init__(self, options: BuildOptions) -> None:
        self.robot = options.robot
        self.reset()

    def reset(self) -> None:
        self._sent = 0

    def is_ready(self, ctx: BehaviorContext) -> bool:
        return ctx.play_mode in BEAM_MODES

    def step(self, ctx: BehaviorContext) -> MotorCommand:
        out = MotorCommand.idle(len(self.robot.joint_names))
        if self.is_ready(ctx):
            out.beam = ctx.formation_m
            self._sent += 1
        return out

    def is_finished(self, ctx: BehaviorContext) -> bool:
        return self._sent > 0


def provide_behaviors() -> list[BehaviorSpec]:
    """This module's behaviours for ``behaviors.registry``: Beam."""
    return [spec_for_class(Beam)]
