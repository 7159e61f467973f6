"""Get up after a fall: keyframe sequences from lying face down or on the back.

Joint signs (SimSpark NAO): shoulder pitch aj1 -90 = arm along the body pointing down,
0 = arm forward; hip pitch lj3 + = thigh forward (flexion); knee lj4 - = flexion;
ankle lj5 + = toes up relative to the shank.

Front (face down): stretch the arms forward above the head, swing them down under the
chest to push it up while tucking the legs under the hips (deep squat on the knees),
shift the weight back over the feet, rise through the sprint crouch to the stand.
Back: arms point to the feet, push them further back against the ground to sit up while
tucking the legs, throw the arms forward to bring the weight over the feet, then rise.
"""

from __future__ import annotations

from behaviors.base import BehaviorContext
from behaviors.fall import BACK, FRONT, FallDetector
from behaviors.keyframe import SPRINT_START_POSE, STAND_POSE, Keyframe, KeyframeBehavior
from behaviors.registry import BehaviorSpec, spec_for_class


def _legs(hip: float, knee: float, ankle: float, **extra: float) -> dict[str, float]:
    pose = {"rlj3": hip, "llj3": hip, "rlj4": knee, "llj4": knee, "rlj5": ankle, "llj5": ankle}
    pose.update(extra)
    return pose


_FRONT_KEYFRAMES = (
    Keyframe(_legs(0, 0, 0, raj1=0, laj1=0, raj2=-20, laj2=20), 0.3),  # arms forward, legs straight
    Keyframe(_legs(60, -90, 0, raj1=-70, laj1=-70, raj2=-20, laj2=20, raj4=30, laj4=-30), 0.4),  # push chest up
    Keyframe(_legs(100, -130, 50, raj1=-100, laj1=-100, raj2=-10, laj2=10), 0.4),  # knees under hips
    Keyframe(_legs(100, -130, 75, raj1=-30, laj1=-30), 0.4),  # weight back over the feet
    Keyframe(_legs(60, -110, 50, raj1=0, laj1=0), 0.5),  # deep squat, arms forward as counterweight
    Keyframe(SPRINT_START_POSE, 0.6),
    Keyframe(STAND_POSE, 0.5),
)

_BACK_KEYFRAMES = (
    Keyframe(_legs(0, 0, 0, raj1=-90, laj1=-90, raj2=-30, laj2=30), 0.3),  # arms beside the body
    Keyframe(_legs(90, -130, 40, raj1=-120, laj1=-120, raj2=-30, laj2=30), 0.5),  # push back, tuck legs: sit up
    Keyframe(_legs(100, -130, 60, raj1=30, laj1=30, raj2=-10, laj2=10), 0.35),  # throw arms forward
    Keyframe(_legs(100, -130, 75, raj1=0, laj1=0), 0.4),  # weight over the feet
    Keyframe(_legs(60, -110, 50, raj1=0, laj1=0), 0.5),
    Keyframe(SPRINT_START_POSE, 0.6),
    Keyframe(STAND_POSE, 0.5),
)


class _GetUp(KeyframeBehavior):
    side = ""
    timeout_s = 2.0

    def is_ready(self, ctx: BehaviorContext) -> bool:
        det = FallDetector(settle_cycles=1, alpha=1.0)
        return det.update(ctx) == self.side


class GetUpFront(_GetUp):
    """Get up from lying face down."""

    name = "getup_front"
    side = FRONT
    keyframes = _FRONT_KEYFRAMES


class GetUpBack(_GetUp):
    """Get up from lying on the back."""

    name = "getup_back"
    side = BACK
    keyframes = _BACK_KEYFRAMES


def provide_behaviors() -> list[BehaviorSpec]:
    return [spec_for_class(GetUpFront), spec_for_class(GetUpBack)]
