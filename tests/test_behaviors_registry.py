"""Behaviour discovery: this package's modules and entry-point plug-ins."""

from __future__ import annotations

import importlib
import logging
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from agent.robot import nao
from behaviors.base import BehaviorContext, BuildOptions
from behaviors.registry import ENTRY_POINT_GROUP, UnknownBehavior, create_registry

BUILTIN = {"beam", "getup_back", "getup_front", "head", "sprint", "sprint_pose", "stand", "stop"}


def test_builtin_behaviours_are_discovered():
    reg = create_registry(entry_points=False)
    assert BUILTIN <= set(reg.names())
    assert reg.spec("sprint").learned and not reg.spec("stand").learned


def test_registries_are_independent():
    a, b = create_registry(entry_points=False), create_registry(entry_points=False)
    assert a is not b and a.names() == b.names()


def test_unknown_behaviour_lists_the_available_ones():
    with pytest.raises(UnknownBehavior, match="available: .*sprint"):
        create_registry(entry_points=False).spec("moonwalk")


@pytest.fixture
def plugin_dist(tmp_path, monkeypatch):
    """An installed distribution with two entry points (one broken), via a dist-info on sys.path."""
    (tmp_path / "wave_plugin.py").write_text(textwrap.dedent("""
        import numpy as np
        from behaviors.base import Behavior, MotorCommand

        class Wave(Behavior):
            name = "wave"
            def __init__(self, options):
                self.robot = options.robot
            def step(self, ctx):
                return MotorCommand(np.full(len(self.robot.joint_names), 0.5))
    """))
    dist = tmp_path / "wave_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: wave-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\nwave = wave_plugin:Wave\nbroken = wave_plugin:DoesNotExist\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    yield tmp_path
    sys.modules.pop("wave_plugin", None)


def test_entry_point_plugin_is_discovered_and_runs(plugin_dist, caplog):
    with caplog.at_level(logging.WARNING, logger="behaviors.registry"):
        reg = create_registry()
    assert "wave" in reg.names() and BUILTIN <= set(reg.names())
    assert "broken" in caplog.text  # a broken plug-in is skipped with a warning, not fatal
    robot = nao(0)
    b = reg.create("wave", BuildOptions(robot=robot))
    ctx = BehaviorContext(robot=robot, cycle=0, time_s=0.0, play_mode="PlayOn", joint_deg=np.zeros(22))
    assert np.allclose(b.step(ctx).speed_rad_s, 0.5)
    assert "wave" not in create_registry(entry_points=False).names()
