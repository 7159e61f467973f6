"""Torso height estimators behind one interface (``ZPredictor``).

The paper uses a learned linear predictor over 368 features; any such model plugs in
here. The default, ``LegKinematicsZ``, needs no training: forward kinematics of both
legs from the joint angles gives every sole corner in the torso frame; rotated by the
torso tilt estimate, the lowest corner is assumed to rest on the ground (z = 0), so the
torso centre height is minus that corner's height. Exact when a foot is flat or on an
edge on the ground; it over-estimates while airborne (both feet up) and is meaningless
for a fallen robot (then something other than a foot touches the ground).

``LinearZPredictor`` is the learned predictor of paper §3.2 (fitted by
``training.zpredictor``, saved as JSON, e.g. ``models/zpredictor_type0.json``): a linear
model over base variables and their pairwise products (``base_variables``,
``feature_matrix``), evaluated with numpy only by the runtime and the training envs alike.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from agent.constants import GRAVITY_MPS2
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

    @classmethod
    def upright_at_rest(cls, joint_deg: np.ndarray, n_sensors: int) -> "ZFeatures":
        """One robot (N = 1) in ``joint_deg`` ((J,) deg), torso upright, at rest (ACC
        (0, 0, 9.81), no gyro), no foot contact."""
        return cls(np.asarray(joint_deg, float)[None], np.eye(3)[None], np.zeros((1, 3)), np.array([[0.0, 0.0, GRAVITY_MPS2]]),
                   np.zeros((1, n_sensors), bool), np.zeros((1, n_sensors, 3)), np.zeros((1, n_sensors, 3)))


@runtime_checkable
class ZPredictor(Protocol):
    """Anything that estimates the torso height from ``ZFeatures``."""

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


# ---------------------------------------------------------------------- fitted linear model
#: File format tag of a saved ``LinearZPredictor`` (written by ``training.zpredictor``).
LINEAR_FORMAT = "robocup-zpredictor/1"


class ZPredictorFileError(ValueError):
    """A z-predictor file that cannot be used; the message starts with the file name."""


def base_variables(robot: RobotSpec, f: ZFeatures, legkin: LegKinematicsZ | None = None) -> tuple[list[str], np.ndarray]:
    """(names, (N, V) matrix) of the base variables of ``f`` (the fit's candidate inputs):
    body joints (deg), world-up in the torso frame, gyro, accelerometer, per force sensor
    contact / contact point / force, and the leg-kinematics estimate ``legkin`` (m)."""
    names: list[str] = []
    cols: list[np.ndarray] = []
    jn = robot.joint_names
    for j in robot.body_joint_names:
        names.append(f"joint:{j}")
        cols.append(f.joint_deg[:, jn.index(j)])
    for k, a in enumerate("xyz"):
        names.append(f"up:{a}")
        cols.append(f.torso_rot[:, 2, k])
    for k, a in enumerate("xyz"):
        names.append(f"gyro:{a}")
        cols.append(f.gyro_dps[:, k])
    for k, a in enumerate("xyz"):
        names.append(f"acc:{a}")
        cols.append(f.acc_mps2[:, k])
    for s, sensor in enumerate(robot.force_sensors):
        names.append(f"contact:{sensor}")
        cols.append(f.force_contact[:, s].astype(float))
        for k, a in enumerate("xyz"):
            names.append(f"fc:{sensor}:{a}")
            cols.append(f.force_c_m[:, s, k])
        for k, a in enumerate("xyz"):
            names.append(f"ff:{sensor}:{a}")
            cols.append(f.force_f_n[:, s, k])
    names.append("legkin")
    cols.append((legkin or LegKinematicsZ(robot)).predict(f))
    return names, np.stack(cols, axis=1)


def feature_matrix(names: list[str], base_names: list[str], base: np.ndarray) -> np.ndarray:
    """Columns for feature names ``a`` or ``a*b`` over the base variables."""
    index = {n: i for i, n in enumerate(base_names)}
    out = np.empty((base.shape[0], len(names)))
    for c, name in enumerate(names):
        parts = name.split("*")
        col = base[:, index[parts[0]]].copy()
        for p in parts[1:]:
            col *= base[:, index[p]]
        out[:, c] = col
    return out


class LinearZPredictor:
    """``ZPredictor`` of a saved fit (paper §3.2): z = intercept + sum_i coef_i * feature_i,
    features being base variables (``base_variables``) or products of them. Numpy only:
    the runtime and the training environments evaluate the same code."""

    def __init__(self, robot: RobotSpec, features: list[str], coef: np.ndarray, intercept: float,
                 meta: dict | None = None) -> None:
        self.robot = robot
        self.features = list(features)
        self.coef = np.asarray(coef, float)
        self.intercept = float(intercept)
        self.meta = meta or {}
        self._legkin = LegKinematicsZ(robot)
        if self.coef.shape != (len(self.features),):
            raise ValueError(f"{len(self.features)} features but {self.coef.shape} coefficients")

    def predict(self, features: ZFeatures) -> np.ndarray:
        return self.predict_from_base(*base_variables(self.robot, features, self._legkin))

    def predict_from_base(self, names: list[str], base: np.ndarray) -> np.ndarray:
        """z (m) from already computed base variables (``base_variables``' names and (N, V) matrix)."""
        return self.intercept + feature_matrix(self.features, names, base) @ self.coef

    def to_json(self) -> dict[str, Any]:
        return {"format": LINEAR_FORMAT, "robot_type": self.robot.robot_type, "features": self.features,
                "coef": self.coef.tolist(), "intercept": self.intercept, "meta": self.meta}

    def save(self, path: str | Path) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(self.to_json(), indent=1))

    @classmethod
    def load(cls, path: str | Path, robot: RobotSpec | None = None) -> "LinearZPredictor":
        """Read a saved fit; raises ``ZPredictorFileError`` naming ``path`` when the file is
        missing, unreadable, not a z-predictor, inconsistent or made for another robot type."""
        from agent.robot import nao

        path = Path(path)
        if not path.is_file():
            raise ZPredictorFileError(f"{path}: z-predictor file not found")
        try:
            d = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ZPredictorFileError(f"{path}: not a readable z-predictor file ({type(e).__name__}: {e})") from None
        if not isinstance(d, dict) or d.get("format") != LINEAR_FORMAT:
            raise ZPredictorFileError(f"{path}: not a z-predictor file of format {LINEAR_FORMAT!r}")
        try:
            file_type = int(d["robot_type"])
            spec = robot or nao(file_type)
            if spec.robot_type != file_type:
                raise ZPredictorFileError(f"{path}: fitted for robot type {file_type}, not {spec.robot_type}")
            out = cls(spec, [str(n) for n in d["features"]], np.array(d["coef"], float), float(d["intercept"]),
                      d.get("meta", {}))
            # every feature must be computable: evaluate once on a neutral input
            n_s = len(spec.force_sensors)
            probe = ZFeatures.upright_at_rest(np.zeros(len(spec.joint_names)), n_s)
            if not np.isfinite(out.predict(probe)).all():
                raise ValueError("non-finite prediction")
        except ZPredictorFileError:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as e:
            raise ZPredictorFileError(f"{path}: corrupt z-predictor file ({type(e).__name__}: {e})") from None
        return out
