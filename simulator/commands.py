"""Agent and trainer command text -> the small command records the game executes.

Agent commands (§3.5) become tuples::

    ("syn",) ("scene", robot_type) ("init", unum, team_name) ("beam", x, y, deg)
    ("say", message) ("joint", effector, rad_s)

Trainer commands (§3.10) become dicts with ``kind`` (``agent``, ``ball``, ``playMode``,
``kickOff``, ``dropBall``, ``select``, ``kill``, ``repos``, ``killsim``, ``time``,
``score``, ``reqfullstate``, ``getAck``) and their fields. Parsing is ``agent.protocol``'s;
bad input never raises here: the offending command (or the whole message when it does
not parse) is logged and skipped.
"""

from __future__ import annotations

import logging
import math
import re
from typing import Callable, TypeVar

from agent.protocol import ProtocolError

log = logging.getLogger(__name__)

_T = TypeVar("_T")
_EFFECTOR = re.compile(r"(he|rae|lae|rle|lle)\d")


def _convert(cmd) -> tuple:
    """A parsed ``agent.protocol`` command -> the game's tuple (ValueError: not for the game)."""
    from agent.protocol import (BeamCommand, InitCommand, JointCommand, SayCommand, SceneCommand,
                                         SynCommand)

    if isinstance(cmd, SynCommand):
        return ("syn",)
    if isinstance(cmd, JointCommand):
        if not _EFFECTOR.fullmatch(cmd.effector):
            raise ValueError(f"unknown effector {cmd.effector!r}")
        return ("joint", cmd.effector, float(cmd.speed_rad_s))
    if isinstance(cmd, SceneCommand):
        if cmd.robot_type is None:
            raise ValueError(f"unknown scene {cmd.path!r} {cmd.args!r}")
        return ("scene", int(cmd.robot_type))
    if isinstance(cmd, InitCommand):
        if cmd.team is None:
            raise ValueError("init without teamname")
        return ("init", int(cmd.unum), cmd.team)
    if isinstance(cmd, BeamCommand):
        return ("beam", float(cmd.x_m), float(cmd.y_m), float(cmd.heading_deg))
    if isinstance(cmd, SayCommand):
        return ("say", cmd.message)
    raise ValueError(f"unsupported command {cmd!r}")


def agent_commands(text: str, label: str = "agent") -> list[tuple]:
    """All valid commands in one agent message, in order (``agent.protocol`` parser)."""
    from agent.protocol import parse_agent_commands

    return _parse_and_convert(text, parse_agent_commands, _convert, label, "")


def _parse_and_convert(text: str, parse: Callable[[str], list], convert: Callable[[object], _T],
                       label: str, what: str) -> list[_T]:
    """``convert`` of each command ``parse`` finds in ``text``; failures are logged and skipped."""
    try:
        parsed = parse(text)
    except ProtocolError as e:
        log.warning("%s: unparsable %smessage dropped (%s): %.80r", label, what, e, text)
        return []
    out = []
    for cmd in parsed:
        try:
            out.append(convert(cmd))
        except (ValueError, TypeError) as err:
            log.warning("%s: %scommand ignored (%s)", label, what, err)
    return out


def _finite(v: tuple[float, ...] | None, what: str) -> tuple[float, ...] | None:
    if v is not None and not all(math.isfinite(x) for x in v):
        raise ValueError(f"non-finite {what} {v!r}")
    return v


def _convert_trainer(cmd) -> dict:
    """A parsed ``agent.protocol`` trainer command -> the game's dict."""
    from agent.perception import PLAY_MODES
    from agent.protocol.trainer import (AgentTrainerCommand, BallCommand, KickOffCommand, PlayModeCommand,
                                        ScoreCommand, SimpleTrainerCommand, TargetCommand, TimeCommand)

    if isinstance(cmd, AgentTrainerCommand):
        out: dict = {"kind": "agent", "unum": cmd.unum, "team": cmd.team}
        if cmd.pos_m is not None:
            out["pos"] = _finite(cmd.pos_m, "pos")
        if cmd.move is not None:
            out["move"] = _finite(cmd.move, "move")
        return out
    if isinstance(cmd, BallCommand):
        out = {"kind": "ball"}
        if cmd.pos_m is not None:
            out["pos"] = _finite(cmd.pos_m, "ball pos")
        if cmd.vel_mps is not None:
            out["vel"] = _finite(cmd.vel_mps, "ball vel")
        return out
    if isinstance(cmd, PlayModeCommand):
        if cmd.mode not in PLAY_MODES:
            raise ValueError(f"unknown play mode {cmd.mode!r}")
        return {"kind": "playMode", "mode": cmd.mode}
    if isinstance(cmd, KickOffCommand):
        return {"kind": "kickOff", "team": cmd.team}
    if isinstance(cmd, TimeCommand):
        return {"kind": "time", "time": float(_finite((cmd.game_time_s,), "time")[0])}
    if isinstance(cmd, ScoreCommand):
        if cmd.left is None or cmd.right is None:
            raise ValueError("score needs (left n) (right m)")
        return {"kind": "score", "left": int(cmd.left), "right": int(cmd.right)}
    if isinstance(cmd, TargetCommand):
        return {"kind": cmd.name, "unum": cmd.unum, "team": cmd.team}
    if isinstance(cmd, SimpleTrainerCommand):
        return {"kind": cmd.name}
    raise ValueError(f"unsupported trainer command {cmd!r}")


def trainer_commands(text: str, label: str = "monitor") -> list[dict]:
    """All valid trainer commands in one monitor-port message, in order (``agent.protocol`` parser)."""
    from agent.protocol import parse_trainer_commands

    return _parse_and_convert(text, parse_trainer_commands, _convert_trainer, label, "trainer ")
