"""The scripted gait teacher: its mirror symmetry, action mapping, CMA-ES and cloning pieces."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agent.action import action_from_targets, targets_from_action
from agent.robot import nao
from behaviors.keyframe import SPRINT_START_POSE
from training.cmaes import CMAES
from training.clone import discounted_returns, load_gait_params
from training.gait import PARAM_NAMES, PeriodicGait, initial_params, mirror_sign


def test_action_from_targets_inverts_targets_from_action() -> None:
    robot = nao(0)
    x = np.random.default_rng(0).uniform(-1, 1, (50, len(robot.body_joint_names)))
    back = action_from_targets(targets_from_action(x, robot), robot)
    np.testing.assert_allclose(back, x, atol=1e-12)


def test_mirror_signs_follow_the_axes() -> None:
    assert [mirror_sign(j) for j in ("llj1", "llj2", "llj3", "llj4", "llj5", "llj6")] == [1, -1, 1, 1, 1, -1]
    assert [mirror_sign(j) for j in ("laj1", "laj2", "laj3", "laj4")] == [1, -1, -1, -1]


def test_gait_starts_in_the_sprint_pose_and_is_mirror_symmetric() -> None:
    robot = nao(0)
    p = initial_params().copy()
    p[PARAM_NAMES.index("a_hip_roll")] = 4.0
    p[PARAM_NAMES.index("c_hip_roll")] = 2.0
    g = PeriodicGait(p, robot, ramp_s=0.0)
    names = robot.body_joint_names
    f = p[PARAM_NAMES.index("freq_hz")]
    # at t = 0 with the ramp the amplitudes are 0: joint offsets only
    start = PeriodicGait(initial_params(), robot).targets_deg(0.0)[0]
    for j, want in SPRINT_START_POSE.items():
        assert start[names.index(j)] == pytest.approx(want)
    t = np.linspace(0.0, 2.0, 37)
    for tt in t:
        now, later = g.targets_deg(tt)[0], g.targets_deg(tt + 0.5 / f)[0]
        for left in ("llj2", "llj3", "llj4", "llj5", "llj6", "laj1"):
            right = "r" + left[1:]
            assert later[names.index(right)] == pytest.approx(mirror_sign(left) * now[names.index(left)], abs=1e-9)
    a = g.actions(0.3)
    assert a.shape == (1, len(names)) and np.all(np.abs(a) <= 1.0)


def test_gait_rejects_a_wrong_parameter_count() -> None:
    with pytest.raises(ValueError, match="columns"):
        PeriodicGait(np.zeros(3), nao(0))


def test_cmaes_minimises_a_rotated_ellipsoid() -> None:
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.standard_normal((10, 10)))
    scales = np.logspace(0, 2, 10)

    def f(x: np.ndarray) -> np.ndarray:
        y = (x - 3.0) @ q
        return np.sum((scales * y) ** 2, axis=1)

    es = CMAES(np.zeros(10), 1.0, seed=0)
    for _ in range(400):
        x = es.ask()
        es.tell(f(x))
    assert f(es.mean[None])[0] < 1e-6
    # resumable: the state round-trips
    es2 = CMAES(np.zeros(10), 1.0, seed=0)
    es2.load_state(es.state())
    np.testing.assert_allclose(es2.mean, es.mean)
    assert es2.generation == es.generation


def test_discounted_returns_restart_at_episode_ends() -> None:
    rew = np.array([[1.0], [1.0], [1.0], [1.0]])
    done = np.array([[0.0], [1.0], [0.0], [0.0]])
    ret = discounted_returns(rew, done, 0.5)
    np.testing.assert_allclose(ret[:, 0], [1.5, 1.0, 1.5, 1.0])


def test_load_gait_params_refuses_a_bad_file(tmp_path) -> None:
    bad = tmp_path / "g.json"
    bad.write_text('{"params": {"freq_hz": 2}}')
    with pytest.raises(ValueError, match="g.json"):
        load_gait_params(bad)


def test_agent_train_init_gait_clones_the_gait_into_the_policy(tmp_path) -> None:
    """End to end on the real env: the cloned actor reproduces the gait far better than chance."""
    import json

    import torch

    from training.checkpoint import read_state
    from training.cli import main
    from training.ppo import load_learner

    gait = tmp_path / "best.json"
    gait.write_text(json.dumps({"params": dict(zip(PARAM_NAMES, initial_params().tolist()))}))
    out = tmp_path / "run"
    rc = main(["sprint", "--steps", "0", "--envs", "4", "--workers", "0", "--n-steps", "1024", "--out", str(out),
               "--init-gait", str(gait), "--clone-config", '{"collect_steps": 800, "epochs": 60, "noise_std": 0.02}',
               "--no-progress"])
    assert rc == 0
    state = read_state(out)
    info = state["init_clone"]
    assert info["samples"] == 800
    # the labels' variance around their mean is what an untrained (constant) actor would leave
    g = PeriodicGait(initial_params(), nao(0))
    labels = np.vstack([g.actions(k * 0.06) for k in range(200)])
    assert info["action_mse"] < 0.5 * labels.var(axis=0).mean()
    from training.envs import make_vec_env
    from training.config import SprintConfig, RandomizationConfig

    venv = make_vec_env("sprint", 0, 4, 0, 0, SprintConfig(), RandomizationConfig())
    model = load_learner(out / "checkpoint", venv, None)
    assert float(torch.exp(model.policy.log_std).mean()) == pytest.approx(0.1, rel=1e-5)
    venv.close()


def test_agent_train_init_gait_refuses_other_tasks(tmp_path) -> None:
    from training.cli import main

    rc = main(["stop", "--out", str(tmp_path / "r"), "--init-gait", str(tmp_path / "x.json"), "--sprint-model", "m.onnx"])
    assert rc == 2


def test_rollout_gaits_is_deterministic_open_loop_and_noise_makes_repeats_differ() -> None:
    from training.config import RandomizationConfig, SprintConfig
    from training.envs import make_vec_env
    from training.gait_search import rollout_gaits, score, GaitFitness

    venv = make_vec_env("sprint", 0, 4, 0, 0, SprintConfig(time_limit_s=1.2), RandomizationConfig())
    p = np.repeat(initial_params()[None], 4, axis=0)
    p[2:, PARAM_NAMES.index("a_hip_pitch")] = 0.0  # two other gaits
    r = rollout_gaits(venv, p, 0, 1.2)
    # same gait, same run (to rounding: robots of one world differ in the last bits): the physics has no noise
    assert r["dx"][0] == pytest.approx(r["dx"][1], abs=1e-9) and r["dx"][2] == pytest.approx(r["dx"][3], abs=1e-9)
    assert abs(r["dx"][0] - r["dx"][2]) > 1e-4
    assert np.all(r["t_s"] == pytest.approx(1.2)) or r["fell"].any()
    noisy = rollout_gaits(venv, p, 0, 1.2, action_noise=0.05, rng=np.random.default_rng(3))
    assert abs(noisy["dx"][0] - noisy["dx"][1]) > 1e-6
    f = score(r, GaitFitness())
    assert f.shape == (4,) and np.isfinite(f).all()
    venv.close()


def test_agent_train_stop_init_pose_clones_the_hold_the_pose_teacher(tmp_path) -> None:
    from agent.paths import models_dir
    from training.checkpoint import read_state
    from training.cli import main

    sprint = models_dir() / "sprint_type0.onnx"
    out = tmp_path / "stop"
    rc = main(["stop", "--steps", "0", "--envs", "4", "--workers", "0", "--n-steps", "1024", "--out", str(out),
               "--sprint-model", str(sprint), "--init-stop", "hold",
               "--clone-config", '{"collect_steps": 400, "epochs": 60, "batch_size": 64}', "--no-progress"])
    assert rc == 0
    info = read_state(out)["init_clone"]
    assert info["teacher"] == "stop pose" and info["samples"] == 400
    assert info["action_mse"] < 0.01  # one constant action: learnt almost exactly


def test_gait_search_fix_holds_a_parameter_and_a_resume_must_name_it(tmp_path) -> None:
    import json

    from training.gait_search import main, parse_fixed

    out = tmp_path / "g"
    args = ["--out", str(out), "--generations", "1", "--popsize", "4", "--repeats", "1", "--episode-s", "0.6",
            "--workers", "0", "--sigma", "0.5"]
    assert main(args + ["--fix", "freq_hz=4.25"]) == 0
    best = json.loads((out / "best.json").read_text())
    assert best["fixed"] == {"freq_hz": 4.25} and best["params"]["freq_hz"] == 4.25
    assert len(json.loads((out / "state.json").read_text())["mean"]) == len(PARAM_NAMES) - 1
    with pytest.raises(SystemExit):  # started with freq_hz fixed, resumed without
        main(args + ["--resume"])
    with pytest.raises(SystemExit):  # same count, another parameter
        main(args + ["--resume", "--fix", "a_knee=10"])
    assert main(args + ["--resume", "--fix", "freq_hz=4.25"]) == 0
    state = json.loads((out / "state.json").read_text())
    assert state["generation"] == 2 and state["fixed"] == {"freq_hz": 4.25} and state["x0"][0] == 4.25
    with pytest.raises(ValueError, match="already fixed"):
        parse_fixed(["freq_hz=4", "freq_hz=5"])
    with pytest.raises(ValueError, match="nothing is left"):
        parse_fixed([f"{n}=1" for n in PARAM_NAMES])
    with pytest.raises(ValueError, match="freq"):
        parse_fixed(["freq=4"])
    with pytest.raises(ValueError, match="not a number"):
        parse_fixed(["freq_hz=fast"])


def test_gait_search_refuses_an_init_that_is_not_a_gait_file(tmp_path, capsys) -> None:
    """A model given as ``--init`` by mistake: a usage error naming it, no run folder (before: a traceback)."""
    from training.gait_search import main

    model = Path(__file__).resolve().parents[1] / "models" / "sprint_type0.onnx"
    out = tmp_path / "g"
    with pytest.raises(SystemExit) as e:
        main(["--out", str(out), "--init", str(model), "--generations", "1"])
    assert e.value.code == 2 and f"{model}: not a gait file of training.gait_search" in capsys.readouterr().err
    assert not out.exists()
