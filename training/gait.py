"""A parametric periodic gait: the scripted teacher that seeds the sprint policy.

PPO from scratch needs ~10^8 steps to find a running gait (the paper: 200M steps, 73 h on
six cores); this machine does ~10^7 a session. So the sprint is bootstrapped the way many
RoboCup teams tune a walk: a handful of sinusoid parameters, optimised by CMA-ES on the
embedded simulator (``training.gait_search``), then cloned into the paper's policy network
(``training.clone``) and improved by PPO from there.

The gait lives in the policy's own action space: every control step (3 cycles, 60 ms) it
gives each body joint a target angle (deg) that ``agent.action.action_from_targets`` turns
into the policy output x in [-1, 1]; the env then applies the paper's indirect control
exactly as for a learned policy. Left leg and arm::

    q_j(t) = c_j + r(t) * (a_j sin(w t + p_j) + a2_j sin(2 w t + p2_j))     (deg)

with w = 2 pi f, and the amplitude ramp r(t) = min(1, t / ramp_s) from the sprint start
pose. The right side is the mirror image half a period later: ``q_right(t) =
s_j q_left(t - T/2)`` with s_j = +1 for joints about the lateral axis (lj1, lj3, lj4, lj5,
aj1) and -1 for the others (lj2, lj6, aj2, aj3, aj4; ``simspark-reference.md`` §1 sign
facts). Joints without a parameter keep their start-pose angle.

Parameter vector (``GAIT_PARAMS``, in this order; units deg, rad, Hz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.action import action_from_targets
from agent.robot import RobotSpec
from behaviors.keyframe import SPRINT_START_POSE

#: (name, initial value, search scale). Phases in rad, offsets c_* and amplitudes a_* in deg.
GAIT_PARAMS: tuple[tuple[str, float, float], ...] = (
    ("freq_hz", 2.0, 0.4),
    ("c_hip_pitch", 30.0, 10.0), ("a_hip_pitch", 15.0, 8.0),
    ("c_knee", -60.0, 10.0), ("a_knee", 15.0, 8.0), ("p_knee", 1.5, 1.0),
    ("a2_knee", 0.0, 5.0), ("p2_knee", 0.0, 1.5),
    ("c_ankle_pitch", 30.0, 10.0), ("a_ankle_pitch", 10.0, 8.0), ("p_ankle_pitch", 0.0, 1.0),
    ("c_hip_roll", 0.0, 4.0), ("a_hip_roll", 0.0, 5.0), ("p_hip_roll", 0.0, 1.5),
    ("c_ankle_roll", 0.0, 4.0), ("a_ankle_roll", 0.0, 5.0), ("p_ankle_roll", 0.0, 1.5),
    ("c_shoulder_pitch", -90.0, 15.0), ("a_shoulder_pitch", 20.0, 10.0), ("p_shoulder_pitch", 3.14, 1.0),
)
PARAM_NAMES: tuple[str, ...] = tuple(p[0] for p in GAIT_PARAMS)
#: joint (left name) -> (offset, amplitude, phase, 2nd-harmonic amplitude, 2nd phase) parameter names
_JOINTS: dict[str, tuple[str, str, str | None, str | None, str | None]] = {
    "llj3": ("c_hip_pitch", "a_hip_pitch", None, None, None),
    "llj4": ("c_knee", "a_knee", "p_knee", "a2_knee", "p2_knee"),
    "llj5": ("c_ankle_pitch", "a_ankle_pitch", "p_ankle_pitch", None, None),
    "llj2": ("c_hip_roll", "a_hip_roll", "p_hip_roll", None, None),
    "llj6": ("c_ankle_roll", "a_ankle_roll", "p_ankle_roll", None, None),
    "laj1": ("c_shoulder_pitch", "a_shoulder_pitch", "p_shoulder_pitch", None, None),
}
RAMP_S = 0.5


def initial_params() -> np.ndarray:
    """The starting parameter vector (``GAIT_PARAMS`` order and units)."""
    return np.array([p[1] for p in GAIT_PARAMS])


def param_scales() -> np.ndarray:
    """Per-parameter search scales (``GAIT_PARAMS`` order and units)."""
    return np.array([p[2] for p in GAIT_PARAMS])


def mirror_sign(joint: str) -> float:
    """Sign that mirrors a joint angle to the other side: +1 for lj1/lj3/lj4/lj5/lj7/aj1
    (lateral axis), -1 for lj2/lj6/aj2/aj3/aj4 (``simspark-reference.md`` §1 sign facts)."""
    kind, num = joint[1:3], joint[3]
    return -1.0 if (kind == "lj" and num in "26") or (kind == "aj" and num in "234") else 1.0


@dataclass(frozen=True)
class PeriodicGait:
    """A batch of gaits: ``params`` (N, P) rows in ``PARAM_NAMES`` order, for ``robot``."""

    params: np.ndarray
    robot: RobotSpec
    ramp_s: float = RAMP_S

    def __post_init__(self) -> None:
        p = np.atleast_2d(np.asarray(self.params, float))
        if p.shape[1] != len(PARAM_NAMES):
            raise ValueError(f"gait parameters need {len(PARAM_NAMES)} columns ({', '.join(PARAM_NAMES)}), got {p.shape[1]}")
        object.__setattr__(self, "params", p)

    def _col(self, name: str | None) -> np.ndarray:
        return self.params[:, PARAM_NAMES.index(name)] if name else np.zeros(len(self.params))

    def targets_deg(self, t_s: np.ndarray | float) -> np.ndarray:
        """(N, B) body-joint target angles (deg, ``robot.body_joint_names`` order) at time ``t_s`` (s, per row)."""
        names = self.robot.body_joint_names
        t = np.broadcast_to(np.asarray(t_s, float), (len(self.params),))
        base = np.array([SPRINT_START_POSE.get(n, 0.0) for n in names])
        out = np.tile(base, (len(self.params), 1))
        w = 2.0 * np.pi * self._col("freq_hz")
        ramp = np.clip(t / self.ramp_s, 0.0, 1.0) if self.ramp_s > 0 else np.ones_like(t)
        half = np.pi  # half a period, in phase
        for left, (c, a, p, a2, p2) in _JOINTS.items():
            right = "r" + left[1:]
            for name, shift, sign in ((left, 0.0, 1.0), (right, half, mirror_sign(left))):
                ph = w * t - shift
                q = self._col(c) + ramp * (self._col(a) * np.sin(ph + self._col(p)) + self._col(a2) * np.sin(2 * ph + self._col(p2)))
                out[:, names.index(name)] = sign * q
        return out

    def actions(self, t_s: np.ndarray | float) -> np.ndarray:
        """(N, B) policy outputs in [-1, 1] whose targets are ``targets_deg(t_s)`` (clipped to the joint ranges)."""
        return np.clip(action_from_targets(self.targets_deg(t_s), self.robot), -1.0, 1.0)
