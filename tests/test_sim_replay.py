"""Replay regression against real-server recordings (thresholds from the achieved figures, with margin)."""

from __future__ import annotations

import pytest

from agent.paths import traces_dir
from simulator.replay import infer_reset_steps, load_trace, run_replay

pytestmark = pytest.mark.skipif(not traces_dir().is_dir(), reason="shared/traces not available")


def test_reset_inference_settle():
    tr = load_trace(traces_dir() / "nao0_settle_s1.jsonl")
    assert infer_reset_steps(tr, 1) == [2, 4, 6]


@pytest.mark.parametrize(
    "name, limits",
    [
        # achieved (config 22a6d85d1495): joint 0.03, head z 0.002, stand force 1.0, gyro 0.06, yaw 0.001, xy 0.002
        ("nao0_settle_s1.jsonl", dict(joint_rmse_deg=0.2, head_z_rmse_m=0.006, stand_force_error_n=2.5, gyro_rmse_dps=1.0, foot_force_rmse_n=10.0)),
        # achieved: joint 0.12, head z 0.002, gyro 3.5, ff 2.1, yaw 0.06, xy 0.014 (includes the BeforeKickOff push)
        ("nao0_look_h120.jsonl", dict(joint_rmse_deg=0.5, head_z_rmse_m=0.006, gyro_rmse_dps=7.0, foot_force_rmse_n=5.0, yaw_drift_error_deg=1.0, xy_drift_error_m=0.05)),
    ],
)
def test_replay_regression(name, limits):
    r = run_replay(traces_dir() / name)
    assert r["fall_cycle_sim"] is None and r["fall_cycle_real"] is None
    for key, lim in limits.items():
        assert r[key] <= lim, (key, r[key])


def test_replay_velstep_falls_like_real():
    r = run_replay(traces_dir() / "nao0_velstep_s1.jsonl")
    assert r["fall_cycle_real"] is not None and r["fall_cycle_sim"] is not None
    assert abs(r["fall_cycle_real"] - r["fall_cycle_sim"]) <= 10
    assert r["head_z_rmse_m"] <= 0.015
