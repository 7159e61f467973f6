"""Get up after a fall: keyframe sequences from lying face down or on the back.

Both are fast, dynamic motions played as timed trajectories (``_GetUp.step``), adapted from
the structure of FC Portugal's public Get_Up_Front/Get_Up_Back slot behaviours and tuned by
search in the embedded simulator (type 0, 10 N*m motors, 7 deg/cycle):

Front: gather (arms down, legs straight; held until the body is still), arms forward under
the chest, a jerk of hips and knees into a tuck, a kick with the thighs splayed by hip
yaw-pitch into a frog squat, legs together with the arms swung back to bring the weight over
the feet, then a deep squat with the arms half forward, a half squat and the stand.
Back: gather, throw the legs up and swing them down with the arms (the rebound sits the
torso up), tuck the legs under the hips into a frog squat, then rise as from the front.
About 2.7-3.0 s each; the robot ends in ``STAND_POSE`` (torso z 0.377 m).

Joint signs (SimSpark NAO): shoulder pitch aj1 -90 = arm along the body pointing down,
0 = arm forward; hip pitch lj3 + = thigh forward (flexion); knee lj4 - = flexion;
ankle lj5 + = toes up relative to the shank; lj2/aj2 mirrored (see ``_pose``).
"""

from __future__ import annotations

import numpy as np

from behaviors.base import CYCLE_S, BehaviorContext, MotorCommand
from behaviors.fall import BACK, FRONT, FallDetector
from behaviors.keyframe import Keyframe, KeyframeBehavior
from behaviors.registry import BehaviorSpec, spec_for_class


def _pose(yp: float = 0.0, roll: float = 0.0, hip: float = 0.0, knee: float = 0.0, ankle: float = 0.0,
          aroll: float = 0.0, arm: float = -90.0, arm_out: float = 0.0, eyaw: float = 90.0,
          eroll: float = 0.0) -> dict[str, float]:
    """A left/right symmetric pose (deg) in perceptor names from side-neutral angles.

    ``yp`` hip yaw-pitch (lj1, - splays the thighs), ``roll`` hip roll (+ = leg outward),
    ``hip`` hip pitch (+ = thigh forward), ``knee`` (- = flexion), ``ankle`` (+ = toes up),
    ``aroll`` ankle roll, ``arm`` shoulder pitch (-90 down, 0 forward, 90 up), ``arm_out``
    shoulder roll (+ = arm outward), ``eyaw``/``eroll`` elbow yaw/roll (mirrored on the left).
    """
    return {"rlj1": yp, "llj1": yp, "rlj2": -roll, "llj2": roll, "rlj3": hip, "llj3": hip,
            "rlj4": knee, "llj4": knee, "rlj5": ankle, "llj5": ankle, "rlj6": -aroll, "llj6": aroll,
            "raj1": arm, "laj1": arm, "raj2": -arm_out, "laj2": arm_out, "raj3": eyaw, "laj3": -eyaw,
            "raj4": eroll, "laj4": -eroll}


_ZERO = _pose()

_FRONT_KEYFRAMES = (
    Keyframe(_ZERO, 0.40),  # gather: arms down, legs straight; held until still
    Keyframe(_pose(yp=-5, roll=14.6, hip=6.8, knee=-0.4, ankle=0.2, aroll=-5.2, arm=23.9, arm_out=9.8, eyaw=-6.9, eroll=-1), 0.192),  # arms forward under the chest, legs apart
    Keyframe(_pose(yp=1, roll=-22.4, hip=100, knee=-130, ankle=75, aroll=-7.3, arm=2.8, arm_out=17.1, eyaw=-27.1, eroll=-1), 0.08),  # jerk the hips and knees into a tuck
    Keyframe(_pose(yp=-14.8, roll=37.4, hip=7.7, knee=-91.4, ankle=-0.4, aroll=-24, arm=8.5, arm_out=7.8, eyaw=5.7, eroll=-1), 0.08),
    Keyframe(_pose(yp=-89.4, roll=14.2, hip=-3.4, knee=-103.9, ankle=-45, aroll=-21.9, arm=-0.5, arm_out=-1, eyaw=-0.2, eroll=-1), 0.02),  # kick: splay the thighs (hip yaw-pitch), toes pointed
    Keyframe(_pose(yp=-1, roll=-4.3, hip=-1.6, knee=1, ankle=4.3, aroll=-3.3, arm=50.1, arm_out=-1, eyaw=-6, eroll=-1), 0.02),
    Keyframe(_pose(yp=-60.7, roll=15.5, hip=-1.5, knee=-121.5, ankle=44.1, aroll=-10.8, arm=-4.7, arm_out=-1, eyaw=4, eroll=-1), 0.02),
    Keyframe(_pose(yp=-58.6, roll=31.8, hip=100, knee=-123.1, ankle=38.8, aroll=-37.3, arm=-4.5, arm_out=6.2, eyaw=12.4, eroll=-1), 0.04),  # frog squat: thighs splayed, knees under the chest
    Keyframe(_pose(yp=-62.1, roll=45, hip=100, knee=-130, ankle=35.7, aroll=-33.2, arm=-19.5, arm_out=0.2, eyaw=20.6, eroll=8.6), 0.14),
    Keyframe(_pose(yp=-0.7, roll=7.3, hip=60.9, knee=-113.9, ankle=59, aroll=7.9, arm=-120, arm_out=37.8, eyaw=47.9, eroll=-1), 0.59),  # legs together, arms swung back: weight over the feet
    Keyframe(_pose(hip=45.2, knee=-117.5, ankle=68.5, arm=-49.8), 0.24),  # deep squat, arms half forward as a counterweight
    Keyframe(_pose(hip=20.4, knee=-93.8, ankle=57.3, arm=-49.8), 0.45),  # rise through a half squat
    Keyframe(_pose(hip=15, knee=-30, ankle=15), 0.43),  # stand (STAND_POSE)
)

#: The back sequence ends in a frog squat like the front one and rises the same way.
_BACK_KEYFRAMES = (
    Keyframe(_ZERO, 0.40),  # gather; held until still
    Keyframe(_pose(yp=-57.7, roll=13.5, hip=66.2, knee=1, ankle=-0.7, aroll=-37.6, arm=47.3, arm_out=-1, eyaw=-120, eroll=76.8), 0.02),  # jerk: hips flexed, arms forward
    Keyframe(_pose(yp=-33.4, roll=8.2, hip=33.2, knee=1, ankle=60.7, aroll=-22.1, arm=-13.9, arm_out=44.3, eyaw=120, eroll=90), 0.3044),  # swing: legs back down, arms out: the rebound sits the torso up
    Keyframe(_pose(yp=-33.4, roll=8.3, hip=100, knee=1, ankle=-45, aroll=-45, arm=45.7, arm_out=-1, eyaw=-91.6, eroll=14), 0.3461),  # throw the straight legs up, arms forward
    Keyframe(_pose(yp=-90, roll=19.5, hip=80.7, knee=-71.3, ankle=-45, aroll=25, arm=43.3, arm_out=95, eyaw=82.9, eroll=-1), 0.192),  # roll forward: knees in, thighs splayed
    Keyframe(_pose(yp=1, roll=45, hip=60.8, knee=-130, ankle=9.1, aroll=-26.4, arm=-38.4, arm_out=21.1, eyaw=-82.7, eroll=44.9), 0.0453),  # tuck: knees fully bent, feet under the hips
    Keyframe(_pose(yp=-18.4, roll=34, hip=100, knee=-128.3, ankle=31, aroll=-31.8, arm=38.9, arm_out=6.9, eyaw=13.8, eroll=-1), 0.2107),  # frog squat
) + _FRONT_KEYFRAMES[-3:]


class _GetUp(KeyframeBehavior):
    """Keyframes played as timed trajectories: each keyframe's targets are reached by linear
    interpolation from the previous keyframe's targets over its duration (the first starts at
    the measured angles); each cycle commands the step to the interpolated target, less the
    step still in flight (the server applies a reply one cycle late), at most the joint's
    speed limit. A dynamic motion needs this: the P-control of ``KeyframeBehavior`` lags."""

    side = ""
    timeout_s = 1.0
    tolerance_deg = 4.0
    still_gyro_dps = 10.0  # the first keyframe (limbs gathered) ends only once the body is this still ...
    still_cycles = 4  # ... for this many consecutive cycles
    still_wait_s = 1.0  # ... or this long after its duration

    def reset(self) -> None:
        super().reset()
        self._from_deg: np.ndarray | None = None  # interpolation start of the current keyframe
        self._in_flight_deg = np.zeros(len(self.robot.joint_names))  # last commanded step
        self._still = 0  # consecutive still cycles

    def is_ready(self, ctx: BehaviorContext) -> bool:
        det = FallDetector(settle_cycles=1, alpha=1.0)
        return det.update(ctx) == self.side

    def step(self, ctx: BehaviorContext) -> MotorCommand:
        if self._from_deg is None:
            self._from_deg = np.asarray(ctx.joint_deg, float).copy()
        kf = self.keyframes[self._index]
        target = self._targets[self._index]
        progress = min(1.0, (self._elapsed_s + CYCLE_S) / kf.duration_s)
        goal = self._from_deg + (target - self._from_deg) * progress
        step_deg = np.clip(goal - ctx.joint_deg - self._in_flight_deg, -self._max_step, self._max_step)
        self._in_flight_deg = np.nan_to_num(step_deg, nan=0.0)
        self._elapsed_s += CYCLE_S
        self._still = self._still + 1 if float(np.max(np.abs(ctx.gyro_dps))) <= self.still_gyro_dps else 0
        waiting = (self._index == 0 and self._still < self.still_cycles
                   and self._elapsed_s < kf.duration_s + self.still_wait_s)
        if self._elapsed_s >= kf.duration_s - 1e-9 and not waiting and self._index < len(self.keyframes) - 1:
            self._from_deg = np.where(np.isnan(target), self._from_deg, target)
            self._index += 1
            self._elapsed_s = 0.0
        return MotorCommand(np.deg2rad(step_deg) / CYCLE_S)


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
    """This module's behaviours for ``behaviors.registry``: the two get-ups."""
    return [spec_for_class(GetUpFront), spec_for_class(GetUpBack)]
