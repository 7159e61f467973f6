"""Action-mean ensembles of exported policies (training.ensemble) on real exports and real
simulator observations: the graph's output is the members' mean, the runtime loads it, and
members made for something else are refused with the reason."""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

from agent.policy.metadata import ModelError  # noqa: E402
from training.ensemble import ensemble_onnx, main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MEMBERS = [ROOT / "runs/sprint_type0_headstd/sprint_279.6M.onnx", ROOT / "runs/sprint_type0_headstd/sprint_283.0M.onnx"]


def _run(path: Path, obs: np.ndarray) -> np.ndarray:
    from training.envs import OnnxBatchPolicy

    return OnnxBatchPolicy(str(path))(obs)


def _real_observations() -> np.ndarray:
    from training.envs import SprintEnv

    env = SprintEnv(0, 8, seed=5)
    batches = [env.reset()]
    for _ in range(12):  # the first member running: the observations of a sprint under way
        obs, *_ = env.step(_run(MEMBERS[0], batches[-1]))
        batches.append(obs)
    return np.concatenate(batches).astype(np.float32)


def test_ensemble_action_is_the_members_mean_and_the_runtime_loads_it(tmp_path: Path):
    from agent.policy.onnx_policy import load_policy
    from agent.robot import nao
    from training.export import read_metadata

    out = tmp_path / "ens.onnx"
    meta = ensemble_onnx(MEMBERS, out, command="python -m training.ensemble ...")
    obs = _real_observations()
    members = [_run(m, obs) for m in MEMBERS]
    ens = _run(out, obs)
    assert np.abs(members[0] - members[1]).max() > 0.01  # two different policies, so the mean is a real test
    np.testing.assert_allclose(ens, (members[0] + members[1]) / 2, atol=1e-6)
    assert read_metadata(out) == meta
    m0, m1 = (read_metadata(m) for m in MEMBERS)
    assert meta.behavior == "sprint" and meta.robot_type == 0 and meta.physics_hash == m0.physics_hash
    assert meta.orientation_bias_deg == pytest.approx((m0.orientation_bias_deg + m1.orientation_bias_deg) / 2)
    rec = meta.training["ensemble_of"]
    assert [r["file"] for r in rec] == [m.name for m in MEMBERS]
    assert rec[1]["sha256"] == hashlib.sha256(MEMBERS[1].read_bytes()).hexdigest()
    assert meta.training["steps"] == max(m0.training["steps"], m1.training["steps"])
    assert meta.training["commands"][-1].startswith("python -m training.ensemble")
    policy = load_policy(out, nao(0), behavior="sprint")
    np.testing.assert_allclose(policy.act(obs[0]), ens[0], atol=1e-6)


@pytest.mark.parametrize("other, message", [
    ("models/sprint_type1.onnx", "robot_type 1 != 0"),
    ("models/stop_type0.onnx", "behavior 'stop' != 'sprint'"),
])
def test_ensemble_refuses_members_made_for_something_else(other: str, message: str, tmp_path: Path):
    with pytest.raises(ModelError, match=message) as e:
        ensemble_onnx([MEMBERS[0], ROOT / other], tmp_path / "ens.onnx")
    assert other in str(e.value)
    assert not (tmp_path / "ens.onnx").exists()


def test_ensemble_cli_refuses_bad_files_with_their_name(tmp_path: Path, caplog):
    bad = tmp_path / "garbage.onnx"
    bad.write_bytes(b"not a model at all")
    with caplog.at_level(logging.ERROR):
        assert main([str(tmp_path / "ens.onnx"), str(MEMBERS[0]), str(bad)]) == 1
        assert main([str(tmp_path / "ens.onnx"), str(MEMBERS[0]), str(tmp_path / "missing.onnx")]) == 1
        assert main([str(tmp_path / "ens.onnx"), str(MEMBERS[0])]) == 1
    text = caplog.text
    assert "garbage.onnx: not an ONNX model" in text
    assert "missing.onnx: no such file" in text
    assert "at least two member models" in text
    assert not (tmp_path / "ens.onnx").exists()


def test_ensemble_cli_measures_and_stores_its_heading_bias(tmp_path: Path):
    from training.export import read_metadata
    from training.orientation_bias import measure_and_store

    out = tmp_path / "ens.onnx"
    assert main([str(out), *map(str, MEMBERS), "--measure-bias", "4"]) == 0
    start = ensemble_onnx(MEMBERS, tmp_path / "plain.onnx").orientation_bias_deg
    stored = read_metadata(out).orientation_bias_deg
    m = measure_and_store(tmp_path / "plain.onnx", 4)  # the same measurement, the CLI's defaults
    assert m is not None and m.episodes >= 4 and m.mean_deg != 0.0
    assert stored == pytest.approx(start + m.mean_deg, abs=1e-9)
    assert read_metadata(tmp_path / "plain.onnx").orientation_bias_deg == pytest.approx(stored, abs=1e-9)


def test_orientation_bias_cli_refuses_a_stop_model_with_or_without_write(caplog):
    """A stop policy has no heading bias to measure: exit 1 and the reason, whether or not
    ``--write`` was asked for (without it the CLI used to exit 0)."""
    from training.orientation_bias import main as bias_main

    stop = ROOT / "models" / "stop_type0.onnx"
    before = stop.read_bytes()
    with caplog.at_level(logging.ERROR):
        assert bias_main([str(stop), "--episodes", "2"]) == 1
        assert bias_main([str(stop), "--episodes", "2", "--write"]) == 1
    assert "measured on sprint policies, this one is 'stop'" in caplog.text
    assert stop.read_bytes() == before


def test_orientation_bias_cli_exits_1_when_no_run_goes_far_enough(tmp_path: Path, caplog):
    """A random-weight sprint falls at once: nothing measured is an error, with or without ``--write``."""
    from training.orientation_bias import main as bias_main

    (member,) = _random_members(tmp_path, 1)
    with caplog.at_level(logging.ERROR):
        assert bias_main([str(member), "--episodes", "2", "--envs", "2"]) == 1
    assert "no sprint episode travelled far enough" in caplog.text


def _random_members(tmp_path: Path, n: int, **meta_changes) -> list[Path]:
    """Policies whose graphs have unnamed nodes (``write_random_policy``), with the robot's metadata."""
    import dataclasses

    from agent.policy.onnx_policy import write_random_policy
    from training.export import read_metadata

    meta = dataclasses.replace(read_metadata(MEMBERS[0]), training={}, **meta_changes)
    return [write_random_policy(tmp_path / f"r{i}.onnx", meta, seed=i) for i in range(n)]


def test_ensemble_of_unnamed_node_graphs_loads_and_averages_three(tmp_path: Path):
    members = _random_members(tmp_path, 3)
    out = tmp_path / "ens.onnx"
    ensemble_onnx(members, out)
    obs = np.random.default_rng(1).normal(size=(16, 80)).astype(np.float32)
    np.testing.assert_allclose(_run(out, obs), np.mean([_run(m, obs) for m in members], axis=0), atol=1e-6)


def test_ensemble_refuses_an_ensemble_another_opset_and_its_own_member(tmp_path: Path):
    import onnx

    members = _random_members(tmp_path, 2)
    inner = tmp_path / "inner.onnx"
    ensemble_onnx(members, inner)
    with pytest.raises(ModelError, match="is an ensemble itself"):
        ensemble_onnx([inner, members[0]], tmp_path / "nested.onnx")
    old = onnx.load(str(members[1]))
    old.opset_import[0].version = 13
    onnx.save(old, str(tmp_path / "opset13.onnx"))
    with pytest.raises(ModelError, match=r"opset13.onnx: uses opsets \[\('', 13\)\]"):
        ensemble_onnx([members[0], tmp_path / "opset13.onnx"], tmp_path / "e.onnx")
    with pytest.raises(ModelError, match="is one of the members"):
        ensemble_onnx(members, members[0])


def test_ensemble_ships_the_members_zpredictor_and_refuses_differing_ones(tmp_path: Path):
    zp = ROOT / "models" / "zpredictor_type0.json"
    members = _random_members(tmp_path, 2, zpredictor=zp.name)
    (tmp_path / zp.name).write_bytes(zp.read_bytes())
    out = tmp_path / "ens" / "ens.onnx"
    assert ensemble_onnx(members, out).zpredictor == zp.name
    assert (out.parent / zp.name).read_bytes() == zp.read_bytes()
    other = tmp_path / "other"
    other.mkdir()
    moved = other / "r1.onnx"
    moved.write_bytes(members[1].read_bytes())
    (other / zp.name).write_text("{}")
    with pytest.raises(ModelError, match="z-predictor files 'zpredictor_type0.json' differ"):
        ensemble_onnx([members[0], moved], tmp_path / "e2.onnx")
    (other / zp.name).unlink()
    with pytest.raises(ModelError, match="it is not there"):
        ensemble_onnx([members[0], moved], tmp_path / "e3.onnx")
