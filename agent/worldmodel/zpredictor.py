"""Torso height estimators behind one interface (``ZPredictor``).

The paper uses a learned linear predictor over 368 features; any such model plugs in
here. The default, ``LegKinematicsZ``, needs no training: forward kinematics of both
legs from the joint angles gives every sole corner in the torso frame; rotated by the
torso tilt estimate, the lowest corner is assumed to rest on the ground (z = 0), so the
torso centre height is minus that corner's height. Exact when a foot is flat or on an
edge on the ground; it over-estimates while airborne (both feet up) and is meaningless
for a fallen robot (then something other than a foot touches the ground).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from agent.robot import RobotSpec
from agent.worldmodel.kinematics import SoleGeometry


@dataclass(frozen=True)
class ZFeatures:
    """Match-legal inputs a torso-height predictor may use (leading axis N)."""

    joint_deg: np.ndarray  # (N, J) robot.joint_names order
    torso_rot: np.ndarray  # (N, 3, 3) torso->world estimate (only its tilt is meaningful)
    gyro_dps: np.ndarray  # (N, 3)
    acc_mps2: np.ndarray  # (N, 3)
    force_contact: np.ndarray  # (N, S) bool
    force_c_m: np.ndarray  # (N, S, 3)
    force_f_n: np.ndarray  # (N, S, 3)


@runtime_checkable
class ZPredictor(Protocol):
    def predict(self, features: ZFeatures) -> np.ndarray:
        """Torso centre height above the ground, (N,) metres."""
        ...


class LegKinematicsZ:
    """Default ``ZPredictor``: height of the torso above the lowest sole corner."""

    def __init__(self, robot: RobotSpec) -> None:
        self._soles = SoleGeometry.from_robot(robot)

    def predict(self, features: ZFeatures) -> np.ndarray:
        up = features.torso_rot[:, 2, :]  # world z in torso coords
        heights = self._soles.corner_heights(features.joint_deg, up)  # (N, B, 4)
        return -heights.reshape(heights.shape[0], -1).min(axis=1)
