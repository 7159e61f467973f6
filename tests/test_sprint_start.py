"""The sprint's start: the runtime hands over settled, on a vision cycle; the env can start the same way."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from agent.robot import nao
from behaviors.base import BehaviorContext, BuildOptions
from behaviors.keyframe import SPRINT_START_POSE, SprintStartPose, pose_vector


def _ctx(robot, joint_deg, gyro=(0.0, 0.0, 0.0), vision=False, cycle=0):
    return BehaviorContext(robot=robot, cycle=cycle, time_s=0.0, play_mode="PlayOn", joint_deg=np.asarray(joint_deg, float),
                           gyro_dps=np.asarray(gyro, float), vision=vision)


def test_sprint_pose_finishes_only_when_settled():
    robot = nao(0)
    b = SprintStartPose(BuildOptions(robot=robot))
    pose = np.nan_to_num(pose_vector(robot, SPRINT_START_POSE), nan=0.0)
    for c in range(60):  # past the keyframe's 1 s, in the pose, but swaying
        b.step(_ctx(robot, pose, gyro=(40.0, 0.0, 0.0), cycle=c))
    assert not b.is_finished(_ctx(robot, pose))
    for c in range(b.settle_cycles):
        b.step(_ctx(robot, pose + 0.2, cycle=60 + c))
    assert b.is_finished(_ctx(robot, pose))
    b.reset()
    for c in range(60):  # still, but 2 deg off: not settled
        b.step(_ctx(robot, pose + 2.0, cycle=c))
    assert not b.is_finished(_ctx(robot, pose + 2.0))


def test_keyframe_start_env_hands_over_a_settled_robot():
    from training.config import RandomizationConfig, SprintConfig
    from training.envs import SprintEnv

    env = SprintEnv(0, 2, seed=1, cfg=SprintConfig(start_mode="keyframe"), rand=RandomizationConfig())
    assert env.sim.n == 4  # two slots + a pool of two preludes
    obs = env.reset()
    assert obs.shape == (2, env.sim.obs_dim)
    assert not env.early.any()
    robot = env.robot
    names = [n for n, _ in __import__("agent.observation", fromlist=["x"]).observation_layout(robot)]
    pose = np.nan_to_num(pose_vector(robot, SPRINT_START_POSE), nan=0.0)[env.sim.body_idx]
    j0 = names.index(f"joint_{robot.body_joint_names[0]}")
    assert np.abs(obs[:, j0:j0 + pose.size] - pose).max() < 0.6  # in the start pose
    assert np.abs(obs[:, names.index("gyro_x"):names.index("gyro_z") + 1]).max() <= 5.0  # at rest
    fz = [names.index(n) for n in names if n.startswith("force_") and n.endswith("_fz")]
    assert (obs[:, fz] > 5.0).all()  # standing on its feet (the "placed" start has no contact yet)
    assert (obs[:, names.index("counter")] == 0).all()
    for _ in range(30):  # auto-resets take over other prelude robots
        x = np.zeros((2, env.sim.act_dim), np.float32)
        obs, rew, term, trunc, infos = env.step(x)
        assert np.isfinite(obs).all()
    assert len(set(env.slot_robot.tolist())) == 2


def test_mixed_start_env_runs_both_starts_side_by_side():
    from training.config import RandomizationConfig, SprintConfig
    from training.envs import MixedStartSprintEnv, SprintEnv, make_batched_env

    cfg = SprintConfig(start_mode="mixed", keyframe_fraction=0.5, time_limit_s=0.6)
    env = make_batched_env("sprint", 0, 4, 3, cfg, RandomizationConfig())
    assert isinstance(env, MixedStartSprintEnv) and env.n_placed == 2
    placed, keyframe = env.parts
    assert not placed.keyframe_start and keyframe.keyframe_start and keyframe.sim.n == 4
    obs = env.reset()
    names = [n for n, _ in __import__("agent.observation", fromlist=["x"]).observation_layout(env.robot)]
    fz = [names.index(n) for n in names if n.startswith("force_") and n.endswith("_fz")]
    assert obs.shape == (4, placed.sim.obs_dim)
    assert (obs[2:, fz] > 5.0).all() and (obs[:2, fz] == 0.0).all()  # settled on its feet vs. placed, no contact yet
    # each part is the plain env of its start: the same seed gives the same observations
    alone = SprintEnv(0, 2, seed=3, cfg=SprintConfig(time_limit_s=0.6), rand=RandomizationConfig())
    np.testing.assert_array_equal(obs[:2], alone.reset())
    ended, infos_seen = [], []
    for _ in range(12):  # 10-step episodes: they end and auto-reset on both sides
        obs, rew, term, trunc, infos = env.step(np.zeros((4, placed.sim.act_dim), np.float32))
        assert obs.shape == (4, placed.sim.obs_dim) and rew.shape == term.shape == (4,)
        ended += [(i, info["keyframe_start"]) for i, info in enumerate(infos) if "episode" in info]
        infos_seen += infos
    assert sorted(i for i, _ in ended) == [0, 1, 2, 3] and all(k == (i >= 2) for i, k in ended)
    # the training log counts each start's episodes and falls (TensorBoard run/fall_rate_<start>_start)
    from training.callbacks import TrainingCallback

    cb = TrainingCallback(Path("unused.csv"), lambda *a: None, 100, checkpoint_every_s=1e9, progress_bar=False)
    cb._last_ckpt = time.time()
    cb.locals = {"infos": infos_seen}
    cb._on_step()
    placed_eps = sum(1 for i in infos_seen if "episode" in i and not i["keyframe_start"])
    kf_falls = sum(1 for i in infos_seen if "episode" in i and i["keyframe_start"] and i["fell"])
    got = cb.episodes_and_falls_by_start()
    assert got["placed"][0] == placed_eps >= 2 and got["keyframe"][1] == kf_falls and sum(v[0] for v in got.values()) == len(ended)
    with pytest.raises(ValueError, match="keyframe_fraction"):
        MixedStartSprintEnv(0, 4, cfg=SprintConfig(start_mode="mixed", keyframe_fraction=1.0))
    with pytest.raises(ValueError, match="MixedStartSprintEnv"):
        SprintEnv(0, 2, cfg=cfg)


def test_placed_start_is_the_default():
    from training.config import SprintConfig
    from training.envs import SprintEnv

    assert SprintConfig().start_mode == "placed"
    env = SprintEnv(0, 2, seed=0)
    assert not env.keyframe_start and env.sim.n == 2


def test_scheduler_starts_learned_behaviours_on_vision_cycles():
    from agent.scheduler import Plan, Scheduler
    from behaviors.registry import create_registry

    robot = nao(0)
    sched = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot), Plan(behavior="sprint"))
    from behaviors.learned import LearnedBehavior

    assert LearnedBehavior.acts_on_vision
    if not sched.available("sprint"):
        pytest.skip("no sprint model in models/")
    assert not sched._can_start("sprint", _ctx(robot, np.zeros(len(robot.joint_names)), vision=False))
    assert sched._can_start("sprint", _ctx(robot, np.zeros(len(robot.joint_names)), vision=True))
    assert sched._can_start("stand", _ctx(robot, np.zeros(len(robot.joint_names)), vision=False))


def test_sprint_hands_over_to_stop_through_the_lean_gate():
    """With ``stop_gate_lean_deg`` a due stop waits, sprinting, for a vision cycle whose world-model
    forward lean is at most the gate, for at most ``stop_gate_max_steps`` of them."""
    import math

    from agent.scheduler import Plan, Scheduler
    from agent.worldmodel.rotation import forward_lean_deg, lean_from_up_deg
    from behaviors.registry import create_registry

    robot = nao(0)

    def due(lean_deg: float, cycle: int, acc_y: float = -5.0) -> BehaviorContext:  # the run is over: a stop is due
        up = np.array([0.0, -math.sin(math.radians(lean_deg)), math.cos(math.radians(lean_deg))])
        return BehaviorContext(robot=robot, cycle=cycle, time_s=0.0, play_mode="PlayOn", joint_deg=np.zeros(len(robot.joint_names)),
                               acc_mps2=np.array([0.0, acc_y, 9.0]), vision=True, up_torso=up, time_left_s=0.0)

    rot = np.eye(3)[None].copy()
    rot[0, 2] = [0.0, -math.sin(math.radians(30.0)), math.cos(math.radians(30.0))]
    assert float(lean_from_up_deg(rot[0, 2])) == pytest.approx(30.0) == float(forward_lean_deg(rot)[0])

    def run(plan: Plan, leans: list[float], accs: list[float] | None = None) -> list[str]:
        sched = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot), plan)
        sched._stage = "main"  # past the start pose, sprinting
        accs = accs or [-5.0] * len(leans)
        return [sched._play(due(lean, 3 * i, acc)) for i, (lean, acc) in enumerate(zip(leans, accs))]

    assert run(Plan(behavior="sprint", stop_gate_lean_deg=math.inf), [35.0]) == ["stop"]  # gate off: at once
    gated = Plan(behavior="sprint", stop_gate_lean_deg=26.0, stop_gate_max_steps=4)
    assert run(gated, [35.0, 30.0, 25.0]) == ["sprint", "sprint", "stop"]
    assert run(gated, [35.0] * 6)[:5] == ["sprint"] * 4 + ["stop"]  # waits at most 4 policy steps
    both = Plan(behavior="sprint", stop_gate_lean_deg=26.0, stop_gate_acc_y_mps2=0.0)
    assert run(both, [20.0, 20.0, 20.0], [4.4, 1.0, -3.0]) == ["sprint", "sprint", "stop"]  # a foot strike's push waits too


def test_the_stop_model_carries_its_hand_over_gate(tmp_path):
    """A gate stored in the stop model's metadata applies unless the plan sets one; a model without
    one hands over at once."""
    import shutil

    from agent.policy.onnx_policy import load_policy, update_metadata
    from agent.scheduler import Plan, Scheduler
    from behaviors.registry import create_registry

    robot = nao(0)
    for name in ("sprint_type0.onnx", "stop_type0.onnx"):
        shutil.copy(f"models/{name}", tmp_path / name)
    plain = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot, models_dir=tmp_path), Plan(behavior="sprint"))
    if not plain.available("stop"):
        pytest.skip("no stop model in models/")
    update_metadata(tmp_path / "stop_type0.onnx", handover_gate_lean_deg=None, handover_gate_acc_y_mps2=None)
    plain = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot, models_dir=tmp_path), Plan(behavior="sprint"))
    assert plain.stop_gate() == (None, None)
    meta = update_metadata(tmp_path / "stop_type0.onnx", handover_gate_lean_deg=26.0, handover_gate_acc_y_mps2=0.0)
    assert load_policy(tmp_path / "stop_type0.onnx", robot, behavior="stop").metadata == meta
    stored = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot, models_dir=tmp_path), Plan(behavior="sprint"))
    assert stored.stop_gate() == (26.0, 0.0)
    mine = Plan(behavior="sprint", stop_gate_lean_deg=30.0)
    assert Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot, models_dir=tmp_path), mine).stop_gate() == (30.0, None)


def test_the_gate_waits_afresh_for_each_hand_over_and_inf_switches_it_off():
    import math

    from agent.scheduler import Plan, Scheduler
    from behaviors.registry import create_registry

    robot = nao(0)
    lean = np.array([0.0, -math.sin(math.radians(35.0)), math.cos(math.radians(35.0))])
    sched = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot),
                      Plan(behavior="sprint", stop_gate_lean_deg=26.0, stop_gate_max_steps=2))

    def ctx(cycle: int, vision: bool = True) -> BehaviorContext:
        return BehaviorContext(robot=robot, cycle=cycle, time_s=0.0, play_mode="PlayOn", joint_deg=np.zeros(len(robot.joint_names)),
                               vision=vision, up_torso=lean, time_left_s=0.0)

    assert [sched._gate_open(ctx(c)) for c in range(3)] == [False, False, True]  # 2 steps, then at once
    assert [sched._gate_open(ctx(c)) for c in range(3)] == [False, False, True]  # the next hand-over waits afresh
    assert [sched._gate_open(ctx(c, vision=False)) for c in range(5)] == [False] * 5  # only policy steps count
    off = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot),
                    Plan(behavior="sprint", stop_gate_lean_deg=math.inf, stop_gate_acc_y_mps2=0.0))
    assert off.stop_gate() == (None, None) and off._gate_open(ctx(0))
