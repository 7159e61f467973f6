"""Loading learned policies: every broken or mismatched file is a ModelError naming the file."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agent.policy.metadata import ModelError, PolicyMetadata
from agent.policy.onnx_policy import load_policy, model_path, write_random_policy
from agent.robot import nao
from behaviors.base import BehaviorContext, BuildOptions
from behaviors.learned import Sprint
from behaviors.registry import create_registry

LAYOUT = "test-layout/1"
OBS_DIM = 80


def _meta(robot_type: int = 0, obs_dim: int = OBS_DIM, behavior: str = "sprint") -> PolicyMetadata:
    robot = nao(robot_type)
    return PolicyMetadata(behavior=behavior, robot_type=robot_type, obs_layout_version=LAYOUT, obs_dim=obs_dim,
                          act_dim=len(robot.body_joint_names), joint_order=robot.body_joint_names)


def _load(path, robot_type=0):
    return load_policy(path, nao(robot_type), obs_layout_version=LAYOUT, obs_dim=OBS_DIM)


def test_good_model_loads_and_acts(tmp_path):
    path = write_random_policy(tmp_path / "sprint_type0.onnx", _meta())
    pol = _load(path)
    x = pol.act(np.zeros(OBS_DIM))
    assert x.shape == (20,) and np.all(np.abs(x) <= 1)


def test_missing_file(tmp_path):
    path = tmp_path / "sprint_type0.onnx"
    with pytest.raises(ModelError, match=f"{path}.*not found"):
        _load(path)


def test_garbage_file(tmp_path):
    path = tmp_path / "sprint_type0.onnx"
    path.write_bytes(b"\x00garbage, not protobuf" * 10)
    with pytest.raises(ModelError, match=f"{path}.*not a readable ONNX"):
        _load(path)


def test_wrong_robot_type(tmp_path):
    path = write_random_policy(tmp_path / "sprint_type0.onnx", _meta(robot_type=1))
    with pytest.raises(ModelError, match=f"{path}.*robot type 1 != 0"):
        _load(path)


def test_wrong_obs_dim(tmp_path):
    path = write_random_policy(tmp_path / "sprint_type0.onnx", _meta(obs_dim=81))
    with pytest.raises(ModelError, match=f"{path}.*obs_dim 81 != 80"):
        _load(path)


def test_wrong_joint_order_and_behaviour(tmp_path):
    m = _meta()
    swapped = dataclasses.replace(m, joint_order=m.joint_order[1:] + m.joint_order[:1])
    path = write_random_policy(tmp_path / "a.onnx", swapped)
    with pytest.raises(ModelError, match="joint order"):
        _load(path)
    path = write_random_policy(tmp_path / "b.onnx", _meta(behavior="stop"))
    with pytest.raises(ModelError, match=f"{tmp_path / 'b.onnx'}.*behaviour 'stop', not 'sprint'"):
        load_policy(path, nao(0), behavior="sprint", obs_layout_version=LAYOUT, obs_dim=OBS_DIM)


def test_no_metadata(tmp_path):
    from agent.policy import onnx_policy

    path = write_random_policy(tmp_path / "x.onnx", _meta())
    import onnx

    model = onnx.load(str(path))
    del model.metadata_props[:]
    onnx.save(model, str(path))
    with pytest.raises(ModelError, match=f"{path}: not a policy model"):
        onnx_policy.load_policy(path, nao(0), obs_layout_version=LAYOUT, obs_dim=OBS_DIM)


def test_model_path_and_scheduler_fallback(tmp_path):
    assert model_path("sprint", 3, tmp_path) == tmp_path / "sprint_type3.onnx"
    from agent.scheduler import Plan, Scheduler

    sched = Scheduler(create_registry(entry_points=False), BuildOptions(robot=nao(0), models_dir=tmp_path), Plan())
    assert sched.behavior("sprint").name == "stand" and not sched.available("sprint")
    assert "sprint_type0.onnx" in sched.warnings[0]


def test_sprint_acts_on_vision_cycles_and_holds_targets(tmp_path):
    robot = nao(0)
    pol = _load(write_random_policy(tmp_path / "sprint_type0.onnx", _meta()))
    calls = []

    def obs(counter, orientation_bias_deg):
        calls.append(counter)
        return np.full(OBS_DIM, 0.1 * counter)

    b = Sprint(BuildOptions(robot=robot), policy=pol)
    for cycle in range(9):
        ctx = BehaviorContext(robot=robot, cycle=cycle, time_s=cycle * 0.02, play_mode="PlayOn",
                              joint_deg=np.zeros(22), vision=cycle % 3 == 2, observation=obs)
        speed = b.step(ctx).speed_rad_s
        assert np.isnan(speed[:2]).all() and np.isfinite(speed[2:]).all()  # head left to the head layer
        assert np.all(np.abs(speed[2:]) <= max(j.max_speed_rad_s for j in robot.joints) + 1e-9)
    assert calls == [0, 1, 2, 3]  # first cycle, then each vision cycle (2, 5, 8)


def test_fall_side_from_the_real_backward_fall():
    """nao0_leanfall_s1 falls backwards (head x -14.00 -> -14.52 facing +x): the detector
    must say BACK from the recorded accelerometer alone."""
    import json

    import numpy as np

    from agent.paths import traces_dir
    from agent.protocol import parse_perception
    from behaviors.fall import BACK, FallDetector

    path = traces_dir() / "nao0_leanfall_s1.jsonl"
    if not path.exists():
        pytest.skip("traces not available")
    det = FallDetector()

    class Ctx:
        up_torso = None

        def __init__(self, acc):
            self.acc_mps2 = acc

        def up_vector(self):  # as BehaviorContext.up_vector without a world model
            a = np.asarray(self.acc_mps2, float)
            n = np.linalg.norm(a)
            return a / n if n > 1e-6 else np.array([0.0, 0.0, 1.0])

    for line in path.read_text().splitlines()[1:]:
        p = parse_perception(json.loads(line)["recv"])
        det.update(Ctx(p.acc_mps2))
    assert det.state == BACK and det.falls == 1
