"""``benchmarks/check_pair.py`` on the shipped type-0 pair, with the rule's episode counts cut down:
the field-end check counts the hand-overs and only the falls after them, demo ``i`` runs on
simulator seed ``i``, and ``--demos-only`` runs nothing but the demos."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parents[1]
SPRINT, STOP = str(ROOT / "models" / "sprint_type0.onnx"), str(ROOT / "models" / "stop_type0.onnx")


def test_field_end_check_counts_hand_overs_and_the_stops_falls(benchmark_module, monkeypatch):
    mod = benchmark_module("check_pair")
    monkeypatch.setattr(mod, "STOP_CHECKS", (("top_seed7", "4.0", 2, 7, 2, True), ("field_end_seed0", "13.5", 2, 0, 2, False)))
    res = mod.check_pair(SPRINT, STOP, sprint_episodes=0, demos=2, workers=1)
    fe = res["checks"]["field_end_seed0"]
    assert fe["episodes"] == 2 - fe["sprint_falls"]
    assert fe["max_speed_mps"] > 2.0  # 13.5 s of sprint: top speed
    assert fe["passed"] == (fe["falls"] <= 2)
    for name in ("demo_sprint_20s", "demo_target_-4_0"):
        runs = res["checks"][name]["runs"]
        assert [r["sim_seed"] for r in runs] == [0, 1]
        assert runs[0]["end_xy_m"] != runs[1]["end_xy_m"]  # two seeds, two cases
    assert res["passed"] == all(c["passed"] for c in res["checks"].values())


def test_demos_only_runs_the_demos_alone_and_refuses_to_check_nothing(benchmark_module, tmp_path, capsys):
    mod = benchmark_module("check_pair")
    out = tmp_path / "demos.json"
    code = mod.main(["--sprint-model", SPRINT, "--stop-model", STOP, "--demos-only", "--demos", "1", "--out", str(out)])
    res = json.loads(out.read_text())
    assert set(res["checks"]) == {"demo_sprint_20s", "demo_target_-4_0"} and "sprint" not in res
    assert res["stop_checks"] is False and code == (0 if res["passed"] else 1)
    assert "demos only: not the rule's verdict" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        mod.main(["--sprint-model", SPRINT, "--stop-model", STOP, "--demos-only", "--demos", "0"])
    assert e.value.code == 2
