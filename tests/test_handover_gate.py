"""The hand-over gate's rule and which gate is in force (explicit, the stop model's, the default)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from agent.handover_gate import MAX_WAIT_STEPS, HandoverGate, resolve_gate
from agent.policy.metadata import ModelError, PolicyMetadata
from agent.robot import nao


def _meta(**gate) -> PolicyMetadata:
    robot = nao(0)
    return PolicyMetadata(behavior="stop", robot_type=0, obs_layout_version="v1", obs_dim=80,
                          act_dim=len(robot.joint_names), joint_order=tuple(robot.joint_names), **gate)


def test_the_gate_opens_on_lean_and_forward_specific_force():
    gate = HandoverGate(26.0, 0.0)
    assert gate.is_open(np.array([20.0, 30.0, 20.0]), np.array([-1.0, -1.0, 4.4])).tolist() == [True, False, False]
    assert HandoverGate(26.0).is_open(np.array([26.0, 26.1]), None).tolist() == [True, False]  # no acc term: not read


def test_explicit_gate_beats_the_models_and_the_wait_comes_from_the_model_unless_given():
    meta = _meta(handover_gate_lean_deg=26.0, handover_gate_acc_y_mps2=0.0, handover_gate_max_steps=2)
    assert resolve_gate(None, None, metadata=meta) == HandoverGate(26.0, 0.0, 2)
    assert resolve_gate(None, None, 6, metadata=meta) == HandoverGate(26.0, 0.0, 6)
    assert resolve_gate(30.0, None, metadata=meta) == HandoverGate(30.0, None, 2)
    assert resolve_gate(None, None, metadata=_meta(handover_gate_lean_deg=26.0)).max_steps == MAX_WAIT_STEPS
    assert resolve_gate(math.inf, 0.0, metadata=meta) is None  # inf switches it off
    assert resolve_gate(None, None, metadata=_meta()) is None and resolve_gate(None, None) is None


def test_the_gate_survives_the_model_metadata_and_bad_values_are_refused():
    meta = _meta(handover_gate_lean_deg=26.0, handover_gate_acc_y_mps2=0.0, handover_gate_max_steps=3)
    assert PolicyMetadata.from_props(meta.to_props()) == meta
    assert PolicyMetadata.from_props(_meta().to_props()).handover_gate_max_steps is None
    for key, bad in (("handover_gate_lean_deg", "nan"), ("handover_gate_max_steps", "-1"), ("handover_gate_max_steps", "two")):
        props = meta.to_props() | {key: bad}
        with pytest.raises(ModelError, match=f"stop.onnx: metadata key '{key}' has a bad value"):
            PolicyMetadata.from_props(props, source="stop.onnx")
    assert dataclasses.replace(meta, handover_gate_max_steps=None).to_props()["handover_gate_max_steps"] == "None"


def test_a_negative_wait_is_refused_wherever_the_gate_is_resolved():
    with pytest.raises(ValueError, match="gate_max_steps must be >= 0"):
        resolve_gate(26.0, None, -1)
    with pytest.raises(ValueError, match="gate_max_steps must be >= 0"):
        resolve_gate(None, None, -1)  # even with no gate in force: a user's mistake is not ignored
