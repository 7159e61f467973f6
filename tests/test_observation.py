"""Observation layout and values (paper Table 1)."""

from __future__ import annotations

import numpy as np
import pytest

from agent.observation import OBS_LAYOUT_VERSION, build_observation, layout_markdown, observation_layout
from agent.robot import ROBOT_TYPES, get_robot
from agent.worldmodel import WorldModel, with_target


@pytest.mark.parametrize("robot_type", [0, 1, 2, 3])
def test_size_80(robot_type):
    assert len(observation_layout(get_robot(robot_type))) == 80


def test_type4_size():
    r = get_robot(4)
    lay = observation_layout(r)
    # 22 body joints, 4 force sensors: 1+1+1+3+3+24+22 + (1+3+3+24+22)
    assert len(lay) == 55 + 53
    names = [n for n, _ in lay]
    assert "joint_rlj7" in names and "d_force_lf1_fz" in names


@pytest.mark.parametrize("robot_type", ROBOT_TYPES)
def test_names_unique_and_build(robot_type):
    r = get_robot(robot_type)
    lay = observation_layout(r)
    names = [n for n, _ in lay]
    assert len(set(names)) == len(names)
    wm = WorldModel(r)
    st = with_target(wm.initial_state(2), 10.0)
    st.heading_deg[:] = 15.0
    st.counter[:] = 7
    obs = build_observation(st, r, orientation_bias_deg=-3.0)
    assert obs.dtype == np.float32 and obs.shape == (2, len(lay))
    assert obs[0, names.index("counter")] == 7
    assert obs[0, names.index("orientation")] == pytest.approx(15.0 - 10.0 - 3.0)
    assert OBS_LAYOUT_VERSION >= 1
    md = layout_markdown(r)
    assert md.count("\n| ") == len(lay) + 1


def test_derivative_groups_are_the_asterisked_ones():
    names = [n for n, _ in observation_layout(get_robot(0))]
    d = [n for n in names if n.startswith("d_")]
    assert len(d) == 39
    assert [n[2:] for n in d] == names[2:41]  # everything but counter and z
