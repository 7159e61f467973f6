"""World model on real-server traces (fast: a few traces, N=1 and a small batch)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from agent.inspect_trace import default_parser, inspect_trace, read_trace, teleport_cycles
from agent.paths import traces_dir
from agent.perception import PerceptionBatch
from agent.robot import get_robot
from agent.worldmodel import AIM_HOLD_WITHIN_M, WorldModel, WorldState, aim_at_point, reset_counter, with_target

TRACES = traces_dir()
pytestmark = pytest.mark.skipif(not TRACES.exists(), reason="shared traces not available")


def _perceptions(name: str):
    meta, records = read_trace(TRACES / name)
    parse = default_parser()
    return meta, [parse(r["recv"]) for r in records]


def _run(robot, perceptions, n: int = 1):
    wm = WorldModel(robot)
    st = wm.initial_state(n)
    states = []
    for p in perceptions:
        b = PerceptionBatch.from_perceptions([p] * n, robot)
        st = wm.update(st, b)
        states.append(st)
    return states


def test_batch_has_no_cheat_fields():
    names = {f.name for f in dataclasses.fields(PerceptionBatch)}
    assert not names & {"mypos", "mypos_m", "myorien", "myorien_deg", "ballpos", "ballpos_m"}


def test_identical_without_cheats():
    meta, percs = _perceptions("nao0_turns.jsonl")
    robot = get_robot(meta["robot_type"])
    assert any(p.vision is not None and p.vision.myorien_deg is not None for p in percs)
    a = _run(robot, percs)
    b = _run(robot, [p.without_cheats() for p in percs])
    for sa, sb in zip(a, b):
        for f in dataclasses.fields(sa):
            np.testing.assert_array_equal(getattr(sa, f.name), getattr(sb, f.name))


def test_heading_small_on_standing_trace():
    r = inspect_trace(TRACES / "nao0_crouch_s1.jsonl")
    assert r["parse_errors"] == 0 and r["messages"] == 251 and r["vision_messages"] == 84
    assert r["yaw_mae_deg"] < 0.2 and r["yaw_p95_deg"] < 0.5
    assert r["z_mae_m"] < 0.01 and r["pos_mae_m"] < 0.1


def test_teleports_detected_on_turns():
    meta, _ = _perceptions("nao0_turns.jsonl")
    r = inspect_trace(TRACES / "nao0_turns.jsonl")
    detected = r["teleports_detected"]
    for tc in teleport_cycles(meta):
        assert any(tc <= d <= tc + 6 for d in detected), (tc, detected)
    # every detection is the placement, a trainer move, or the BeforeKickOff clearing right after it
    for d in detected:
        assert d < 10 or any(tc <= d <= tc + 15 for tc in teleport_cycles(meta)), d
    assert r["yaw_mae_deg"] < 0.5


def test_batched_equals_single_and_clock_jitter():
    meta, percs = _perceptions("nao4_random_s2.jsonl")  # its clock prints 0.01 steps
    robot = get_robot(meta["robot_type"])
    percs = percs[:120]
    single = _run(robot, percs, 1)
    triple = _run(robot, percs, 3)
    for s1, s3 in zip(single, triple):
        np.testing.assert_allclose(s3.heading_deg, np.repeat(s1.heading_deg, 3), atol=1e-9)
        np.testing.assert_allclose(s3.z_m, np.repeat(s1.z_m, 3), atol=1e-12)
    assert all(np.all(s.dt_s == 0.02) for s in single)
    assert single[-1].step_count[0] == len(percs) - 1


def test_counter_target_and_derivatives():
    meta, percs = _perceptions("nao0_march_s1.jsonl")
    robot = get_robot(meta["robot_type"])
    states = _run(robot, percs[:90])
    n_vis = sum(p.vision is not None for p in percs[:90])
    assert states[-1].counter[0] == n_vis
    st = reset_counter(states[-1])
    assert st.counter[0] == 0
    st = with_target(st, 90.0)
    assert st.target_heading_deg[0] == 90.0
    prev, cur = states[-2], states[-1]
    np.testing.assert_allclose(cur.d_joint_dps, (cur.joint_deg - prev.joint_deg) / 0.02)
    np.testing.assert_allclose(cur.d_gyro_dps2, (cur.gyro_dps - prev.gyro_dps) / 0.02)


def test_aim_at_a_point_is_held_near_it_and_while_stopping():
    """The direction to the target is re-aimed far from it, held within AIM_HOLD_WITHIN_M (where a
    0.2 m lateral offset turned it by 11 deg at 1 m and the stop fell in 1 of 4 target demos) and
    wherever ``hold`` is set (a stop keeps the aim of its hand-over)."""
    target = np.array([-4.0, 0.5])
    st = WorldState.zeros(3, 20, 2)
    st.pos_xy_m[:] = [[-10.0, 0.0], [-10.0, 0.0], [-10.0, 0.0]]
    st = aim_at_point(st, target)
    np.testing.assert_allclose(st.target_heading_deg, np.degrees(np.arctan2(0.5, 6.0)))
    aimed = st.target_heading_deg.copy()
    # robot 0 closes in (and drifts sideways), robot 1 stays far but holds, robot 2 moves far off
    st.pos_xy_m[:] = [[-4.0 - AIM_HOLD_WITHIN_M + 0.2, 0.3], [-9.0, 1.0], [-9.0, 3.0]]
    st = aim_at_point(st, target, hold=np.array([False, True, False]))
    np.testing.assert_allclose(st.target_heading_deg[:2], aimed[:2])
    np.testing.assert_allclose(st.target_heading_deg[2], np.degrees(np.arctan2(-2.5, 5.0)))


def test_heading_reference_uses_hj1_of_the_vision_cycle():
    # the head yaws +-45 deg at 0.4 Hz: myorien - hj1 must use the hj1 of the same message as
    # myorien (both carried forward); the current cycle's hj1 would give ~1.4 deg MAE here
    r = inspect_trace(TRACES / "nao0_look_h120.jsonl")
    assert r["yaw_mae_deg"] < 0.2 and r["yaw_p95_deg"] < 0.3


def _gyro_prediction_errors(name: str) -> np.ndarray:
    """|heading error at vision cycle v+3| - |error at v| when the estimate of cycle v is carried
    three cycles with the gyro alone (cycle v+3's vision fix left out), spinning cycles only."""
    meta, percs = _perceptions(name)
    robot = get_robot(meta["robot_type"])
    wm, hj1 = WorldModel(robot), robot.joint_index("hj1")
    st, out, prev = wm.initial_state(1), [], None
    for k, p in enumerate(percs):
        b = PerceptionBatch.from_perceptions([p.without_cheats()], robot)
        pred = wm.update(st, dataclasses.replace(b, vision=np.zeros(1, bool)))
        st = wm.update(st, b)
        v = p.vision
        if v is None or v.myorien_deg is None:
            continue
        gt = float(v.myorien_deg - b.joint_deg[0, hj1])
        if prev is not None and k == prev[0] + 3 and k > 50 and v.mypos_m[2] > 0.35 and abs(pred.heading_rate_dps[0]) > 30:
            out.append(abs((pred.heading_deg[0] - gt + 180) % 360 - 180) - abs(prev[1]))
        prev = (k, (st.heading_deg[0] - gt + 180) % 360 - 180)
    return np.array(out)


def test_gyro_carry_matches_the_next_vision_truth_while_spinning():
    # 160-270 deg/s turns: three gyro cycles carry the heading to within a fraction of a degree
    # of the next vision truth (gyro: torso frame, deg/s, same cycle as HJ/See, 3-D integration)
    e = _gyro_prediction_errors("nao4_random_s2.jsonl")
    assert e.size >= 5 and np.abs(e).max() < 0.3


def test_carried_forward_reference_floor_and_gyro_aided_score():
    r = inspect_trace(TRACES / "nao4_random_s2.jsonl")
    # the truth itself moves > 2 deg p95 between vision cycles: the floor of an exact estimator
    assert r["yaw_ref_floor_p95_deg"] > 2.0
    # against the gyro-aided truth the estimate meets the targets on every scored cycle
    assert r["yaw_gyroref_mae_deg"] < 1.0 and r["yaw_gyroref_p95_deg"] < 2.0
    still = inspect_trace(TRACES / "nao0_crouch_s1.jsonl")
    assert still["yaw_ref_floor_p95_deg"] < 0.01
    assert abs(still["yaw_gyroref_mae_deg"] - still["yaw_mae_deg"]) < 0.01


def test_inspect_refuses_a_file_that_is_not_a_trace(tmp_path, capsys):
    from agent.cli import main

    bad = tmp_path / "notes.jsonl"
    bad.write_text('{"trace": "x"}\n{"i": 0, "send": "(syn)"}\n')
    assert main(["inspect", str(bad), "--json"]) == 2
    assert f"{bad}:2: not a trace record (no 'recv' message)" in capsys.readouterr().err
    model = Path(__file__).resolve().parents[1] / "models" / "sprint_type0.onnx"  # a binary file given by mistake
    assert main(["inspect", str(model)]) == 2
    assert f"{model}: not a text file, not a trace" in capsys.readouterr().err
