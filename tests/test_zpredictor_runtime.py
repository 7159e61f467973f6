"""The fitted z-predictor: one evaluator for runtime and training, found via the policy metadata."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from agent.paths import REPO_ROOT
from agent.policy.metadata import ModelError, PolicyMetadata
from agent.policy.zpredictor import load_policy_zpredictor
from agent.robot import nao
from agent.worldmodel import LinearZPredictor, ZPredictorFileError

SHIPPED = REPO_ROOT / "models" / "zpredictor_type0.json"


def _meta(zp: str = "") -> PolicyMetadata:
    r = nao(0)
    return PolicyMetadata(behavior="sprint", robot_type=0, obs_layout_version="1", obs_dim=80, act_dim=20,
                          joint_order=r.body_joint_names, zpredictor=zp)


def test_shipped_predictor_predicts_standing_height_on_simulator_data():
    pytest.importorskip("mujoco")
    from training.simloop import SimBatch

    zp = LinearZPredictor.load(SHIPPED)
    sim = SimBatch(0, 2, seed=0, z_predictor=zp)
    from behaviors.keyframe import SPRINT_START_POSE
    from training.envs import _pose

    sim.reset_rows(np.ones(2, bool), np.full(2, -14.0), np.zeros(2), np.zeros(2), _pose(0, SPRINT_START_POSE))
    for _ in range(10):
        sim.step_policy(None)
    truth = sim.world.torso_pos_m()[:, 2]
    assert np.all(np.abs(sim.state.z_m - truth) < 0.02)
    import training.zpredictor as fit

    assert fit.LinearZPredictor is LinearZPredictor  # one implementation


@pytest.mark.parametrize("text", ["{not json", '{"format": "other"}', '{"format": "robocup-zpredictor/1", "robot_type": 0}',
                                  '{"format": "robocup-zpredictor/1", "robot_type": 0, "features": ["nope"], "coef": [1], "intercept": 0}'])
def test_bad_files_are_errors_naming_the_file(tmp_path: Path, text: str):
    p = tmp_path / "zp.json"
    p.write_text(text)
    with pytest.raises(ZPredictorFileError, match=str(p)):
        LinearZPredictor.load(p)
    with pytest.raises(ModelError, match=str(p)):
        load_policy_zpredictor(_meta("zp.json"), tmp_path / "sprint_type0.onnx", nao(0))


def test_missing_file_is_a_model_error(tmp_path: Path):
    with pytest.raises(ModelError, match="zpredictor_type0.json.*not found"):
        load_policy_zpredictor(_meta("zpredictor_type0.json"), tmp_path / "sprint_type0.onnx", nao(0))


def test_runtime_takes_the_predictor_named_in_the_metadata(tmp_path: Path, caplog):
    pytest.importorskip("onnx")
    from agent.connection import InitResult
    from agent.policy.onnx_policy import write_random_policy
    from agent.runtime import build_loop

    (tmp_path / "zpredictor_type0.json").write_text(SHIPPED.read_text())
    write_random_policy(tmp_path / "sprint_type0.onnx", _meta("zpredictor_type0.json"))
    write_random_policy(tmp_path / "stop_type0.onnx", PolicyMetadata(**{**_meta("zpredictor_type0.json").__dict__, "behavior": "stop"}))
    loop = build_loop(nao(0), InitResult(1, "left", ""), behavior="sprint", models_dir=tmp_path)
    assert isinstance(loop.world_model.z_predictor, LinearZPredictor)
    # no field: the leg-kinematics default, logged
    write_random_policy(tmp_path / "sprint_type0.onnx", _meta(""))
    with caplog.at_level(logging.INFO):
        loop = build_loop(nao(0), InitResult(1, "left", ""), behavior="sprint", models_dir=tmp_path)
    assert type(loop.world_model.z_predictor).__name__ == "LegKinematicsZ"
    assert sum("names no z-predictor" in r.message for r in caplog.records) == 1
