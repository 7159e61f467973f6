"""``benchmarks/gait_limits.py``: cadence timing and the joint-limit figures on the shipped sprint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_cadence_is_timed_between_samples(benchmark_module) -> None:
    g = benchmark_module("gait_limits")
    t = np.arange(400) * g.CYCLE_S  # 8 s at 50 Hz
    for f in (2.78, 3.25, 10.0 / 3.0, 4.17):
        assert g.cadence_hz(40.0 + 25.0 * np.sin(2 * np.pi * f * t + 0.3)) == pytest.approx(f, abs=2e-3)
    assert g.cadence_hz(np.ones(50)) == 0.0
    assert g.swing_deg(40.0 + 25.0 * np.sin(2 * np.pi * 3.33 * t)) == pytest.approx(50.0, abs=0.5)


def test_the_177m_sprint_runs_at_the_speed_clamp_at_five_policy_steps_per_gait_cycle(benchmark_module) -> None:
    g = benchmark_module("gait_limits")
    r = g.measure(str(ROOT / "runs" / "sprint_type0_std09" / "sprint_177.5M.onnx"), episodes=2, seconds=7.0, steady_from_s=3.0)
    assert r["runs_left_out"] == 0
    assert 1.5 < r["speed_mps"] < 2.5
    assert r["cadence_hz"] == pytest.approx(1.0 / (5 * 3 * g.CYCLE_S), abs=0.05)
    assert r["stride_m"] == pytest.approx(r["speed_mps"] / r["cadence_hz"], rel=0.02)  # medians of per-run values
    assert 0.0 < r["flight_fraction"] < 1.0
    hip = r["joints"]["llj3"]
    assert hip["at_speed_clamp"] > 0.3  # hips swing at 351.77 deg/s much of the time
    assert hip["speed_clamp_rad_s"] == pytest.approx(np.radians(351.77), abs=1e-3)
    assert 30.0 < hip["swing_deg"] < hip["range_deg"][1] - hip["range_deg"][0]
    # a velocity motor under light load moves by exactly command x cycle: a command paired with the
    # wrong cycle's motion would show up here as blocked arm joints
    assert max(r["joints"][n]["blocked"] for n in ("laj1", "laj3", "raj1", "raj3")) < 0.02
    assert "hj1" not in r["joints"]  # the head only gets its +-0.01 rad/s keep-alive


def test_lineage_plot_reads_steps_from_the_exports_metadata(benchmark_module, tmp_path) -> None:
    """``benchmarks/plot_gait_lineages.py`` on committed gait_limits results: each export's PPO
    steps come from its ONNX metadata (the 6-step lineage's 32.7M export: 32,677,888 steps)."""
    g = benchmark_module("plot_gait_lineages")
    inputs = [ROOT / "benchmarks" / "gait_limits_type0_c6x.json", ROOT / "benchmarks" / "gait_limits_type0_lineage.json"]
    points = g.gait_points(inputs, [("6-step", "runs/sprint_type0_c6"), ("5-step", "runs/sprint_type0_")],
                           exclude={"runs/sprint_type0_c6b/sprint_14.4M.onnx"})
    by_model = {p["model"]: p for p in points}
    assert "runs/sprint_type0_c6b/sprint_14.4M.onnx" not in by_model
    c6x = by_model["runs/sprint_type0_c6x/sprint_32.7M.onnx"]
    assert c6x["lineage"] == "6-step" and 32.6e6 < c6x["steps"] < 32.7e6
    assert c6x["m_per_deg"] == pytest.approx(c6x["stride_m"] / c6x["hip_swing_deg"])
    shipped = by_model["runs/sprint_type0_std09/sprint_177.5M.onnx"]
    assert shipped["lineage"] == "5-step" and 177.4e6 < shipped["steps"] < 177.6e6
    assert [p["steps"] for p in points] == sorted(p["steps"] for p in points)
    assert g.plot(points, tmp_path / "lineages.png").stat().st_size > 10_000
