"""z-predictor fit/save/load, orientation-bias metadata, gymnasium vector view."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


def test_zpredictor_fit_save_load_predicts_like_the_fit(tmp_path: Path):
    from agent.worldmodel import ZPredictor
    from training import zpredictor as zp

    data = zp.collect(0, 4, 240, seed=0)
    assert data.base.shape[0] == data.z_m.shape[0] > 500 and np.isfinite(data.base).all()
    assert set(np.unique(data.phase)) <= set(range(len(zp.PHASES)))
    assert 0.05 < data.z_m.min() and data.z_m.max() < 0.6
    model = zp.fit(data, cross_top=10, keep=40, max_features=6)
    assert model.features[0] == "legkin" and 1 <= len(model.features) <= 7
    path = tmp_path / "zpredictor_type0.json"
    model.save(path)
    loaded = zp.LinearZPredictor.load(path)
    assert isinstance(loaded, ZPredictor)
    pred = loaded.predict_from_base(data.names, data.base)
    legkin = data.base[:, data.names.index("legkin")]
    # on its training data the fit is at least as good as leg kinematics alone (up to IRLS)
    assert np.abs(pred - data.z_m).mean() <= np.abs(legkin - data.z_m).mean() + 1e-3
    report = zp.mae_by_phase(pred, data)
    assert report["all"]["n"] == data.z_m.size


def test_stepwise_aic_finds_the_informative_columns():
    from training.zpredictor import stepwise_aic

    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, 12))
    y = 2.0 * x[:, 3] - 1.0 * x[:, 7] + 0.01 * rng.normal(size=4000)
    chosen = stepwise_aic(x, y, max_features=10, thin=1)
    assert chosen[:2] == [3, 7]  # the strongest first
    assert len(chosen) <= 5  # AIC admits a few chance columns (p ~ 0.16 each), not all
    # with the default penalty for correlated samples only the real ones survive
    assert sorted(stepwise_aic(x, y, max_features=10)) == [3, 7]


def test_gym_vector_env_view_follows_the_gymnasium_vector_api():
    from training.envs import SprintEnv
    from training.vec import GymVectorEnv

    v = GymVectorEnv(SprintEnv(0, 3, seed=0))
    obs, info = v.reset(seed=0)
    assert obs.shape == (3, 80) and v.single_action_space.shape == (20,)
    for _ in range(40):
        obs, rew, term, trunc, info = v.step(np.ones((3, 20), np.float32))  # extreme targets: falls soon
        if "final_obs" in info:
            i = int(np.flatnonzero(info["_final_obs"])[0])
            assert info["final_obs"][i].shape == (80,) and "episode" in info["final_info"][i]
            break
    else:
        pytest.fail("no episode ended")


def test_env_workers_report_their_own_error_instead_of_dying_unheard():
    """Before: a worker whose env could not be built, or whose step raised, died with a traceback
    the trainer never saw; the trainer got a bare ConnectionResetError/EOFError."""
    from training.config import RandomizationConfig, SprintConfig, StopConfig
    from training.envs import make_vec_env
    from training.vec import EnvWorkerError

    with pytest.raises(EnvWorkerError, match=r"env worker 0 failed: NoSuchFile: .*/nonexistent_sprint\.onnx"):
        make_vec_env("stop", 0, 4, 2, 0, StopConfig(sprint_model="/nonexistent_sprint.onnx"), RandomizationConfig())
    venv = make_vec_env("sprint", 0, 4, 2, 0, SprintConfig(), RandomizationConfig())
    try:
        assert venv.reset().shape == (4, 80)
        with pytest.raises(EnvWorkerError, match=r"env worker \d failed: ValueError: operands could not be broadcast"):
            venv.step(np.zeros((4, 7), np.float32))  # 7 actions for a 20-joint robot
    finally:
        venv.close()  # returns although the failed worker is gone
    venv = make_vec_env("sprint", 0, 4, 2, 0, SprintConfig(), RandomizationConfig())
    try:
        venv.reset()
        venv._procs[1].kill()  # e.g. the kernel's out-of-memory killer
        venv._procs[1].join(timeout=5)
        with pytest.raises(EnvWorkerError, match=r"env worker 1 exited without a reply \(exit code -9\)"):
            venv.step(np.zeros((4, 20), np.float32))
    finally:
        venv.close()


def test_zpredictor_evaluate_measures_the_shipped_predictor_without_refitting(tmp_path: Path, capsys):
    import json

    from training import zpredictor as zp

    models = Path(__file__).resolve().parents[1] / "models"
    shipped = models / "zpredictor_type0.json"
    before = shipped.read_bytes()
    assert zp.main(["--evaluate", str(shipped), "--sprint-model", str(models / "sprint_type0.onnx"),
                    "--robots", "6", "--cycles", "400"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert shipped.read_bytes() == before  # measured, not refitted
    learned, legkin = out["test_mae"]["learned"], out["test_mae"]["leg_kinematics"]
    assert out["test_samples"] == learned["all"]["n"] > 200
    assert learned["running"]["n"] > 0 and learned["flight"]["n"] > 0
    assert sum(learned[p]["n"] for p in zp.PHASES) == learned["all"]["n"] == legkin["all"]["n"]
    assert 0.0 < learned["all"]["mae_m"] < 0.011 and 0.0 < legkin["all"]["mae_m"] < 0.011
    assert learned["all"]["mae_m"] < legkin["all"]["mae_m"]  # the fit improves on the kinematics it refines
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "other"}')
    assert zp.main(["--evaluate", str(bad), "--robots", "2", "--cycles", "30"]) == 2
    with pytest.raises(SystemExit):  # neither --out nor --evaluate
        zp.main(["--robots", "2"])
