"""Synthetic ONNX policies for tests and benchmarks (need the ``onnx`` package).

``write_pose_policy`` writes a policy whose action is constant: the targets of a pose
(e.g. the sprint start pose), so the robot holds it and never falls -- the slowest case
for the evaluation (every episode runs to its time limit).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agent.observation import OBS_LAYOUT_VERSION, observation_size
from agent.policy.metadata import PolicyMetadata
from agent.policy.onnx_policy import INPUT_NAME, OUTPUT_NAME, save_policy_graph
from agent.robot import nao


def policy_metadata(behavior: str, robot_type: int = 0) -> PolicyMetadata:
    """Metadata matching the current observation layout and joint order."""
    r = nao(robot_type)
    return PolicyMetadata(behavior=behavior, robot_type=robot_type, obs_layout_version=str(OBS_LAYOUT_VERSION),
                          obs_dim=observation_size(r), act_dim=len(r.body_joint_names), joint_order=tuple(r.body_joint_names))


def pose_action(pose_deg: dict[str, float], robot_type: int = 0) -> np.ndarray:
    """The action x in [-1, 1] (body joints) whose targets are ``pose_deg`` (0 for absent joints)."""
    r = nao(robot_type)
    js = [r.joint(n) for n in r.body_joint_names]
    a = np.array([j.min_deg for j in js])
    b = np.array([j.max_deg for j in js])
    t = np.array([pose_deg.get(n, 0.0) for n in r.body_joint_names])
    return np.clip(2.0 * (t - a) / (b - a) - 1.0, -1.0, 1.0)


def write_pose_policy(path: str | Path, behavior: str, pose_deg: dict[str, float], robot_type: int = 0) -> Path:
    """ONNX policy ``obs -> constant pose action`` (obs * 0 + bias) with valid metadata."""
    from onnx import TensorProto, helper, numpy_helper

    meta = policy_metadata(behavior, robot_type)
    x = pose_action(pose_deg, robot_type).astype(np.float32)
    w = np.zeros((meta.obs_dim, meta.act_dim), np.float32)
    graph = helper.make_graph(
        [helper.make_node("Gemm", [INPUT_NAME, "w", "b"], [OUTPUT_NAME])], "pose_policy",
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, ["batch", meta.obs_dim])],
        [helper.make_tensor_value_info(OUTPUT_NAME, TensorProto.FLOAT, ["batch", meta.act_dim])],
        [numpy_helper.from_array(w, "w"), numpy_helper.from_array(x, "b")])
    return save_policy_graph(graph, meta, path)
