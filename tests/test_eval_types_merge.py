"""``benchmarks/eval_types.py``: re-measuring some types keeps the other types' rows."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_merge_replaces_only_the_measured_types(tmp_path: Path, benchmark_module) -> None:
    committed = json.loads((ROOT / "benchmarks" / "eval_types.json").read_text())
    old = tmp_path / "eval_types.json"
    old.write_text(json.dumps(committed))
    new_row = dict(committed[-1], robot_type=4, magma_speed_mps=9.99)
    rows = benchmark_module("eval_types")._merge(old, [new_row])
    assert [r["robot_type"] for r in rows] == sorted(r["robot_type"] for r in committed)
    assert rows[-1] == new_row
    assert rows[:-1] == [r for r in committed if r["robot_type"] != 4]


def test_merge_without_a_readable_file_is_the_new_rows(tmp_path: Path, benchmark_module) -> None:
    (tmp_path / "bad.json").write_text("{not json")
    mod = benchmark_module("eval_types")
    row = {"robot_type": 2}
    assert mod._merge(tmp_path / "missing.json", [row]) == [row]
    assert mod._merge(tmp_path / "bad.json", [row]) == [row]
