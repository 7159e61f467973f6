"""Perception codec against the real server's recordings and hand-written fixtures."""

from __future__ import annotations

import logging
import math

import pytest

from agent.perception import PLAY_MODES, ForceReading, GameState, Hear, Perception, SeenPlayer, Vision
from agent.protocol import ProtocolError, encode_perception, parse_perception
from agent.protocol.perception_codec import parse_perception_tree
from agent.protocol.perception_fast import parse_canonical
from agent.robot import nao

from _protocol_data import load_trace, trace_files

TRACE_NAMES = [f.name for f in trace_files()]
if not TRACE_NAMES:
    pytestmark = pytest.mark.skip("no traces in shared/traces")


# --------------------------------------------------------------------------- real traces
@pytest.mark.parametrize("name", TRACE_NAMES)
def test_every_trace_message_round_trips(name: str, caplog: pytest.LogCaptureFixture) -> None:
    meta, records = load_trace(name)
    robot = nao(meta["robot_type"])
    caplog.set_level(logging.WARNING, logger="agent.protocol")
    for rec in records:
        text = rec["recv"]
        p = parse_perception(text)
        assert p.unknown == []
        assert encode_perception(p, robot) == text, f"cycle {rec['i']}"
    assert not caplog.records, "a real message produced a warning"


@pytest.mark.parametrize("name", TRACE_NAMES)
def test_fast_path_takes_every_trace_message_and_agrees_with_tree(name: str) -> None:
    for rec in load_trace(name)[1][::7]:
        fast = parse_canonical(rec["recv"])
        assert fast is not None
        assert repr(fast) == repr(parse_perception_tree(rec["recv"]))


@pytest.mark.parametrize("name", TRACE_NAMES)
def test_joint_counts_and_frp(name: str) -> None:
    meta, records = load_trace(name)
    robot = nao(meta["robot_type"])
    n_frp = 0
    for rec in records:
        p = parse_perception(rec["recv"])
        assert len(p.joints_deg) == (24 if meta["robot_type"] == 4 else 22)
        assert tuple(p.joints_deg) == robot.joint_names
        assert set(p.forces) <= set(robot.force_sensors)
        assert (f"(FRP (n rf)" in rec["recv"]) == ("rf" in p.forces)
        n_frp += len(p.forces)
        assert p.gyro_dps is not None and p.acc_mps2 is not None and p.game_state is not None
        assert p.game_state.play_mode == "BeforeKickOff"
        if p.vision is not None:
            assert (p.vision.mypos_m is not None) == bool(meta["vision_cheats"])
    assert n_frp > 0


def test_type4_toe_sensors_present() -> None:
    _, records = load_trace("nao4_march_s1.jsonl")
    seen = set()
    for rec in records:
        seen |= set(parse_perception(rec["recv"]).forces)
    assert {"rf1", "lf1"} & seen


def test_known_vision_message_content() -> None:
    _, records = load_trace("nao0_march_s1.jsonl")
    text = records[1]["recv"]
    p = parse_perception(text)
    assert p.time_s == pytest.approx(8125.32)
    v = p.vision
    assert v is not None and not v.players_first
    assert list(v.objects) == ["G2R", "G1R", "F1R", "F2R", "B"]
    assert v.objects["G2R"] == (29.72, -10.77, 0.27)
    assert v.ball == (14.85, -17.19, -1.76)
    assert v.players == [SeenPlayer("Rec", 1, {"rlowerarm": (0.18, -33.86, -21.41), "llowerarm": (0.19, 34.63, -21.23)})]
    assert v.mypos_m == (-14.20, 4.40, 0.54)
    assert v.myorien_deg == 0.0 and math.copysign(1.0, v.myorien_deg) < 0  # "-0.00"
    assert v.ballpos_m == (0.0, 0.0, 0.04)
    assert len(v.lines) == 19
    assert v.lines[0] == ((20.24, -45.47, -1.47), (15.28, 21.50, -1.89))
    assert p.forces["rf"] == ForceReading((0.0, -0.01, -0.01), (-0.0, 0.0, 22.59))


def test_no_cheats_in_official_trace() -> None:
    _, records = load_trace("nao0_march_realtime_official.jsonl")
    visions = [parse_perception(r["recv"]).vision for r in records]
    visions = [v for v in visions if v is not None]
    assert visions and all(v.mypos_m is None and v.myorien_deg is None and v.ballpos_m is None for v in visions)


def test_cheats_present_and_without_cheats() -> None:
    _, records = load_trace("nao0_settle_s1.jsonl")
    p = next(q for q in map(parse_perception, (r["recv"] for r in records)) if q.vision is not None)
    assert p.vision.mypos_m is not None and p.vision.myorien_deg is not None and p.vision.ballpos_m is not None
    clean = p.without_cheats()
    assert clean.vision.mypos_m is None and clean.vision.ballpos_m is None
    assert "mypos" not in encode_perception(clean, nao(0))


def test_encode_from_scratch_matches_real_message() -> None:
    """A Perception built field by field (dicts in another order) gives the server's text."""
    _, records = load_trace("nao4_march_s1.jsonl")
    robot = nao(4)
    rec = next(r for r in records if "(See" in r["recv"] and "(FRP (n rf1)" in r["recv"])
    src = parse_perception(rec["recv"])
    v = src.vision
    fresh = Perception(
        time_s=src.time_s,
        game_state=GameState(src.game_state.score_left, src.game_state.score_right, src.game_state.game_time_s, src.game_state.play_mode),
        gyro_dps=src.gyro_dps,
        acc_mps2=src.acc_mps2,
        joints_deg=dict(reversed(list(src.joints_deg.items()))),
        forces=dict(reversed(list(src.forces.items()))),
        vision=Vision(objects=dict(v.objects), players=list(v.players), lines=list(v.lines),
                      mypos_m=v.mypos_m, myorien_deg=v.myorien_deg, ballpos_m=v.ballpos_m),
    )
    assert encode_perception(fresh, robot) == rec["recv"]


def test_encode_rejects_joint_of_another_robot() -> None:
    p = Perception(time_s=1.0, joints_deg={"rlj7": 0.0})
    with pytest.raises(ValueError):
        encode_perception(p, nao(0))


# --------------------------------------------------------------------------- fixtures
def _msg(*middle: str, see: str = "") -> str:
    """A minimal type-0 message around the given predicates (inserted after GS)."""
    joints = "".join(f"(HJ (n {n}) (ax 0.00))" for n in nao(0).joint_names)
    head, body = joints[: joints.index("(HJ (n raj1)")], joints[joints.index("(HJ (n raj1)") :]
    return (
        "(time (now 10.02))(GS (sl 0) (sr 0) (t 0.00) (pm BeforeKickOff))" + "".join(middle)
        + "(GYR (n torso) (rt 0.00 0.00 0.00))(ACC (n torso) (a 0.00 0.00 9.81))" + head + see + body
    )


def _round_trip(text: str) -> Perception:
    p = parse_perception(text)
    assert encode_perception(p, nao(0)) == text
    assert repr(parse_perception_tree(text)) == repr(p)  # repr: nan-safe, -0.0 != 0.0
    return p


def test_hear_self_and_direction() -> None:
    p = _round_trip(_msg("(hear Rec 12.30 self hello)", "(hear Opp 12.32 -162.45 go4)"))
    assert p.hear == [Hear("Rec", 12.30, None, "hello"), Hear("Opp", 12.32, -162.45, "go4")]


def test_hear_message_that_looks_like_a_number_stays_text() -> None:
    p = _round_trip(_msg("(hear Rec 1.00 -5.00 007)"))
    assert p.hear[0].message == "007"


def test_nan_values_round_trip() -> None:
    text = _msg().replace("(rt 0.00 0.00 0.00)", "(rt nan -nan 0.00)").replace("(HJ (n hj1) (ax 0.00))", "(HJ (n hj1) (ax nan))")
    p = _round_trip(text)
    assert math.isnan(p.gyro_dps[0]) and math.isnan(p.gyro_dps[1]) and math.isnan(p.joints_deg["hj1"])


def test_init_gs_with_unum_and_team() -> None:
    text = _msg().replace("(GS (sl 0)", "(GS (unum 1) (team left) (sl 0)")
    gs = _round_trip(text).game_state
    assert (gs.unum, gs.team, gs.layout) == (1, "left", None)


def test_gs_subset_keeps_its_layout() -> None:
    text = _msg().replace("(GS (sl 0) (sr 0) (t 0.00) (pm BeforeKickOff))", "(GS (t 12.50) (pm PlayOn))")
    gs = _round_trip(text).game_state
    assert gs.layout == ("t", "pm") and gs.game_time_s == 12.5 and gs.play_mode == "PlayOn"


@pytest.mark.parametrize("mode", PLAY_MODES)
def test_every_play_mode(mode: str) -> None:
    text = _msg().replace("(pm BeforeKickOff)", f"(pm {mode})").replace("(sl 0) (sr 0)", "(sl 2) (sr 3)")
    gs = _round_trip(text).game_state
    assert (gs.play_mode, gs.score_left, gs.score_right) == (mode, 2, 3)


def test_right_team_view() -> None:
    """Right team at (14, 0) facing -x: absolute landmark names, G1L to its right."""
    see = (
        "(See (G1L (pol 29.03 -2.05 1.10)) (G2L (pol 29.03 2.05 1.10)) (F1L (pol 30.64 -19.13 -0.29))"
        " (F2L (pol 30.64 19.13 -0.29)) (B (pol 14.01 0.12 -1.84))"
        " (P (team Opp) (id 3) (head (pol 5.01 10.00 1.00)) (rfoot (pol 5.10 9.80 -5.00)))"
        " (mypos -14.00 0.00 0.54) (myorien 0.00) (ballpos 0.00 0.00 0.04)"
        " (L (pol 29.20 -19.00 -0.30) (pol 29.10 19.00 -0.30)))"
    )
    text = _msg(see=see).replace("(GS (sl 0)", "(GS (unum 2) (team right) (sl 0)")
    p = _round_trip(text)
    assert p.game_state.team == "right"
    assert list(p.vision.objects) == ["G1L", "G2L", "F1L", "F2L", "B"]
    assert p.vision.objects["G1L"][1] < 0 < p.vision.objects["G2L"][1]
    assert p.vision.players[0].team == "Opp" and p.vision.players[0].unum == 3


def test_players_before_and_between_landmarks() -> None:
    pl1 = " (P (team A) (id 1) (head (pol 1.00 2.00 3.00)))"
    pl2 = " (P (team B) (id 2) (lfoot (pol 4.00 5.00 6.00)))"
    lm = " (G1R (pol 9.00 1.00 0.50)) (B (pol 2.00 0.00 -10.00))"
    p = _round_trip(_msg(see=f"(See{pl1}{pl2}{lm})"))
    assert p.vision.players_first and p.vision.objects_position is None
    p = _round_trip(_msg(see=f"(See{pl1}{lm}{pl2})"))
    assert p.vision.players_first and p.vision.objects_position == 1
    p = _round_trip(_msg(see=f"(See{lm}{pl1}{pl2})"))
    assert not p.vision.players_first


def test_empty_see_and_see_with_only_lines() -> None:
    assert _round_trip(_msg(see="(See)")).vision == Vision()
    p = _round_trip(_msg(see="(See (L (pol 1.00 2.00 3.00) (pol 4.00 5.00 6.00)))"))
    assert p.vision.lines == [((1.0, 2.0, 3.0), (4.0, 5.0, 6.0))]


def test_perception_from_scratch_default_layout() -> None:
    robot = nao(4)
    p = Perception(
        time_s=1.5,
        game_state=GameState(0, 1, 2.25, "PlayOn", unum=3, team="left"),
        hear=[Hear("T", 2.2, None, "x")],
        gyro_dps=(0.0, -0.001, 1.0), acc_mps2=(0.0, 0.0, 9.81),
        joints_deg={n: 1.0 for n in robot.joint_names},
        forces={s: ForceReading((0.0, 0.01, -0.01), (0.0, 0.0, 20.0)) for s in robot.force_sensors},
        vision=Vision(objects={"B": (1.0, 2.0, 3.0)}, players=[SeenPlayer("T", 2, {"head": (1.0, 1.0, 1.0)})]),
    )
    text = encode_perception(p, robot)
    assert text.startswith("(time (now 1.50))(GS (unum 3) (team left) (sl 0) (sr 1) (t 2.25) (pm PlayOn))(hear T 2.20 self x)(GYR (n torso) (rt 0.00 -0.00 1.00))")
    assert "(HJ (n hj2) (ax 1.00))(See (B (pol 1.00 2.00 3.00)) (P (team T) (id 2) (head (pol 1.00 1.00 1.00))))(HJ (n raj1)" in text
    assert "(HJ (n rlj5) (ax 1.00))(FRP (n rf) (c 0.00 0.01 -0.01) (f 0.00 0.00 20.00))(HJ (n rlj6) (ax 1.00))(FRP (n rf1)" in text
    assert text.endswith("(HJ (n llj6) (ax 1.00))(FRP (n lf1) (c 0.00 0.01 -0.01) (f 0.00 0.00 20.00))(HJ (n llj7) (ax 1.00))")
    q = parse_perception(text)
    assert encode_perception(q, robot) == text


# --------------------------------------------------------------------------- bad input
def test_unknown_predicate_is_kept_aside() -> None:
    base = _msg()
    text = base.replace("(GYR", "(foo 1 (bar 2))(GYR")
    p = parse_perception(text)
    assert p.unknown == ["(foo 1 (bar 2))"]
    assert encode_perception(p, nao(0)) == base


def test_garbage_inside_predicate_is_dropped_with_warning(caplog: pytest.LogCaptureFixture) -> None:
    text = _msg().replace("(HJ (n hj1) (ax 0.00))", "(HJ (n hj1) (ax abc))")
    with caplog.at_level(logging.WARNING, logger="agent.protocol"):
        p = parse_perception(text)
    assert "hj1" not in p.joints_deg and len(p.joints_deg) == 21
    assert any("HJ" in r.getMessage() for r in caplog.records)


def test_garbage_inside_see_drops_only_that_element(caplog: pytest.LogCaptureFixture) -> None:
    see = "(See (B (pol 1.00 2.00 3.00)) (L (pol 1.00 x 3.00) (pol 4.00 5.00 6.00)) (L (pol 1.00 2.00 3.00) (pol 4.00 5.00 6.00)))"
    with caplog.at_level(logging.WARNING, logger="agent.protocol"):
        p = parse_perception(_msg(see=see))
    assert p.vision.ball == (1.0, 2.0, 3.0) and len(p.vision.lines) == 1
    assert caplog.records


@pytest.mark.parametrize("text", ["", "   ", "(time (now 1.00)", "(time (now 1.00)))", "(GS (t 1.00) (pm PlayOn))", "(time (now x))", "((("])
def test_fatal_input_raises_protocol_error(text: str) -> None:
    with pytest.raises(ProtocolError):
        parse_perception(text)


def test_truncated_real_message_raises() -> None:
    _, records = load_trace("nao0_arms_s1.jsonl")
    text = records[1]["recv"]
    with pytest.raises(ProtocolError, match="truncated"):
        parse_perception(text[: len(text) // 2])
    assert issubclass(ProtocolError, ValueError)
