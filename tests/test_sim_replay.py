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
        # achieved (config 0f9549adeafa): joint 0.017, head z 0.0013, stand force 0.013, gyro 0.045, ff 0.43, yaw 0.001, xy 0.0001
        ("nao0_settle_s1.jsonl", dict(joint_rmse_deg=0.1, head_z_rmse_m=0.004, stand_force_error_n=1.0, gyro_rmse_dps=0.3, foot_force_rmse_n=2.0)),
        # achieved: joint 0.057, head z 0.0024, gyro 3.0, ff 1.9, yaw 0.01, xy 0.006 (includes the BeforeKickOff push)
        ("nao0_look_h120.jsonl", dict(joint_rmse_deg=0.3, head_z_rmse_m=0.005, gyro_rmse_dps=5.0, foot_force_rmse_n=4.0, yaw_drift_error_deg=0.5, xy_drift_error_m=0.03)),
        # achieved: joint 0.017, ff 0.33, gyro 0.03
        ("nao0_crouch_s1.jsonl", dict(joint_rmse_deg=0.1, head_z_rmse_m=0.005, gyro_rmse_dps=0.5, foot_force_rmse_n=2.0)),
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
    # achieved (0f9549adeafa): 1.04 (joint stops stiff like the server's ERP 0.8 / CFM 1e-8)
    assert r["joint_rmse_deg"] <= 1.5


def test_a_file_that_is_not_a_trace_is_refused_with_its_line(tmp_path, capsys):
    from simulator.cli import main

    good = (traces_dir() / "nao0_crouch_s1.jsonl").read_text().splitlines()
    bad = tmp_path / "bad.jsonl"
    bad.write_text("\n".join([*good[:5], '{"i": 4, "recv": "(time (now 1))"}', *good[6:10]]) + "\n")
    assert main(["replay", str(bad), "--json"]) == 2
    assert f"{bad}: record 4 (cycle 4): not a replayable cycle" in capsys.readouterr().err
    bad.write_text("\n".join([*good[:3], "{truncated", *good[4:10]]) + "\n")
    assert main(["replay", str(bad)]) == 2
    assert f"{bad}:4: not a trace record" in capsys.readouterr().err
    bad.write_text("# not json\n")
    assert main(["replay", str(bad)]) == 2
    assert f"{bad}:1: not a trace's metadata line" in capsys.readouterr().err
