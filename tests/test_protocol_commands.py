"""Agent and trainer commands: builders, parsers, and the client traces' send strings."""

from __future__ import annotations

import logging

import pytest

from agent.perception import PLAY_MODES
from agent.protocol import (
    DROP_BALL, KILLSIM, REQ_FULL_STATE, SYN, AgentTrainerCommand, BallCommand, BeamCommand,
    InitCommand, JointCommand, KickOffCommand, PlayModeCommand, ProtocolError, SayCommand,
    SceneCommand, ScoreCommand, SimpleTrainerCommand, SynCommand, TargetCommand, TimeCommand,
    agent_move_command, agent_pos_command, ball_command, ball_pos_command, ball_vel_command,
    beam_command, get_codec, init_command, joint_speed_command, kick_off_command, kill_command,
    parse_agent_commands, parse_trainer_commands, play_mode_command, repos_command, say_command,
    scene_command, score_command, select_command, time_command,
)
from agent.robot import nao

from _protocol_data import load_trace, trace_files


# --------------------------------------------------------------------------- agent
def test_builders_format() -> None:
    assert scene_command(nao(4)) == "(scene rsg/agent/nao/nao_hetero.rsg 4)"
    assert init_command(1, "Rec") == "(init (unum 1) (teamname Rec))"
    assert beam_command(-14.0, 0.5, 90) == "(beam -14 0.5 90)"
    assert say_command("go4") == "(say go4)"
    assert joint_speed_command(["he1", "rle4"], [0.01, -0.12345]) == "(he1 0.0100)(rle4 -0.1235)"
    assert SYN == "(syn)"


def test_agent_round_trip() -> None:
    text = scene_command(nao(4)) + init_command(0, "Rec") + beam_command(-3, 2.25, -45) + say_command("a.b!") \
        + joint_speed_command(["he1"], [0.5]) + SYN
    cmds = parse_agent_commands(text)
    assert cmds == [
        SceneCommand("rsg/agent/nao/nao_hetero.rsg", ("4",)), InitCommand(0, "Rec"), BeamCommand(-3.0, 2.25, -45.0),
        SayCommand("a.b!"), JointCommand("he1", 0.5), SynCommand(),
    ]
    assert cmds[0].robot_type == 4 and SceneCommand("rsg/agent/nao/nao.rsg").robot_type == 0
    assert "".join(c.encode() for c in cmds) == text


@pytest.mark.parametrize("msg", ["", "a b", "a(b", "x)", "é", "x" * 21, "tab\t"])
def test_say_validation(msg: str) -> None:
    with pytest.raises(ValueError):
        say_command(msg)
    assert say_command("x" * 20) == f"(say {'x' * 20})"
    assert not SayCommand(msg).valid


def test_builder_validation() -> None:
    with pytest.raises(ValueError):
        init_command(1, "two words")
    with pytest.raises(ValueError):
        beam_command(float("nan"), 0, 0)
    with pytest.raises(ValueError):
        joint_speed_command(["he1", "he2"], [0.0])
    with pytest.raises(ValueError):
        joint_speed_command(["he1"], [float("inf")])


def test_malformed_agent_commands_are_skipped(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="agent.protocol"):
        cmds = parse_agent_commands("(beam 1 2)(he1 x)(say a b)(init (foo 1))(he2 1.5)(syn)")
    assert cmds == [JointCommand("he2", 1.5), SynCommand()]
    assert len(caplog.records) == 4
    with pytest.raises(ProtocolError):
        parse_agent_commands("(he1 1.0")


@pytest.mark.parametrize("name", [f.name for f in trace_files()])
def test_trace_send_strings_round_trip(name: str) -> None:
    for rec in load_trace(name)[1][:-1]:
        cmds = parse_agent_commands(rec["send"])
        joints = [c for c in cmds if isinstance(c, JointCommand)]
        text = joint_speed_command([c.effector for c in joints], [c.speed_rad_s for c in joints])
        if isinstance(cmds[-1], SynCommand):
            text += SYN
        assert text == rec["send"]


# --------------------------------------------------------------------------- trainer
def test_trainer_builders_round_trip() -> None:
    cases = [
        (agent_pos_command(1, "Left", -14.0, 0.0, 0.4), AgentTrainerCommand(1, "Left", pos_m=(-14.0, 0.0, 0.4))),
        (agent_move_command(2, "right", 3, -4.5, 0.4, -90), AgentTrainerCommand(2, "Right", move=(3.0, -4.5, 0.4, -90.0))),
        (ball_pos_command(0, 0, 0.042), BallCommand(pos_m=(0.0, 0.0, 0.042))),
        (ball_vel_command(1, -2, 0), BallCommand(vel_mps=(1.0, -2.0, 0.0))),
        (ball_command((1, 2, 3), (4, 5, 6)), BallCommand((1.0, 2.0, 3.0), (4.0, 5.0, 6.0))),
        (play_mode_command("PlayOn"), PlayModeCommand("PlayOn")),
        (kick_off_command("Left"), KickOffCommand("Left")),
        (kick_off_command("None"), KickOffCommand("None")),
        (DROP_BALL, SimpleTrainerCommand("dropBall")),
        (kill_command(3, "Right"), TargetCommand("kill", 3, "Right")),
        (kill_command(), TargetCommand("kill")),
        (KILLSIM, SimpleTrainerCommand("killsim")),
        (time_command(12.5), TimeCommand(12.5)),
        (score_command(1, 2), ScoreCommand(1, 2)),
        (select_command(-1), TargetCommand("select", -1)),
        (select_command(), TargetCommand("select")),
        (repos_command(4, "Left"), TargetCommand("repos", 4, "Left")),
        (REQ_FULL_STATE, SimpleTrainerCommand("reqfullstate")),
    ]
    for text, cmd in cases:
        assert parse_trainer_commands(text) == [cmd], text
        assert cmd.encode() == text
    together = "".join(t for t, _ in cases)
    assert parse_trainer_commands(together) == [c for _, c in cases]


def test_trainer_exact_syntax() -> None:
    assert agent_move_command(1, "Left", -14.0, 0.0, 0.4, -90) == "(agent (unum 1) (team Left) (move -14 0 0.4 -90))"
    assert agent_pos_command(1, "Left", 1, 2, 0.4) == "(agent (unum 1) (team Left) (pos 1 2 0.4))"
    assert ball_command((0, 0, 0.042), (1, 0, 0)) == "(ball (pos 0 0 0.042) (vel 1 0 0))"
    assert score_command(0, 3) == "(score (left 0) (right 3))"
    assert kill_command(2, "Right") == "(kill (unum 2) (team Right))"


def test_trace_placement_command_parses() -> None:
    names = [f.name for f in trace_files()]
    if not names:
        pytest.skip("no traces")
    meta = load_trace(names[0])[0]
    text = meta["placement"][meta["placement"].index("(agent") : meta["placement"].index(")) ") + 2]
    (cmd,) = parse_trainer_commands(text)
    assert cmd.unum == 1 and cmd.team == "Left" and cmd.move[2] == 0.4


@pytest.mark.parametrize("mode", PLAY_MODES)
def test_every_play_mode_command(mode: str) -> None:
    assert parse_trainer_commands(play_mode_command(mode)) == [PlayModeCommand(mode)]


def test_trainer_validation(caplog: pytest.LogCaptureFixture) -> None:
    for bad in (lambda: play_mode_command("Kickoff"), lambda: kick_off_command("Both"), lambda: agent_pos_command(1, "Up", 0, 0, 0),
                lambda: score_command(-1, 0), lambda: ball_command()):
        with pytest.raises(ValueError):
            bad()
    with caplog.at_level(logging.WARNING, logger="agent.protocol"):
        assert parse_trainer_commands("(agent (unum 1) (team Up) (pos 0 0 0))(bogus)(kickOff x)(time 5)") == [TimeCommand(5.0)]


def test_codec_interface() -> None:
    codec = get_codec()
    assert codec.name == "rcssserver3d" and codec.syn == SYN
    assert codec.scene_command(nao(0)) == "(scene rsg/agent/nao/nao_hetero.rsg 0)"
    assert codec.parse_agent_commands("(syn)") == [SynCommand()]
    with pytest.raises(ValueError):
        get_codec("nope")
