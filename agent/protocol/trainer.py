"""Trainer commands on the monitor port (reference §3.10): builders and a parser.

Positions and velocities are world-frame (never team-flipped); team tokens are ``Left``,
``Right`` (and ``None`` for ``kickOff``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Union

from agent.perception import PLAY_MODES
from agent.protocol import sexp
from agent.protocol.atoms import num

log = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]
TEAMS = ("Left", "Right")
KICKOFF_TEAMS = ("Left", "Right", "None")

KILLSIM = "(killsim)"
DROP_BALL = "(dropBall)"
REQ_FULL_STATE = "(reqfullstate)"


def _team(team: str, allowed: tuple[str, ...] = TEAMS) -> str:
    """``Left``/``Right`` (case-insensitive input), else ValueError."""
    t = team.capitalize() if isinstance(team, str) else team
    if t not in allowed:
        raise ValueError(f"team must be one of {allowed}, got {team!r}")
    return t


def _v(values: tuple[float, ...]) -> str:
    return " ".join(num(x) for x in values)


def _who(unum: int | None, team: str | None) -> str:
    return (f" (unum {unum})" if unum is not None else "") + (f" (team {team})" if team is not None else "")


@dataclass(frozen=True)
class AgentTrainerCommand:
    """``(agent (unum N) (team T) [(pos X Y Z)] [(move X Y Z DEG)] [(battery B)] [(temperature C)])``.

    ``move`` sets the torso upright with heading RotZ(DEG): -90 faces +x.
    """

    unum: int | None
    team: str | None
    pos_m: Vec3 | None = None
    move: tuple[float, float, float, float] | None = None  # x m, y m, z m, deg
    battery: float | None = None
    temperature: float | None = None

    def encode(self) -> str:
        out = "(agent" + _who(self.unum, self.team)
        if self.pos_m is not None:
            out += f" (pos {_v(self.pos_m)})"
        if self.move is not None:
            out += f" (move {_v(self.move)})"
        if self.battery is not None:
            out += f" (battery {num(self.battery)})"
        if self.temperature is not None:
            out += f" (temperature {num(self.temperature)})"
        return out + ")"


@dataclass(frozen=True)
class BallCommand:
    """``(ball [(pos X Y Z)] [(vel VX VY VZ)])``: m, m/s."""

    pos_m: Vec3 | None = None
    vel_mps: Vec3 | None = None

    def encode(self) -> str:
        out = "(ball"
        if self.pos_m is not None:
            out += f" (pos {_v(self.pos_m)})"
        if self.vel_mps is not None:
            out += f" (vel {_v(self.vel_mps)})"
        return out + ")"


@dataclass(frozen=True)
class PlayModeCommand:
    """``(playMode MODE)``."""

    mode: str

    def encode(self) -> str:
        return f"(playMode {self.mode})"


@dataclass(frozen=True)
class KickOffCommand:
    """``(kickOff Left|Right|None)``."""

    team: str  # Left | Right | None

    def encode(self) -> str:
        return f"(kickOff {self.team})"


@dataclass(frozen=True)
class TimeCommand:
    """``(time T)``: set the game clock, s."""

    game_time_s: float

    def encode(self) -> str:
        return f"(time {num(self.game_time_s)})"


@dataclass(frozen=True)
class ScoreCommand:
    """``(score [(left N)] [(right N)])``."""

    left: int | None = None
    right: int | None = None

    def encode(self) -> str:
        return "(score" + (f" (left {self.left})" if self.left is not None else "") + (
            f" (right {self.right})" if self.right is not None else "") + ")"


@dataclass(frozen=True)
class TargetCommand:
    """``(select|kill|repos [(unum N)] [(team T)])``; without both: the selected agent
    (``(select (unum -1))`` clears the selection, ``(select)`` selects the next agent)."""

    name: str  # select | kill | repos
    unum: int | None = None
    team: str | None = None

    def encode(self) -> str:
        return f"({self.name}{_who(self.unum, self.team)})"


@dataclass(frozen=True)
class SimpleTrainerCommand:
    """Commands without arguments: ``dropBall``, ``killsim``, ``reqfullstate``, ``getAck``."""

    name: str

    def encode(self) -> str:
        return f"({self.name})"


TrainerCommand = Union[
    AgentTrainerCommand, BallCommand, PlayModeCommand, KickOffCommand, TimeCommand, ScoreCommand,
    TargetCommand, SimpleTrainerCommand,
]
_SIMPLE = ("dropBall", "killsim", "reqfullstate", "getAck")
_TARGETED = ("select", "kill", "repos")


# --------------------------------------------------------------------------- builders
def agent_pos_command(unum: int, team: str, x_m: float, y_m: float, z_m: float) -> str:
    """Translate robot ``unum`` so its torso centre is at (x, y, z); pose kept, velocities zeroed."""
    return AgentTrainerCommand(unum, _team(team), pos_m=(x_m, y_m, z_m)).encode()


def agent_move_command(unum: int, team: str, x_m: float, y_m: float, z_m: float, deg: float) -> str:
    """As ``agent_pos_command`` and set the torso upright with RotZ(deg) (-90 faces +x)."""
    return AgentTrainerCommand(unum, _team(team), move=(x_m, y_m, z_m, deg)).encode()


def ball_command(pos_m: Vec3 | None = None, vel_mps: Vec3 | None = None) -> str:
    """Set the ball position and/or velocity (world frame)."""
    if pos_m is None and vel_mps is None:
        raise ValueError("ball_command needs pos_m or vel_mps")
    return BallCommand(pos_m, vel_mps).encode()


def ball_pos_command(x_m: float, y_m: float, z_m: float) -> str:
    """Put the ball centre at (x, y, z), m (world frame)."""
    return ball_command(pos_m=(x_m, y_m, z_m))


def ball_vel_command(vx_mps: float, vy_mps: float, vz_mps: float) -> str:
    """Set the ball's linear velocity, m/s (world frame)."""
    return ball_command(vel_mps=(vx_mps, vy_mps, vz_mps))


def play_mode_command(mode: str) -> str:
    """``(playMode MODE)``; MODE must be one of ``PLAY_MODES``."""
    if mode not in PLAY_MODES:
        raise ValueError(f"unknown play mode {mode!r}")
    return PlayModeCommand(mode).encode()


def kick_off_command(team: str) -> str:
    """``(kickOff Left|Right|None)``."""
    return KickOffCommand(_team(team, KICKOFF_TEAMS)).encode()


def kill_command(unum: int | None = None, team: str | None = None) -> str:
    """Remove a robot (``(kill)`` alone: the selected one)."""
    return TargetCommand("kill", unum, None if team is None else _team(team)).encode()


def select_command(unum: int | None = None, team: str | None = None) -> str:
    """Select a robot; ``unum=-1`` clears the selection, no arguments selects the next one."""
    return TargetCommand("select", unum, None if team is None else _team(team)).encode()


def repos_command(unum: int | None = None, team: str | None = None) -> str:
    """Move a robot to its outside-field reposition spot (``(repos)``: the selected one)."""
    return TargetCommand("repos", unum, None if team is None else _team(team)).encode()


def time_command(game_time_s: float) -> str:
    """Set the game clock."""
    return TimeCommand(game_time_s).encode()


def score_command(left: int, right: int) -> str:
    """Set both scores."""
    if left < 0 or right < 0:
        raise ValueError("scores must be >= 0")
    return ScoreCommand(int(left), int(right)).encode()


# --------------------------------------------------------------------------- parser
def _subs(e: list) -> dict[str, list[str]]:
    """``(tag v...)`` sub-lists of ``e`` as tag -> values (atoms only)."""
    out: dict[str, list[str]] = {}
    for s in e[1:]:
        if type(s) is not list or not s or not all(type(a) is str for a in s):
            raise ValueError("entries must be (tag value...)")
        out[s[0]] = s[1:]
    return out


def _floats(values: list[str], n: int) -> tuple[float, ...]:
    if len(values) != n:
        raise ValueError(f"expected {n} numbers")
    return tuple(float(v) for v in values)


def _one_int(values: list[str]) -> int:
    if len(values) != 1:
        raise ValueError("expected one integer")
    return int(values[0])


def _checked_team(values: list[str] | None) -> str | None:
    if values is None:
        return None
    if len(values) != 1 or values[0] not in TEAMS + ("None",):
        raise ValueError(f"team must be Left, Right or None, got {values}")
    return values[0]


def _one(e: list) -> TrainerCommand:
    name = e[0]
    if name in _SIMPLE:
        if len(e) != 1:
            raise ValueError(f"{name} takes no arguments")
        return SimpleTrainerCommand(name)
    if name in ("playMode", "kickOff", "time"):
        if len(e) != 2 or type(e[1]) is not str:
            raise ValueError(f"{name} takes one value")
        if name == "playMode":
            return PlayModeCommand(e[1])
        if name == "kickOff":
            if e[1] not in KICKOFF_TEAMS:
                raise ValueError(f"kickOff team must be one of {KICKOFF_TEAMS}")
            return KickOffCommand(e[1])
        return TimeCommand(float(e[1]))
    s = _subs(e)
    if name == "agent":
        return AgentTrainerCommand(
            unum=_one_int(s["unum"]) if "unum" in s else None,
            team=_checked_team(s.get("team")),
            pos_m=_floats(s["pos"], 3) if "pos" in s else None,  # type: ignore[arg-type]
            move=_floats(s["move"], 4) if "move" in s else None,  # type: ignore[arg-type]
            battery=_floats(s["battery"], 1)[0] if "battery" in s else None,
            temperature=_floats(s["temperature"], 1)[0] if "temperature" in s else None,
        )
    if name == "ball":
        return BallCommand(
            pos_m=_floats(s["pos"], 3) if "pos" in s else None,  # type: ignore[arg-type]
            vel_mps=_floats(s["vel"], 3) if "vel" in s else None,  # type: ignore[arg-type]
        )
    if name == "score":
        return ScoreCommand(_one_int(s["left"]) if "left" in s else None, _one_int(s["right"]) if "right" in s else None)
    if name in _TARGETED:
        return TargetCommand(name, _one_int(s["unum"]) if "unum" in s else None, _checked_team(s.get("team")))
    raise ValueError(f"unknown trainer command {name!r}")


def parse_trainer_commands(text: str) -> list[TrainerCommand]:
    """All trainer commands of one monitor-port message, in order. Unknown or malformed
    commands are skipped with a warning; unbalanced parentheses raise ``ProtocolError``."""
    out: list[TrainerCommand] = []
    for e in sexp.parse(text):
        if type(e) is not list or not e or type(e[0]) is not str:
            log.warning("skipping stray element %.60s in trainer message", sexp.dumps(e))
            continue
        try:
            out.append(_one(e))
        except (ValueError, TypeError, IndexError, KeyError) as exc:
            log.warning("skipping trainer command %.60s: %s", sexp.dumps(e), exc)
    return out
