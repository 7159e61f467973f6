"""``benchmarks/fall_anatomy.py`` on the recorded fall traces of a real 1,000 + 1,000-run evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAD_FALLS = ROOT / "benchmarks" / "eval_sprint_type0_head_275.4M_placed_1000_seed0_falls.json"


def test_signal_groups_name_the_sensor(benchmark_module) -> None:
    fa = benchmark_module("fall_anatomy")
    assert [fa.signal_group(n) for n in ("d_force_rf_fy", "force_lf_cx", "gyro_x", "d_acc_z", "joint_rlj3",
                                         "est_heading_err_deg", "orientation", "d_orientation")] == [
        "force_rf", "force_lf", "gyro", "acc", "joint_rl", "est_heading", "orientation", "orientation"]


def test_head_275m_falls_forward_after_the_right_foot_deviates(benchmark_module) -> None:
    """The recorded eval of runs/sprint_type0_head/sprint_275.4M.onnx: its 3 + 6 falls all go
    forward, and the right foot's force is the first signal out of range in 8 of the 9."""
    fa = benchmark_module("fall_anatomy")
    result = json.loads(HEAD_FALLS.read_text())
    a = fa.anatomy(result)
    assert a["falls"] == result["falls"] + result["magma_falls"] == 9
    assert a["directions"] == {"forward": 9}
    counts = {g: c for g, c, _ in a["first_sensor_counts"]}
    assert counts["force_rf"] == 8
    assert a["survivor_steps"] > 400_000
    assert 2.0 < a["max_abs_est_heading_err_deg"] < 4.0  # the world model is not where it starts
    # a stricter threshold finds a subset of the deviations of each fall
    ft = result["fall_traces"]
    for f in ft["falls"]:
        loose = {n for n, *_ in fa.first_deviations(f, ft["envelope"], ft["signal_names"], 4.0)}
        tight = {n for n, *_ in fa.first_deviations(f, ft["envelope"], ft["signal_names"], 8.0)}
        assert tight <= loose and loose


def test_a_result_without_traces_is_refused(benchmark_module, tmp_path, monkeypatch, capsys) -> None:
    fa = benchmark_module("fall_anatomy")
    p = tmp_path / "plain.json"
    p.write_text(json.dumps({"falls": 0}))
    monkeypatch.setattr("sys.argv", ["fall_anatomy.py", str(p)])
    with pytest.raises(SystemExit, match="no fall_traces"):
        fa.main()
