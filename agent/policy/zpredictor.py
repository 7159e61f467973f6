"""The torso-height predictor a policy was trained with, found through its metadata.

``PolicyMetadata.zpredictor`` names a file in the model's folder (e.g.
``zpredictor_type0.json`` next to ``sprint_type0.onnx``); the runtime's world model must
use that predictor, since the policy's ``z`` observation was produced by it in training.
An empty field means the leg-kinematics default (``LegKinematicsZ``).
"""

from __future__ import annotations

import logging
from pathlib import Path

from agent.policy.metadata import ModelError, PolicyMetadata
from agent.robot import RobotSpec
from agent.worldmodel.zpredictor import LinearZPredictor, ZPredictor, ZPredictorFileError

log = logging.getLogger(__name__)


def zpredictor_path(metadata: PolicyMetadata, model_path: str | Path) -> Path | None:
    """The file named by ``metadata.zpredictor``, in the folder of ``model_path`` (None: none named)."""
    name = metadata.zpredictor.strip()
    if not name:
        return None
    return Path(model_path).parent / Path(name).name


def load_policy_zpredictor(metadata: PolicyMetadata, model_path: str | Path, robot: RobotSpec) -> ZPredictor | None:
    """The z-predictor the policy at ``model_path`` was trained with, or None for the default.

    Raises ``ModelError`` naming the z-predictor file (and the policy) when it is missing,
    corrupt or fitted for another robot type."""
    path = zpredictor_path(metadata, model_path)
    if path is None:
        return None
    try:
        zp = LinearZPredictor.load(path, robot)
    except ZPredictorFileError as e:
        raise ModelError(f"{e} (named by {model_path})") from None
    log.info("%s: z-predictor %s (%d features)", model_path, path, len(zp.features))
    return zp
