"""Indirect control mapping (paper §3.3) and the keep-alive."""

from __future__ import annotations

import numpy as np
import pytest

from agent.action import HEAD_KEEPALIVE_RAD_S, TargetHold, full_command_rad_s, max_step_deg, speeds_from_targets, targets_from_action
from agent.robot import get_robot

STEP_LIMIT_DEG = np.degrees(np.pi * 351.77 / 180.0 * 0.02)  # 7.0354


@pytest.mark.parametrize("robot_type", [0, 4])
def test_targets_extremes(robot_type):
    r = get_robot(robot_type)
    js = [r.joint(n) for n in r.body_joint_names]
    lo = targets_from_action(-np.ones((1, len(js))), r)[0]
    hi = targets_from_action(np.ones((1, len(js))), r)[0]
    mid = targets_from_action(np.zeros((1, len(js))), r)[0]
    np.testing.assert_allclose(lo, [j.min_deg for j in js])
    np.testing.assert_allclose(hi, [j.max_deg for j in js])
    np.testing.assert_allclose(mid, [(j.min_deg + j.max_deg) / 2 for j in js])
    np.testing.assert_allclose(targets_from_action(5 * np.ones((1, len(js))), r)[0], hi)  # clipped


def test_speed_formula_and_clip():
    r = get_robot(0)
    b = len(r.body_joint_names)
    joint = np.zeros((1, b))
    small = np.full((1, b), 14.0)  # 14/7 = 2 deg/step
    np.testing.assert_allclose(speeds_from_targets(small, joint, r), np.radians(2.0) / 0.02)
    big = np.full((1, b), 100.0)
    sp = speeds_from_targets(big, joint, r)
    np.testing.assert_allclose(np.degrees(sp * 0.02), STEP_LIMIT_DEG, rtol=1e-9)
    assert STEP_LIMIT_DEG == pytest.approx(7.0354, abs=1e-4)
    np.testing.assert_allclose(sp, np.pi * 351.77 / 180.0)  # = server max speed in rad/s
    np.testing.assert_allclose(speeds_from_targets(-big, joint, r), -sp)


def test_type2_ankles():
    r = get_robot(2)
    lim = dict(zip(r.body_joint_names, max_step_deg(r)))
    assert lim["rlj5"] == pytest.approx(np.degrees(8.80667 * 0.02))
    assert lim["llj6"] == pytest.approx(np.degrees(3.47234 * 0.02))
    assert lim["rlj3"] == pytest.approx(STEP_LIMIT_DEG)
    b = len(r.body_joint_names)
    sp = speeds_from_targets(np.full((1, b), 1000.0), np.zeros((1, b)), r)[0]
    assert sp[r.body_joint_names.index("rlj6")] == pytest.approx(3.47234)
    assert sp[r.body_joint_names.index("llj5")] == pytest.approx(8.80667)


def test_keepalive_never_all_zero():
    r = get_robot(0)
    body = np.zeros((2, len(r.body_joint_names)))
    for cycle in range(4):
        cmd = full_command_rad_s(body, r, cycle)
        assert cmd.shape == (2, len(r.joint_names))
        assert np.all(np.abs(cmd).sum(axis=1) > 0)
        assert abs(cmd[0, r.joint_index("hj1")]) == HEAD_KEEPALIVE_RAD_S
        assert cmd[0, r.joint_index("hj2")] == 0.0


def test_target_hold_schedule():
    r = get_robot(0)
    hold = TargetHold(r, 1)
    joints = np.zeros((1, len(r.joint_names)))
    assert hold.due(np.array([False]))[0]  # no targets yet
    hold.set_action(np.ones((1, len(r.body_joint_names))))
    c1 = hold.command(joints)
    assert not hold.due(np.array([False]))[0]
    joints[0, 2:] += 1.0
    c2 = hold.command(joints)
    assert not np.allclose(c1[0, 2:], c2[0, 2:]) or np.allclose(np.abs(c1[0, 2:]), np.pi * 351.77 / 180.0)
    hold.command(joints)
    assert hold.due(np.array([False]))[0]  # 3 cycles without vision
    assert hold.due(np.array([True]))[0]
    assert c1[0, 0] == -c2[0, 0] != 0.0  # he1 keep-alive alternates
