"""``agent-eval stop`` on a SimSpark server: the embedded server over real TCP on free loopback ports."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("onnxruntime")

from evaluation import external as X  # noqa: E402
from evaluation import metrics as M  # noqa: E402

MODELS = Path(__file__).resolve().parents[1] / "models"
SPRINT, STOP = MODELS / "sprint_type0.onnx", MODELS / "stop_type0.onnx"
pytestmark = pytest.mark.skipif(not (SPRINT.is_file() and STOP.is_file()), reason="models/*_type0.onnx missing")


def _stop_cli(handle, *extra: str) -> list[str]:
    return ["stop", "--sprint-model", str(SPRINT), "--stop-model", str(STOP), "--host", "127.0.0.1",
            "--port", str(handle.agent_port), "--monitor-port", str(handle.monitor_port), "--no-progress", "--json", *extra]


def test_stop_sweep_on_a_server_with_mypos(monkeypatch, capsys):
    from evaluation.cli import main
    from simulator.server import start_server

    episodes = []  # every measured episode, to check the fall rule against the JSON

    def recording(*args, **kwargs):
        ep, src = real(*args, **kwargs)
        episodes.append((args[5], ep))
        return ep, src

    real = X.run_external_stop_episode
    monkeypatch.setattr(X, "run_external_stop_episode", recording)
    handle = start_server(vision_cheats=True, sync=True)
    try:
        rc = main(_stop_cli(handle, "--episodes-per-extent", "2", "--extents", "0.42,0.84"))
    finally:
        handle.stop()
    assert handle.error is None, handle.error
    assert rc == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["position_source"] == "server_mypos" and res["simulator"].startswith("server 127.0.0.1:")
    assert res["episodes"] == 4 and [r["extent_s"] for r in res["extents"]] == [0.42, 0.84]
    for row in res["extents"]:
        assert row["episodes"] == 2
        for key in ("max_speed_mps", "max_speed_sd_mps", "stop_distance_m", "stop_distance_sd_m", "rotation_deg",
                    "rotation_sd_deg", "falls", "successes"):
            assert key in row
    assert len(episodes) == 4 and all(ep is not None for _, ep in episodes)
    fell = 0
    for extent, ep in episodes:
        assert ep.t_s[0] == 0.0 and np.allclose(np.diff(ep.t_s), 0.06, atol=1e-6)  # vision cycles from the sprint start
        assert abs(ep.xyz_m[0, 0] - X.PAPER_START_X_M) < 0.1  # torso (mypos minus the head offset) at the start line
        fallen = M.is_fallen(ep.xyz_m[:, 2], ep.up_z)
        assert not fallen[:-1].any() and ep.fell == bool(fallen[-1])  # ends at the first fallen sample, if any
        if not ep.fell:
            # the scheduler handed over after the extent, through the gate the shipped stop records (<= 4 steps late)
            assert round(extent / 0.06) <= ep.handover <= round(extent / 0.06) + 4
            assert ep.success or ep.t_s[-1] - ep.t_s[ep.handover] >= 6.0 - 0.07
        fell += ep.fell
        assert math.isfinite(ep.xyz_m[-1, 0])
    assert res["falls"] == fell == sum(r["falls"] for r in res["extents"])
    handed_over = [r for r in res["extents"] if r["stop_distance_m"] is not None]
    assert handed_over and all(math.isfinite(r["stop_distance_m"]) and r["stop_distance_m"] >= 0 for r in handed_over)
    assert all(r["max_speed_mps"] is not None and r["max_speed_mps"] > 0 for r in res["extents"])


def test_stop_sweep_without_mypos_says_so(capsys, caplog):
    from evaluation.cli import main
    from simulator.server import start_server

    handle = start_server(vision_cheats=False, sync=True)
    try:
        with caplog.at_level(logging.WARNING, logger="evaluation.external"):
            rc = main(_stop_cli(handle, "--episodes-per-extent", "1", "--extents", "0.42"))
    finally:
        handle.stop()
    assert handle.error is None, handle.error
    out = capsys.readouterr()
    assert rc == 0 and "Traceback" not in out.err + out.out
    res = json.loads(out.out.strip().splitlines()[-1])
    assert res["position_source"] == "agent_world_model" and res["episodes"] == 1
    assert any("sent no mypos/myorien" in r.getMessage() and r.levelno == logging.WARNING for r in caplog.records)


def test_pose_holding_policies_hand_over_after_the_extent_and_succeed(tmp_path):
    """Deterministic mechanics: a sprint that holds its start pose and a stop that holds the stop pose never fall."""
    pytest.importorskip("onnx")
    from behaviors.keyframe import SPRINT_START_POSE
    from behaviors.learned import STOP_POSE
    from evaluation.synthetic import write_pose_policy
    from simulator.server import start_server

    sprint = write_pose_policy(tmp_path / "hold_sprint.onnx", "sprint", SPRINT_START_POSE)
    stop = write_pose_policy(tmp_path / "hold_stop.onnx", "stop", STOP_POSE)
    episodes = []
    handle = start_server(vision_cheats=True, sync=True)
    try:
        with X._Session("127.0.0.1", handle.agent_port, handle.monitor_port, 0) as ses:
            mdir = X._models_dir(tmp_path, sprint=str(sprint), stop=str(stop))
            for extent in (0.42, 0.48):
                episodes.append(X.run_external_stop_episode(ses.conn, ses.trainer, ses.robot, ses.init, mdir, extent,
                                                            ses.take_first_message())[0])
    finally:
        handle.stop()
    assert handle.error is None, handle.error
    for extent, ep in zip((0.42, 0.48), episodes):
        assert not ep.fell and ep.handover == round(extent / 0.06)
        assert ep.success and ep.end_reason == "success"  # stable for 2 s after the hand-over
        assert 2.0 - 0.07 <= ep.t_s[-1] - ep.t_s[ep.handover] < 6.0


def test_an_explicit_gate_reaches_the_runtime_on_a_server(tmp_path, capsys, monkeypatch):
    """``agent-eval stop --host … --gate-lean-deg -90 --gate-max-steps 2``: a gate that never opens makes
    the runtime's scheduler hand over exactly 2 policy steps after the extent, and the result records it."""
    pytest.importorskip("onnx")
    from behaviors.keyframe import SPRINT_START_POSE
    from behaviors.learned import STOP_POSE
    from evaluation.cli import main
    from evaluation.synthetic import write_pose_policy
    from simulator.server import start_server

    sprint = write_pose_policy(tmp_path / "hold_sprint.onnx", "sprint", SPRINT_START_POSE)
    stop = write_pose_policy(tmp_path / "hold_stop.onnx", "stop", STOP_POSE)
    episodes = []
    real = X.run_external_stop_episode

    def recording(*args, **kwargs):
        ep, src = real(*args, **kwargs)
        episodes.append(ep)
        return ep, src

    monkeypatch.setattr(X, "run_external_stop_episode", recording)
    handle = start_server(vision_cheats=True, sync=True)
    try:
        rc = main(["stop", "--sprint-model", str(sprint), "--stop-model", str(stop), "--host", "127.0.0.1",
                   "--port", str(handle.agent_port), "--monitor-port", str(handle.monitor_port), "--no-progress", "--json",
                   "--extents", "0.42", "--episodes-per-extent", "1", "--gate-lean-deg", "-90", "--gate-max-steps", "2"])
    finally:
        handle.stop()
    assert handle.error is None, handle.error
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rc == 0 and res["gate"] == {"lean_deg": -90.0, "max_steps": 2, "acc_y_mps2": None}
    assert len(episodes) == 1 and not episodes[0].fell and episodes[0].handover == round(0.42 / 0.06) + 2
