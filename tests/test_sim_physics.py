"""Physics core of the embedded simulator: model parameters, sensors, freezing, determinism."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from agent.robot import nao
from simulator.mjcf import build_mjcf
from simulator.physics_config import DEFAULT_PHYSICS, config_hash
from simulator.world import World


def _model(types, independent=True):
    return mujoco.MjModel.from_xml_string(build_mjcf(types, DEFAULT_PHYSICS, independent))


def test_config_hash_stable_and_in_model():
    h = config_hash(DEFAULT_PHYSICS)
    assert len(h) == 12 and h == config_hash(DEFAULT_PHYSICS)
    assert h in build_mjcf([0], DEFAULT_PHYSICS, True)


@pytest.mark.parametrize("rtype", [0, 1, 2, 3, 4])
def test_masses_inertias_ranges(rtype):
    spec = nao(rtype)
    m = _model([rtype])
    total = 0.0
    for b in spec.bodies:
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"r0/{b.name}")
        assert m.body_mass[bid] == pytest.approx(b.mass_kg, rel=1e-9)
        assert np.allclose(m.body_inertia[bid], b.inertia_kg_m2(), rtol=1e-6)
        total += m.body_mass[bid]
    assert total == pytest.approx(4.6071, abs=1e-6)
    for j in spec.joints:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"r0/{j.perceptor}")
        assert np.allclose(np.degrees(m.jnt_range[jid]), (j.min_deg, j.max_deg))
        assert np.allclose(m.jnt_axis[jid], np.array(j.axis) / np.linalg.norm(j.axis))
    assert m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ball")] == pytest.approx(0.026)


def test_reference_table_values():
    spec = nao(0)
    assert spec.body("torso").inertia_kg_m2()[0] == pytest.approx(4.3004e-3, rel=1e-3)
    assert spec.body("neck").inertia_kg_m2()[0] == pytest.approx(4.4983e-5, rel=1e-3)
    assert spec.body("rthigh").inertia_kg_m2()[0] == pytest.approx(5.6146e-4, rel=1e-3)
    assert nao(4).body("rtoe").inertia_kg_m2()[1] == pytest.approx(1.2024e-5, rel=1e-3)


def test_no_self_collision_but_robots_collide_on_field():
    m = _model([0, 0], independent=False)
    g = lambda s: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, s)  # noqa: E731
    coll = lambda a, b: bool((m.geom_contype[a] & m.geom_conaffinity[b]) or (m.geom_contype[b] & m.geom_conaffinity[a]))  # noqa: E731
    assert not coll(g("r0/rfoot"), g("r0/lfoot"))
    assert coll(g("r0/rfoot"), g("r1/lfoot"))
    assert coll(g("r0/rfoot"), g("floor")) and coll(g("ball"), g("r1/head"))
    mi = _model([0, 0], independent=True)
    gi = lambda s: mujoco.mj_name2id(mi, mujoco.mjtObj.mjOBJ_GEOM, s)  # noqa: E731
    a, b = gi("r0/rfoot"), gi("r1/lfoot")
    assert not ((mi.geom_contype[a] & mi.geom_conaffinity[b]) or (mi.geom_contype[b] & mi.geom_conaffinity[a]))


def test_speed_clamp_incl_type2_ankles():
    w = World([0, 2], seed=0, vision=False)
    w.set_joint_speeds(np.full((2, len(w.layout.joint_names)), 100.0))
    c = w.joint_speed_commands()
    jn = w.layout.joint_names
    assert c[0, jn.index("rlj5")] == pytest.approx(math.pi * 351.77 / 180)
    assert c[1, jn.index("rlj5")] == pytest.approx(8.80667)
    assert c[1, jn.index("llj6")] == pytest.approx(3.47234)
    assert c[1, jn.index("rlj4")] == pytest.approx(6.1395, abs=1e-4)


def test_standing_force_zero_pose():
    w = World([0], seed=0, vision=False)
    w.set_joint_speed(0, "he1", 0.01)
    for _ in range(40):
        w.step()
    p = w.perceive()
    assert p.force_contact[0].all()
    total = p.force_f_n[0, :, 2].sum()
    assert total == pytest.approx(45.2, abs=0.3)
    assert np.allclose(p.force_c_m[0, :, 2], -0.01, atol=0.006)
    assert np.allclose(p.acc_mps2[0], (0, 0, 9.81), atol=0.05)


def test_torque_limit_holds_10nm():
    """A robot lifted into the air: a knee command far above max speed saturates but moves at <= max speed."""
    w = World([0], seed=0, vision=False)
    w.place(0, 0.0, 0.0, 2.0, -90.0)
    jn = w.layout.joint_names
    cmd = np.zeros((1, len(jn)))
    cmd[0, jn.index("rlj4")] = -50.0
    cmd[0, jn.index("hj1")] = 0.01
    w.set_joint_speeds(cmd)
    w.step()
    q0 = w.joint_deg()[0, jn.index("rlj4")]
    w.step()
    dq = w.joint_deg()[0, jn.index("rlj4")] - q0
    assert dq == pytest.approx(-math.degrees(6.1395 * 0.02), abs=0.3)


def test_accelerometer_lag_during_repeated_moves():
    """Moving the robot every other cycle in the air alternates ACC z between ~0 and ~19.6 (real §10)."""
    w = World([0], seed=0, vision=False)
    w.set_joint_speed(0, "he1", 0.01)
    w.step()
    accs = []
    for k in range(6):
        if k % 2 == 0:
            w.place(0, -14.0, 0.0, 0.4, -90.0)
        w.step()
        accs.append(w.perceive().acc_mps2[0, 2])
    # first after the move: lagged standing reading ~9.81 (velocity 0 both times)
    assert accs[1] == pytest.approx(0.0, abs=0.1)
    assert accs[2] == pytest.approx(19.62, abs=0.1)
    assert accs[3] == pytest.approx(0.0, abs=0.1)
    assert accs[4] == pytest.approx(19.62, abs=0.1)


def test_frozen_robot_hangs_in_air_and_wakes():
    w = World([0], seed=0, vision=False)
    for _ in range(20):  # all commands 0, at rest -> auto-disabled
        w.step()
    assert w.frozen[0]
    w.place(0, -5.0, 0.0, 0.4, -90.0)
    for _ in range(10):
        w.step()
    p = w.perceive()
    assert w.frozen[0]
    assert w.torso_pos_m()[0, 2] == pytest.approx(0.4)
    assert not p.force_contact[0].any()
    assert np.allclose(p.acc_mps2[0], (0, 0, 9.81))
    w.set_joint_speed(0, "he1", 0.01)
    for _ in range(10):
        w.step()
    assert not w.frozen[0]
    assert w.torso_pos_m()[0, 2] < 0.395
    assert w.perceive().force_contact[0].all()


def test_placement_heading():
    w = World([0], seed=0, vision=False)
    w.set_joint_speed(0, "he1", 0.01)
    w.place(0, -3.0, 2.0, 0.4, -90.0)
    assert w.facing_deg()[0] == pytest.approx(0.0, abs=1e-6)
    w.place_facing(0, -3.0, 2.0, 0.4, 35.0)
    assert w.facing_deg()[0] == pytest.approx(35.0, abs=1e-6)
    assert np.allclose(w.torso_pos_m()[0], (-3.0, 2.0, 0.4))


def _run(seed):
    w = World([0, 4], seed=seed)
    jn = w.layout.joint_names
    out = []
    for t in range(12):
        c = np.zeros((2, len(jn)))
        c[:, jn.index("rlj3")] = np.sin(t / 3.0)
        c[:, jn.index("hj1")] = 0.5
        w.set_joint_speeds(c)
        w.step()
        p = w.perceive()
        out.append(np.concatenate([p.joint_deg.ravel(), p.acc_mps2.ravel(), p.force_f_n.ravel(), p.landmark_pol.ravel()]))
    return np.array(out), w


def test_determinism_and_vision_cycle():
    a, w = _run(3)
    b, _ = _run(3)
    assert np.array_equal(a, b)
    p = w.perceive()
    assert p.joint_deg.shape == (2, 24) and p.force_f_n.shape == (2, 4, 3)
    # vision every third cycle
    seen = []
    for _ in range(6):
        w.step()
        seen.append(bool(w.perceive().vision[0]))
    assert sum(seen) == 2


def test_wild_commands_stay_finite():
    """Random +-10 rad/s commands on every joint (as an untrained policy sends): no blow-up.

    Regression for the saturated-motor handling (a switched-off motor whose limit torque
    would overshoot its target speed is switched back on)."""
    types = [0, 1, 2, 3, 4, 4]
    w = World(types, seed=0, vision=False)
    rng = np.random.default_rng(1)
    jl = len(w.layout.joint_names)
    vmax = 0.0
    for t in range(300):
        if t % 10 == 0:
            cmd = rng.uniform(-10.0, 10.0, (len(types), jl))
        w.set_joint_speeds(cmd)
        w.step()
        vmax = max(vmax, float(np.abs(w.data.qvel).max()))
    assert np.isfinite(w.data.qpos).all()
    assert vmax < 1000.0
    assert not any(w.data.warning[i].number for i in range(len(w.data.warning)))


def test_motor_holds_joint_under_load():
    """Zero command while standing: the loaded motors do not creep (ODE's motor CFM is 1e-8)."""
    w = World([0], seed=0, vision=False)
    w.set_joint_speed(0, "he1", 0.01)
    for _ in range(20):
        w.step()
    w.set_joint_speed(0, "he1", 0.0)
    w.set_joint_speed(0, "raj1", 1e-9)  # keep it awake
    q0 = w.joint_deg()[0].copy()
    for _ in range(100):
        w.step()
    jn = w.layout.joint_names
    legs = [jn.index(j) for j in jn if "lj" in j]
    assert np.abs(w.joint_deg()[0, legs] - q0[legs]).max() < 0.02


def test_drag_and_pair_friction_sync():
    w = World([0, 0], seed=0, vision=False)
    m = w.model
    assert m.npair > 0 and m.dof_damping.max() == 0.0  # drag is applied as xfrc_applied
    w.place(0, 0.0, 0.0, 2.0, -90.0)
    w.set_joint_speed(0, "he1", 0.01)
    w.step()
    w.step()
    f = w.data.xfrc_applied[w._torso_b[0]]
    # falling: drag points up; from the velocity at the start of the previous cycle's last substep
    h = w.config.timestep_s
    assert f[2] == pytest.approx(0.01 * 9.81 * (0.02 - h), rel=1e-3)
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "r1/rfoot")
    m.geom_friction[g, 0] = 0.3
    w.step()
    k = int(np.nonzero(w._pair_g == g)[0][0])
    assert m.pair_friction[k, 0] == pytest.approx(max(0.3, m.geom_friction[w._floor_g, 0]))


def test_parallel_world_matches_world():
    from simulator.world import ParallelWorld

    types = [0, 0, 0, 0]
    w = World(types[:2], seed=0)
    jn = w.layout.joint_names
    with ParallelWorld(types, workers=2, seed=0) as pw:
        for t in range(4):
            cmd = np.zeros((4, len(jn)))
            cmd[:, jn.index("rlj3")] = np.sin(t)
            b = pw.cycle(cmd)
            w.set_joint_speeds(cmd[:2])
            w.step()
            p = w.perceive()
        assert np.array_equal(b.joint_deg[:2], p.joint_deg)
        assert np.array_equal(b.force_f_n[:2], p.force_f_n)
        assert b.joint_deg.shape == (4, len(jn))
        # placement routed to the second worker, keyword arguments included
        pw.place_facing(3, x=-2.0, y=1.5, z=0.4, facing_deg=30.0, keep_joints=False)
        torso = pw.gather("torso_pos_m")
        assert torso[3] == pytest.approx([-2.0, 1.5, 0.4])
        assert torso[2] != pytest.approx([-2.0, 1.5, 0.4])


def test_fallen_robots_under_policy_like_commands_stay_finite_and_local():
    """Robots lying on the floor with random policy targets (k = 7 P-control) must not blow
    up the field: a runaway robot is restored locally (``diverged``), never NaN, and the
    others are not teleported by a MuJoCo reset."""
    from agent.action import TargetHold
    from agent.robot import nao

    n = 16
    w = World([0] * n, independent=True, seed=5)
    robot = nao(0)
    for i in range(n):
        w.place(i, -10.0 + i, 0.0, 0.4, -90.0)
    hold = TargetHold(robot, n)
    rng = np.random.default_rng(0)
    x_start = w.torso_pos_m()[:, 0].copy()
    for c in range(400):
        p = w.perceive()
        due = hold.due(p.vision)
        if due.any():
            hold.set_action(rng.uniform(-1, 1, (n, len(robot.body_joint_names))), due)
        w.set_joint_speeds(hold.command(p.joint_deg))
        w.step()
        assert np.isfinite(w.data.qpos).all() and np.isfinite(w.data.qvel).all(), f"non-finite state at cycle {c}"
    # nobody was teleported back to the model's origin by a global reset
    assert np.all(np.abs(w.torso_pos_m()[:, 0] - x_start) < 3.0)
    assert (w.torso_pos_m()[:, 2] < 0.3).mean() > 0.5  # they really did fall and lie there


def test_a_runaway_robot_is_restored_locally():
    """A robot whose state runs away (here: an injected 1e5 rad/s on an arm joint) is put
    back to its previous pose at rest; the other robots keep simulating normally."""
    w = World([0, 0], independent=True, seed=1)
    for i in range(2):
        w.place(i, -10.0 + 2 * i, 0.0, 0.4, -90.0)
    speeds = np.zeros((2, len(w.layout.joint_names)))
    speeds[:, 0] = 0.01
    w.set_joint_speeds(speeds)
    for _ in range(20):
        w.step()
    before = w.torso_pos_m().copy()
    w.data.qvel[w._jv[0, w.layout.joint_names.index("raj1")]] = 1e5
    w.step()
    assert w.diverged.tolist() == [1, 0]
    assert np.isfinite(w.data.qpos).all()
    assert np.allclose(w.torso_pos_m()[0], before[0], atol=1e-6)
    assert np.linalg.norm(w.torso_pos_m()[1] - before[1]) < 0.01  # the other one just went on standing


def test_physics_does_not_depend_on_who_reads_body_poses():
    """Reading poses (perception, monitor, trainer) between steps must not change the motion."""
    rng = np.random.default_rng(4)
    cmds = rng.uniform(-6, 6, (120, 2, 22))
    out = []
    for read in (False, True):
        w = World([0, 0], seed=0)
        for k, c in enumerate(cmds):
            w.set_joint_speeds(c)
            w.step()
            if read and k % 2:
                w.body_poses(0)
                w.com_pos_m()
        out.append(w.data.qpos.copy())
    np.testing.assert_array_equal(out[0], out[1])


def test_clear_solver_state_touches_only_that_robot():
    """``clear_solver_state(i)`` zeroes robot i's warm start, qacc, qfrc_applied (its dofs) and
    xfrc_applied (its bodies); ``clear_ball_solver_state`` the ball's warm start and qacc."""
    w = World([0, 0], independent=True, seed=0)
    d = w.data
    for name in ("qacc_warmstart", "qacc", "qfrc_applied", "xfrc_applied"):
        getattr(d, name)[:] = np.nan
    w.clear_solver_state(1)
    a, b = w.qvel_range(1)
    _, bodies = w._robot_body_ids(1)
    for name in ("qacc_warmstart", "qacc", "qfrc_applied"):
        arr = getattr(d, name)
        assert (arr[a:b] == 0.0).all() and np.isnan(np.delete(arr, np.arange(a, b))).all()
    assert (d.xfrc_applied[bodies] == 0.0).all() and np.isnan(np.delete(d.xfrc_applied, bodies, axis=0)).all()
    a, b = w.ball_qvel_range()
    w.clear_ball_solver_state()
    assert (d.qacc_warmstart[a:b] == 0.0).all() and (d.qacc[a:b] == 0.0).all()
    assert np.isnan(d.qfrc_applied[a:b]).all()  # applied forces of the ball are left alone
