"""Training pipeline: env reward/termination on real simulator steps, export round trip,
metadata, and resume (normalisation statistics + optimiser state survive)."""

from __future__ import annotations

import json
import logging
import pickle
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("onnxruntime")

from agent.robot import nao  # noqa: E402
from training.config import SprintConfig, StopConfig  # noqa: E402
from training.envs import SPRINT_START_POSE, STEP_S, SprintEnv, StopEnv, _pose, stop_pose_deg  # noqa: E402


def _action_for_pose(pose_deg: np.ndarray, robot_type: int = 0) -> np.ndarray:
    """The policy output whose targets are ``pose_deg`` (all joints, layout order)."""
    rob = nao(robot_type)
    body = [rob.joint_names.index(n) for n in rob.body_joint_names]
    lo = np.array([rob.joint(n).min_deg for n in rob.body_joint_names])
    hi = np.array([rob.joint(n).max_deg for n in rob.body_joint_names])
    return 2.0 * (pose_deg[body] - lo) / (hi - lo) - 1.0


def _standing_sprint(obs: np.ndarray) -> np.ndarray:
    """A "sprint policy" that stands still in the sprint start pose."""
    return np.tile(_action_for_pose(_pose(0, SPRINT_START_POSE)), (len(obs), 1))


# ------------------------------------------------------------------------ environments
def test_sprint_reward_is_torso_x_progress_and_holding_the_pose_does_not_fall():
    env = SprintEnv(0, 4, seed=1, cfg=SprintConfig(time_limit_s=3.0))
    obs = env.reset()
    assert obs.shape == (4, 80) and obs.dtype == np.float32 and np.isfinite(obs).all()
    w = env.sim.world
    np.testing.assert_allclose(w.torso_pos_m()[:, 0], -14.0, atol=1e-9)
    assert np.all(np.abs(w.facing_deg()) < 1.0)  # facing +x
    hold = np.tile(_action_for_pose(env.start_pose_deg), (4, 1))
    total = np.zeros(4)
    for t in range(20):
        x0 = w.torso_pos_m()[:, 0].copy()
        obs, rew, term, trunc, infos = env.step(hold)
        np.testing.assert_allclose(rew, w.torso_pos_m()[:, 0] - x0, atol=1e-6)
        assert not term.any() and not trunc.any()
        total += rew
    assert np.all(w.torso_pos_m()[:, 2] > 0.27)
    assert obs[0, 0] == 20  # counter = policy steps since the start
    # truncation at the time limit (3 s = 50 steps) with the episode summary
    for _ in range(30):
        obs, rew, term, trunc, infos = env.step(hold)
    assert trunc.all() and not term.any()
    for info in infos:
        assert info["episode"]["l"] == 50 and not info["fell"]
        assert "terminal_observation" in info and "speed_mps" in info
    assert np.all(env.steps == 0) and obs[0, 0] == 0  # auto-reset


def test_sprint_terminates_on_fall_and_on_finish_line():
    # thresholds moved so that the real first step crosses them: z 0.355 m < 0.5 m is a "fall",
    # x -14 m > -14.5 m is past the "finish line"
    for cfg, key in ((SprintConfig(fall_z_m=0.5), "fell"), (SprintConfig(finish_x_m=-14.5), "finished")):
        env = SprintEnv(0, 2, seed=2, cfg=cfg)
        env.reset()
        hold = np.tile(_action_for_pose(env.start_pose_deg), (2, 1))
        obs, rew, term, trunc, infos = env.step(hold)
        assert term.all() and not trunc.any()
        other = "finished" if key == "fell" else "fell"
        assert all(info[key] and not info[other] and info["episode"]["l"] == 1 for info in infos)
        np.testing.assert_allclose(env.sim.world.torso_pos_m()[:, 0], -14.0, atol=1e-9)  # reset to the start
    # the default thresholds are the paper's
    assert SprintConfig().fall_z_m == 0.27 and SprintConfig().finish_x_m == 14.0


def _assert_progress_reward(env: SprintEnv, action: np.ndarray, steps: int, shaping) -> None:
    """Step ``env`` and check each step's reward = torso x progress (m) + ``shaping(world)``."""
    w = env.sim.world
    for _ in range(steps):
        x0 = w.torso_pos_m()[:, 0].copy()
        _, rew, term, _, _ = env.step(action)
        assert not term.any()
        np.testing.assert_allclose(rew, w.torso_pos_m()[:, 0] - x0 + shaping(w), atol=1e-6)


def test_sprint_reward_shaping_and_up_vector_fall():
    cfg = SprintConfig(alive_bonus=0.15, fall_penalty=0.5)
    env = SprintEnv(0, 2, seed=3, cfg=cfg)
    env.reset()
    hold = np.tile(_action_for_pose(env.start_pose_deg), (2, 1))
    _assert_progress_reward(env, hold, 5, lambda w: 0.15)
    # an up-vector threshold no torso reaches (up z <= 1): the first step is a fall by that rule
    # alone (the torso stays high), and penalised
    env = SprintEnv(0, 2, seed=3, cfg=SprintConfig(alive_bonus=0.15, fall_penalty=0.5, fall_up_z=1.01))
    env.reset()
    x0 = env.sim.world.torso_pos_m()[:, 0].copy()
    _, rew, term, _, infos = env.step(hold)
    assert term.all() and all(i["fell"] for i in infos)
    assert all(i["terminal_observation"] is not None for i in infos) and min(i["distance_m"] for i in infos) > -0.01
    assert (rew < -0.4).all() and (rew > -0.6).all()  # -0.5 + a sub-cm x change
    assert SprintConfig().alive_bonus == 0.0 and SprintConfig().fall_penalty == 0.0 and SprintConfig().fall_up_z == 0.0
    assert SprintConfig().tilt_rate_penalty == 0.0 and SprintConfig().heading_penalty == 0.0


def test_sprint_heading_penalty_charges_the_wrapped_facing_error():
    env = SprintEnv(0, 2, seed=3, cfg=SprintConfig(heading_penalty=3.0, start_heading_deg=170.0))
    env.reset()
    hold = np.tile(_action_for_pose(env.start_pose_deg), (2, 1))

    def charge(w) -> np.ndarray:
        err_deg = (w.facing_deg() - 170.0 + 180.0) % 360.0 - 180.0
        assert np.all(np.abs(err_deg) < 20.0)  # placed facing ~170 deg: a small error, not ~340 deg
        return -3.0 * np.radians(err_deg) ** 2

    _assert_progress_reward(env, hold, 3, charge)
    # the same robots charged against a heading 90 deg off pay ~3 * (pi/2)^2 a step
    env = SprintEnv(0, 2, seed=3, cfg=SprintConfig(heading_penalty=3.0, start_heading_deg=170.0))
    env.reset()
    env.cfg = SprintConfig(heading_penalty=3.0, start_heading_deg=80.0)
    _, rew, _, _, _ = env.step(hold)
    assert np.all(np.abs(rew + 3.0 * (np.pi / 2) ** 2) < 0.3)


def test_sprint_tilt_rate_penalty_charges_pitch_and_roll_rate_only():
    env = SprintEnv(0, 2, seed=3, cfg=SprintConfig(tilt_rate_penalty=2.0))
    env.reset()
    # a push of the start pose's arms and legs so that the torso rocks
    act = np.tile(_action_for_pose(env.start_pose_deg), (2, 1))
    act[:, ::2] = np.clip(act[:, ::2] + 0.6, -1, 1)
    charged = []

    def charge(w) -> np.ndarray:
        wr = w.torso_angvel_rad_s()
        charged.append(wr[:, 0] ** 2 + wr[:, 1] ** 2)
        return -2.0 * charged[-1]

    _assert_progress_reward(env, act, 6, charge)
    assert np.max(charged) > 1e-3  # the penalty was exercised, not just zero


def test_config_values_are_checked():
    from training.config import PPOConfig, RandomizationConfig

    for bad in ({"mass_scale": "0.05"}, {"extra_latency_cycles": 1.5}, {"beam_noise": 1}, {"heading_deg": -1.0}):
        with pytest.raises(ValueError):
            RandomizationConfig(**bad)
    for bad in ({"target_kl": "0.01"}, {"target_kl": 0.0}, {"n_epochs": 2.5}, {"learning_rate": -1.0}):
        with pytest.raises(ValueError):
            PPOConfig(**bad)
    assert PPOConfig(target_kl=0.02).target_kl == 0.02


def test_stop_reward_is_pose_distance_decrease_plus_survival_and_success_after_2s():
    env = StopEnv(0, 2, seed=3, cfg=StopConfig(run_min_s=0.1, run_max_s=0.2), sprint_policy=_standing_sprint)
    env.reset()
    target = stop_pose_deg(0)
    act = np.tile(_action_for_pose(target), (2, 1))
    body = env.sim.body_idx
    for t in range(60):
        d0 = np.linalg.norm(env.sim.world.joint_deg()[env.slot_robot][:, body] - env.target_deg, axis=1)
        obs, rew, term, trunc, infos = env.step(act)
        if term.any():
            break
        d1 = np.linalg.norm(env.sim.world.joint_deg()[env.slot_robot][:, body] - env.target_deg, axis=1)
        np.testing.assert_allclose(rew, d0 - d1 + 1.0, atol=1e-4)
    assert term.all(), "standing in the target pose must succeed"
    for info in infos:
        assert info["success"] and not info["fell"]
        assert info["episode"]["l"] >= int(round(2.0 / 0.06))
    # the succeeding step also pays the survive bonus of every step left to the 6-s limit (v3)
    left = env.max_steps - np.array([info["episode"]["l"] for info in infos])
    assert (left > 0).all() and (rew > left).all() and (rew < left + 1.0 + 1.0).all()


def test_stop_reward_penalises_a_fall_and_pays_success_the_remaining_survival():
    from training.envs import stop_reward

    c = StopConfig()
    prev, dist = np.array([10.0, 10.0, 10.0]), np.array([8.0, 8.0, 8.0])
    fell, success = np.array([False, True, False]), np.array([False, False, True])
    rew = stop_reward(prev, dist, fell, success, np.array([40, 40, 40]), c)
    np.testing.assert_allclose(rew, [2.0 + 1.0, 2.0 - c.fall_penalty, 2.0 + 1.0 + 40 * 1.0])
    v2 = StopConfig(fall_penalty=0.0, success_pays_remaining=False)
    np.testing.assert_allclose(stop_reward(prev, dist, fell, success, np.array([40, 40, 40]), v2), [3.0, 2.0, 3.0])


def test_stop_travel_penalty_pays_per_metre_of_torso_path_after_the_hand_over():
    """Two identical worlds handed over from the shipped sprint: with ``travel_penalty_per_m`` each
    step pays exactly that much less per metre of horizontal torso path."""
    from agent.paths import models_dir
    from training.envs import OnnxBatchPolicy, stop_reward

    sprint = OnnxBatchPolicy(str(models_dir() / "sprint_type0.onnx"))
    k = 100.0
    base = StopEnv(0, 2, seed=5, cfg=StopConfig(run_min_s=0.6, run_max_s=0.9), sprint_policy=sprint)
    pen = StopEnv(0, 2, seed=5, cfg=StopConfig(run_min_s=0.6, run_max_s=0.9, travel_penalty_per_m=k), sprint_policy=sprint)
    base.reset(), pen.reset()
    act = np.zeros((2, base.sim.act_dim))
    paths = []
    for _ in range(5):
        p0 = pen.sim.world.torso_pos_m()[pen.slot_robot, :2].copy()
        _, r0, *_ = base.step(act)
        _, r1, term, trunc, _ = pen.step(act)
        if (term | trunc).any():  # the slot took a new robot: its path is not this step's
            break
        step_m = np.linalg.norm(pen.sim.world.torso_pos_m()[pen.slot_robot, :2] - p0, axis=1)
        np.testing.assert_allclose(r1, r0 - k * step_m, atol=1e-4)
        paths.append(step_m)
    assert np.sum(paths) > 0.1, "a robot handed over at a run keeps moving"
    with pytest.raises(ValueError):
        StopConfig(travel_penalty_per_m=-1.0)
    np.testing.assert_allclose(stop_reward(np.ones(1), np.ones(1), np.zeros(1, bool), np.zeros(1, bool), np.ones(1),
                                           StopConfig(travel_penalty_per_m=50.0), np.array([0.02])), [0.0])


def test_stop_preludes_run_the_pure_sprint_until_the_hand_over():
    """A prelude longer than the take-over delay (1 s) is not pulled towards the stop pose, also
    for the robots the slots pointed at before the first hand-over (robot e of slot e)."""
    env = StopEnv(0, 2, seed=3, cfg=StopConfig(run_min_s=2.4, run_max_s=2.4), sprint_policy=_standing_sprint)
    env.reset()
    body = env.sim.body_idx
    joints, start_body = env.sim.world.joint_deg()[:, body], _pose(0, SPRINT_START_POSE)[body]
    moved = np.abs(start_body - env.target_deg) > 20.0  # e.g. the stop pose lowers the arms
    assert moved.sum() >= 2
    np.testing.assert_allclose(joints[:, moved], np.broadcast_to(start_body[moved], (len(joints), int(moved.sum()))), atol=3.0)



def _prelude_targets_s(cfg: StopConfig, draws: int) -> np.ndarray:
    env = StopEnv(0, 2, seed=5, cfg=cfg, sprint_policy=_standing_sprint)
    everyone = np.ones(env.sim.n, bool)
    out = []
    for _ in range(draws):
        env._start_preludes(everyone)
        out.append(env.run_target * STEP_S)
    return np.concatenate(out)


def test_stop_prelude_focus_weights_its_range_and_changes_nothing_when_off():
    base = StopConfig(run_min_s=0.42, run_max_s=4.5)
    uniform = _prelude_targets_s(base, 40)
    focused = _prelude_targets_s(StopConfig(run_min_s=0.42, run_max_s=4.5, focus_prob=0.5, focus_min_s=1.0, focus_max_s=1.5), 40)
    inside = lambda t: float(np.mean((t >= 1.0 - 1e-9) & (t <= 1.5 + 1e-9)))  # noqa: E731
    assert inside(uniform) < 0.25 and inside(focused) > 0.4  # expected 0.12 and 0.56 of 160 draws
    assert uniform.min() >= 0.42 - 0.03 and uniform.max() <= 4.5 + 0.03
    off = _prelude_targets_s(StopConfig(run_min_s=0.42, run_max_s=4.5, focus_prob=0.0, focus_min_s=1.0, focus_max_s=1.5), 40)
    np.testing.assert_array_equal(off, uniform)  # no extra random draws: old runs replay exactly
    with pytest.raises(ValueError, match="focus range"):
        StopConfig(run_min_s=0.42, run_max_s=1.8, focus_prob=0.3, focus_min_s=1.0, focus_max_s=2.5)
    with pytest.raises(ValueError, match="focus_prob"):
        StopConfig(focus_prob=1.5)


class _BiasedStandingSprint:
    """The standing stand-in sprint with a stored orientation-bias correction; keeps what it saw."""

    metadata = {"orientation_bias_deg": "-4.5"}

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.seen.append(np.asarray(obs).copy())
        return _standing_sprint(obs)


def test_stop_preludes_see_the_sprint_models_orientation_correction_and_the_stop_its_own():
    from agent.worldmodel.rotation import wrap_deg

    sprint = _BiasedStandingSprint()
    env = StopEnv(0, 2, seed=3, cfg=StopConfig(run_min_s=0.3, run_max_s=0.3), sprint_policy=sprint)
    assert env.sprint_bias_deg == -4.5
    obs = env.reset()
    pre = ~env.in_slot
    o = 2  # observation index of the orientation (deg)
    plain = env.sim.observation(env.robot_steps, orientation_bias_deg=0.0)
    np.testing.assert_allclose(obs[:, o], plain[env.slot_robot, o], atol=1e-4)  # the stop: sim bias, 0
    env.step(np.zeros((2, env.sim.act_dim), np.float32))
    seen = sprint.seen[-1]  # the preludes' observations of that step, before it was simulated
    assert len(seen) == int(pre.sum()) >= 1
    heading = plain[pre, o]
    np.testing.assert_allclose(seen[:, o], wrap_deg(heading - 4.5), atol=1e-3)
    env.close()

# ------------------------------------------------------------------------ training, export, resume
@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from training.cli import main

    out = tmp_path_factory.mktemp("run") / "sprint"
    rc = main(["sprint", "--robot-type", "0", "--steps", "4096", "--envs", "16", "--workers", "0", "--out", str(out), "--no-progress", "--seed", "1"])
    assert rc == 0
    return out


def test_checkpoint_files_are_small_and_complete(trained_run: Path):
    ck = trained_run / "checkpoint"
    for name in ("model.zip", "vecnormalize.pkl", "state.json"):
        assert (ck / name).is_file()
    assert sum(p.stat().st_size for p in ck.iterdir()) < 3_000_000
    lines = (trained_run / "progress.csv").read_text().splitlines()
    assert lines[0].startswith("steps,wall_time_s,episodes,mean_reward,episode_length,speed_mps,falls")
    assert len(lines) >= 2


def test_export_round_trip_torch_vs_onnxruntime_on_real_observations(trained_run: Path, tmp_path: Path):
    import onnxruntime as ort
    import torch

    from agent.policy.onnx_policy import load_policy
    from training.export import export_onnx, policy_module, read_metadata

    out = tmp_path / "sprint_type0.onnx"
    meta = export_onnx(trained_run, out)
    env = SprintEnv(0, 8, seed=5)
    obs = env.reset()
    rng = np.random.default_rng(0)
    batches = [obs]
    for _ in range(10):
        obs, *_ = env.step(rng.uniform(-1, 1, (8, 20)).astype(np.float32))
        batches.append(obs)
    obs = np.concatenate(batches)
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["obs"] and [o.name for o in sess.get_outputs()] == ["action"]
    a_onnx = sess.run(["action"], {"obs": obs})[0]
    with torch.no_grad():
        a_torch = policy_module(trained_run)(torch.as_tensor(obs)).numpy()
    np.testing.assert_allclose(a_onnx, a_torch, atol=1e-5)
    assert a_onnx.min() >= -1.0 and a_onnx.max() <= 1.0
    # normalisation is inside the graph: SB3's own deterministic action on normalised input agrees
    from stable_baselines3 import PPO

    model = PPO.load(trained_run / "checkpoint" / "model.zip", device="cpu")
    with (trained_run / "checkpoint" / "vecnormalize.pkl").open("rb") as f:
        vn = pickle.load(f)
    a_sb3, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(np.clip(a_sb3, -1, 1), a_onnx, atol=1e-5)
    # metadata: present, parsed by the runtime's contract, accepted by its loader
    md = read_metadata(out)
    assert md == meta
    assert md.behavior == "sprint" and md.robot_type == 0 and md.obs_dim == 80 and md.act_dim == 20
    assert md.joint_order == nao(0).body_joint_names and md.k == 7.0 and md.action_period_cycles == 3
    assert md.physics_hash and md.training["steps"] >= 4096 and md.training["commands"]
    import mujoco

    from training.checkpoint import read_state

    assert read_state(trained_run)["mujoco_version"] == mujoco.__version__  # the engine it trained on
    md.check(robot_type=0, obs_layout_version=md.obs_layout_version, obs_dim=80, joint_order=nao(0).body_joint_names)
    policy = load_policy(out, nao(0), behavior="sprint")
    np.testing.assert_allclose(policy.act(obs[3]), a_onnx[3], atol=1e-6)


def test_resume_keeps_normalisation_statistics_and_optimizer_state(trained_run: Path, tmp_path: Path, caplog):
    import shutil

    import torch

    from training.checkpoint import read_state
    from training.cli import main
    from training.envs import make_vec_env
    from training.config import RandomizationConfig
    from training.ppo import load_learner

    run = tmp_path / "resumed"
    shutil.copytree(trained_run, run)
    ck = run / "checkpoint"
    with (ck / "vecnormalize.pkl").open("rb") as f:
        saved_vn = pickle.load(f)
    venv = make_vec_env("sprint", 0, 16, 0, 9, SprintConfig(), RandomizationConfig())
    model = load_learner(ck, venv, None)
    vn = model.get_env()
    np.testing.assert_array_equal(vn.obs_rms.mean, saved_vn.obs_rms.mean)
    np.testing.assert_array_equal(vn.obs_rms.var, saved_vn.obs_rms.var)
    assert vn.obs_rms.count == saved_vn.obs_rms.count and vn.training
    opt = model.policy.optimizer.state_dict()
    saved_steps = {k: float(v["step"]) for k, v in opt["state"].items()}
    assert saved_steps and min(saved_steps.values()) > 0  # Adam moments came back, not fresh
    saved_exp_avg = {k: v["exp_avg"].clone() for k, v in opt["state"].items()}
    assert any(float(t.abs().sum()) > 0 for t in saved_exp_avg.values())
    steps0 = model.num_timesteps
    venv.close()
    # as if trained on another engine: resuming says so (the numbers would differ)
    state_file = ck / "state.json"
    # and on an older env version with no recorded history: the resumed run records the change
    old = {k: v for k, v in read_state(run).items() if k != "env_history"}
    state_file.write_text(json.dumps(dict(old, mujoco_version="0.0.0", env_version=0)))
    # a run that died after its last checkpoint left a row past it: resuming drops it
    csv_path = run / "progress.csv"
    rows_before = csv_path.read_text().splitlines()
    csv_path.write_text("\n".join(rows_before + [f"{steps0 + 999},1.0,3,0.0,1.0,1.0,0,0.0,0,0,1.0"]) + "\n")
    # continue training for one more rollout through the CLI
    with caplog.at_level(logging.WARNING):
        rc = main(["sprint", "--steps", str(steps0 + 4096), "--envs", "16", "--workers", "0", "--out", str(run), "--resume", str(run), "--no-progress"])
    assert rc == 0
    assert any("trained on MuJoCo 0.0.0" in r.getMessage() for r in caplog.records)
    assert any("dropping 1 rows past the checkpoint" in r.getMessage() for r in caplog.records)
    logged = [int(line.split(",")[0]) for line in csv_path.read_text().splitlines()[1:]]
    assert logged == sorted(logged) and logged[-1] == steps0 + 4096 and len(logged) == len(rows_before)
    st = read_state(run)
    assert st["steps"] == steps0 + 4096 and len(st["commands"]) == 2
    from training.envs import ENV_VERSION

    assert st["env_history"] == [{"env_version": 0, "from_steps": 0}, {"env_version": ENV_VERSION, "from_steps": steps0}]
    with (ck / "vecnormalize.pkl").open("rb") as f:
        vn2 = pickle.load(f)
    # statistics continued, not restarted: + one reset batch (16) + one rollout (4096)
    assert vn2.obs_rms.count == pytest.approx(saved_vn.obs_rms.count + 16 + 4096)
    from stable_baselines3 import PPO

    m2 = PPO.load(ck / "model.zip", device="cpu")
    opt2 = m2.policy.optimizer.state_dict()
    n_updates = 10 * (4096 // 64)  # epochs * minibatches of one rollout
    for k, s in saved_steps.items():
        assert float(opt2["state"][k]["step"]) == pytest.approx(s + n_updates)  # Adam continued
    assert not torch.equal(opt2["state"][0]["exp_avg"], saved_exp_avg[0])


def test_resume_with_ppo_overrides(trained_run: Path, tmp_path: Path):
    import shutil

    from stable_baselines3 import PPO

    from training.checkpoint import read_state
    from training.cli import main

    run = tmp_path / "tuned"
    shutil.copytree(trained_run, run)
    steps0 = read_state(run)["steps"]
    rc = main(["sprint", "--steps", str(steps0 + 4096), "--envs", "16", "--workers", "0", "--out", str(run), "--resume", str(run),
               "--no-progress", "--ppo-config", '{"target_kl": 0.015, "learning_rate": 1e-4, "linear_lr_schedule": false}'])
    assert rc == 0
    st = read_state(run)
    assert st["ppo"]["target_kl"] == 0.015 and st["ppo"]["learning_rate"] == 1e-4
    m = PPO.load(run / "checkpoint" / "model.zip", device="cpu")
    assert m.target_kl == 0.015 and m.lr_schedule(0.5) == pytest.approx(1e-4)
    # the networks are fixed by the checkpoint: such a change is refused with a message
    assert main(["sprint", "--steps", str(steps0 + 8192), "--out", str(run), "--resume", str(run), "--no-progress",
                 "--ppo-config", '{"hidden": [32, 32]}']) == 2
    # run-size fields have their own flags; bad values are refused, not saved
    for bad in ('{"n_envs": 16}', '{"target_kl": "0.01"}', '[1]'):
        assert main(["sprint", "--steps", str(steps0 + 8192), "--out", str(run), "--resume", str(run), "--no-progress",
                     "--ppo-config", bad]) == 2
    assert read_state(run)["ppo"]["target_kl"] == 0.015
    # a later resume without the flag keeps the overrides
    assert main(["sprint", "--steps", str(steps0 + 8192), "--envs", "16", "--workers", "0", "--out", str(run),
                 "--resume", str(run), "--no-progress"]) == 0
    m = PPO.load(run / "checkpoint" / "model.zip", device="cpu")
    assert m.target_kl == 0.015 and read_state(run)["ppo"]["target_kl"] == 0.015


def test_init_from_another_robot_types_run(trained_run: Path, tmp_path: Path):
    """A type-1 run starts from the type-0 run's weights and statistics with its own step count;
    another task is refused."""
    from training.checkpoint import read_state
    from training.cli import main

    with (trained_run / "checkpoint" / "vecnormalize.pkl").open("rb") as f:
        source_vn = pickle.load(f)
    out = tmp_path / "type1"
    rc = main(["sprint", "--robot-type", "1", "--init-from", str(trained_run), "--steps", "4096", "--envs", "16",
               "--workers", "0", "--out", str(out), "--no-progress", "--seed", "3"])
    assert rc == 0
    st = read_state(out)
    assert st["robot_type"] == 1 and st["steps"] == 4096 and st["seed"] == 3
    assert st["init_from"]["robot_type"] == 0 and st["init_from"]["steps"] == read_state(trained_run)["steps"]
    with (out / "checkpoint" / "vecnormalize.pkl").open("rb") as f:
        vn = pickle.load(f)
    assert vn.obs_rms.count == pytest.approx(source_vn.obs_rms.count + 16 + 4096)  # the source's statistics, continued
    for bad in (["stop", "--robot-type", "0", "--sprint-model", "models/sprint_type0.onnx"],):
        assert main([*bad, "--init-from", str(trained_run), "--steps", "4096", "--envs", "16", "--workers", "0",
                     "--out", str(tmp_path / "refused"), "--no-progress"]) == 2
    assert not (tmp_path / "refused" / "checkpoint").exists()


def test_sigterm_interrupts_once_and_ignores_the_next():
    """The final checkpoint after a SIGTERM must survive the second SIGTERM that `timeout` sends to the group."""
    import signal

    from training.cli import _interrupt_once

    previous = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _interrupt_once)
        with pytest.raises(KeyboardInterrupt):
            _interrupt_once(signal.SIGTERM, None)
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_action_std_reset_on_resume_is_applied_and_recorded(trained_run: Path, tmp_path: Path):
    """--action-std sets every joint's std before the PPO updates of a resumed run, and the reset is
    kept in state.json (and so in the export's metadata); a std outside (0, 1] is refused."""
    import io
    import zipfile

    import torch

    from training.checkpoint import read_state
    from training.cli import main
    from training.export import build_metadata

    before = read_state(trained_run)["steps"]
    out = tmp_path / "explore"
    common = ["--steps", str(before + 4096), "--envs", "16", "--workers", "0", "--no-progress", "--resume", str(trained_run)]
    assert main(["sprint", *common, "--out", str(out), "--action-std", "0.3"]) == 0
    st = read_state(out)
    assert st["action_std_resets"] == [{"at_steps": before, "action_std": 0.3}]
    with zipfile.ZipFile(out / "checkpoint" / "model.zip") as z:
        std = torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu")["log_std"].exp()
    assert std.shape == (20,) and torch.allclose(std, torch.full((20,), 0.3), rtol=0.05)  # one update moves it a little
    assert build_metadata(st, 80, 20).training["action_std_resets"] == st["action_std_resets"]
    for bad in ("0", "1.5"):
        assert main(["sprint", *common, "--out", str(tmp_path / "refused"), "--action-std", bad]) == 2
    assert not (tmp_path / "refused").exists()


def test_init_from_maps_a_type0_policy_onto_type4_by_name(trained_run: Path, tmp_path: Path):
    """Type 4 (toes: 108 observations, 22 joints) starts from a type-0 policy: on real type-4
    observations its 20 shared joints act exactly as the source does on the same named
    observations, the toes target 0 deg, and agent-train records the mapping."""
    import pickle

    import torch
    from stable_baselines3 import PPO

    from agent.action import targets_from_action
    from agent.observation import observation_layout
    from agent.robot import nao
    from training.checkpoint import read_state
    from training.cli import main
    from training.config import PPOConfig, RandomizationConfig, SprintConfig
    from training.envs import make_vec_env
    from training.ppo import build_ppo, wrap_normalize
    from training.transfer import transfer_policy

    cfg = PPOConfig(n_envs=16, n_steps=256, n_workers=0)
    venv = make_vec_env("sprint", 4, 16, 0, 5, SprintConfig(), RandomizationConfig())
    try:
        model = build_ppo(wrap_normalize(venv, cfg), cfg, 0, None)
        counts = transfer_policy(trained_run / "checkpoint", 0, model, 4)
        assert counts == {"shared_obs": 80, "new_obs": 28, "shared_joints": 20, "new_joints": 2}
        vn = model.get_vec_normalize_env()
        vn.training = False  # keep the transferred statistics while stepping
        vn.reset()
        for _ in range(20):  # a few real steps, so the observations move
            vn.step(np.zeros((16, 22), np.float32))
        obs4 = vn.get_original_obs()
    finally:
        venv.close()
    names4 = [n for n, _ in observation_layout(nao(4))]
    obs0 = obs4[:, [names4.index(n) for n, _ in observation_layout(nao(0))]]
    src = PPO.load(trained_run / "checkpoint" / "model.zip", device="cpu")
    with (trained_run / "checkpoint" / "vecnormalize.pkl").open("rb") as f:
        src_vn = pickle.load(f)

    def mean_action(m: PPO, norm, obs: np.ndarray) -> np.ndarray:
        x = np.clip((obs - norm.obs_rms.mean) / np.sqrt(norm.obs_rms.var + norm.epsilon), -norm.clip_obs, norm.clip_obs)
        with torch.no_grad():
            return m.policy.get_distribution(torch.as_tensor(x, dtype=torch.float32)).distribution.mean.numpy()

    a0, a4 = mean_action(src, src_vn, obs0), mean_action(model, vn, obs4)
    j4 = list(nao(4).body_joint_names)
    shared = [j4.index(j) for j in nao(0).body_joint_names]
    np.testing.assert_allclose(a4[:, shared], a0, atol=1e-5)
    toes = [i for i in range(22) if i not in shared]
    np.testing.assert_allclose(targets_from_action(a4, nao(4))[:, toes], 0.0, atol=1e-3)

    out = tmp_path / "type4"
    assert main(["sprint", "--robot-type", "4", "--init-from", str(trained_run), "--steps", "4096", "--envs", "16",
                 "--workers", "0", "--out", str(out), "--no-progress"]) == 0
    st = read_state(out)
    assert st["robot_type"] == 4 and st["obs_dim"] == 108 and st["init_from"]["mapped_by_name"] == counts


def test_training_curve_png_from_a_real_run(trained_run: Path, tmp_path: Path):
    from training.plots import plot_progress, read_progress

    assert read_progress(trained_run)["steps"][-1] == 4096
    png = plot_progress(trained_run, tmp_path / "curve.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def _handover_pick(lean_pick_prob: float) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Slot 0's next robot after a running pool: (picked, ready robots, their leans (deg), their overdue steps)."""
    from agent.worldmodel.rotation import forward_lean_deg

    cfg = StopConfig(sprint_model="models/sprint_type0.onnx", run_min_s=0.42, run_max_s=1.8, lean_pick_prob=lean_pick_prob)
    env = StopEnv(0, 2, seed=4, cfg=cfg, pool=8)
    env.reset(seed=4)
    for _ in range(12):
        env._advance(None)
    old = np.zeros(env.sim.n, bool)
    old[env.slot_robot[0]] = True
    env.in_slot[old] = False
    env._start_preludes(old)
    ready = np.flatnonzero(~env.in_slot & (env.robot_steps >= env.run_target))
    lean = forward_lean_deg(env.sim.state.torso_rot[ready])
    overdue = env.robot_steps[ready] - env.run_target[ready]
    env._assign(np.array([0]))
    return int(env.slot_robot[0]), ready, lean, overdue


def test_stop_lean_pick_hands_over_the_due_robot_leaning_forward_most():
    picked, ready, lean, overdue = _handover_pick(1.0)
    assert ready.size >= 3 and np.ptp(lean) > 1.0  # real sprint preludes, at different phases
    assert picked == ready[np.argmax(lean)]
    picked0, ready0, _, overdue0 = _handover_pick(0.0)
    np.testing.assert_array_equal(ready0, ready)  # same pool: the pick draws after the preludes
    assert picked0 == ready0[np.argmax(overdue0)] and picked0 != picked  # the lean pick changed the hand-over
    with pytest.raises(ValueError, match="lean_pick_prob"):
        StopConfig(lean_pick_prob=-0.1)


@pytest.mark.parametrize("flag, text, message", [
    ("--task-config", '{"fall_penaltyy": 1}', "--task-config: unknown keys ['fall_penaltyy'] (known: "),
    ("--randomize", '{"mass_scale": 0.05,', "--randomize: not valid JSON"),
    ("--ppo-config", '[1]', "--ppo-config must be a JSON object"),
    ("--resume", "/nonexistent/run", "--resume /nonexistent/run: no checkpoint in /nonexistent/run"),
])
def test_bad_command_line_input_is_refused_with_its_flag(flag, text, message, tmp_path, caplog):
    from training.cli import main

    out = tmp_path / "refused"
    assert main(["sprint", "--steps", "4096", "--envs", "16", "--workers", "0", "--out", str(out), "--no-progress",
                 flag, text]) == 2
    assert message in caplog.text and not out.exists()


@pytest.mark.parametrize("model, robot_type, message", [
    ("tests/does_not_exist.onnx", "0", "model file not found"),
    ("models/stop_type0.onnx", "0", "made for behaviour 'stop', not 'sprint'"),
    ("models/sprint_type0.onnx", "1", "robot type 0 != 1"),
])
def test_stop_training_refuses_a_bad_sprint_model_before_starting(model, robot_type, message, tmp_path, caplog):
    """Before: the env workers crashed on it (a ConnectionResetError traceback in the trainer)."""
    from training.cli import main

    out = tmp_path / "refused"
    root = Path(__file__).resolve().parents[1]
    assert main(["stop", "--steps", "4096", "--envs", "16", "--workers", "0", "--out", str(out), "--no-progress",
                 "--robot-type", robot_type, "--sprint-model", str(root / model)]) == 2
    assert f"sprint model: {root / model}: " in caplog.text and message in caplog.text and not out.exists()
