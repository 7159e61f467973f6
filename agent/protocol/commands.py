"""Agent -> server commands (effectors): builders for the agent, a parser for the simulator.

Every command is a small frozen dataclass with ``encode()``; the builder functions return
the text directly. Formats follow the real client traces: joint speeds ``(he1 0.0100)``
(rad/s, 4 decimals), other numbers up to 4 decimals.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Sequence, Union

from agent.protocol import sexp
from agent.protocol.atoms import is_atom, num
from agent.robot import RobotSpec

log = logging.getLogger(__name__)

SYN = "(syn)"
#: Longest ``say`` message the server forwards (reference §3.9).
MAX_SAY_CHARS = 20


def is_valid_say_message(message: str) -> bool:
    """1-20 printable ASCII characters without space and parentheses (else the server drops it)."""
    return 0 < len(message) <= MAX_SAY_CHARS and all(33 <= ord(c) <= 126 and c not in "()" for c in message)


@dataclass(frozen=True)
class SceneCommand:
    """``(scene PATH [ARGS...])``: create the robot body."""

    path: str
    args: tuple[str, ...] = ()

    @property
    def robot_type(self) -> int | None:
        """NAO type the scene creates (``nao.rsg`` = 0), None when not a NAO scene / no valid type."""
        if self.path.endswith("nao_hetero.rsg"):
            return int(self.args[0]) if self.args and self.args[0].isdigit() else None
        return 0 if self.path.endswith("nao.rsg") else None

    def encode(self) -> str:
        return "(scene " + " ".join((self.path, *self.args)) + ")"


@dataclass(frozen=True)
class InitCommand:
    """``(init (unum N) (teamname T))``; unum 0 = let the server choose."""

    unum: int = 0
    team: str | None = None

    def encode(self) -> str:
        team = f" (teamname {self.team})" if self.team is not None else ""
        return f"(init (unum {self.unum}){team})"


@dataclass(frozen=True)
class BeamCommand:
    """``(beam X Y DEG)``: team frame, m and deg (0 = facing the opponent goal)."""

    x_m: float
    y_m: float
    heading_deg: float

    def encode(self) -> str:
        return f"(beam {num(self.x_m)} {num(self.y_m)} {num(self.heading_deg)})"


@dataclass(frozen=True)
class SayCommand:
    """``(say MSG)``; ``valid`` tells whether the real server would forward it."""

    message: str

    @property
    def valid(self) -> bool:
        return is_valid_say_message(self.message)

    def encode(self) -> str:
        return f"(say {self.message})"


@dataclass(frozen=True)
class SynCommand:
    """``(syn)``: end of this cycle's commands (sync mode)."""

    def encode(self) -> str:
        return SYN


@dataclass(frozen=True)
class JointCommand:
    """``(EFFECTOR SPEED)``: target joint speed in rad/s (any name: the receiver checks it)."""

    effector: str
    speed_rad_s: float

    def encode(self) -> str:
        return f"({self.effector} {self.speed_rad_s:.4f})"


AgentCommand = Union[SceneCommand, InitCommand, BeamCommand, SayCommand, SynCommand, JointCommand]


# --------------------------------------------------------------------------- builders
def scene_command(robot: RobotSpec) -> str:
    """``(scene rsg/agent/nao/nao_hetero.rsg TYPE)`` for ``robot``."""
    return f"(scene {robot.scene})"


def init_command(unum: int, team: str) -> str:
    """``(init (unum N) (teamname T))``; raises ValueError for a bad number or team name."""
    if not isinstance(unum, int) or isinstance(unum, bool) or unum < 0:
        raise ValueError(f"unum must be an int >= 0 (0 = any), got {unum!r}")
    if not is_atom(team):
        raise ValueError(f"team name must be one token without spaces or parentheses, got {team!r}")
    return InitCommand(unum, team).encode()


def beam_command(x_m: float, y_m: float, heading_deg: float) -> str:
    """``(beam X Y DEG)``; raises ValueError for non-finite values."""
    return BeamCommand(x_m, y_m, heading_deg).encode()


def say_command(message: str) -> str:
    """``(say MSG)``; raises ValueError unless 1-20 printable ASCII chars without space/parentheses."""
    if not is_valid_say_message(message):
        raise ValueError(f"say message must be 1-{MAX_SAY_CHARS} printable ASCII chars without space or parentheses, got {message!r}")
    return f"(say {message})"


def joint_speed_command(effector_names: Sequence[str], speeds_rad_s: Sequence[float]) -> str:
    """``(he1 0.0100)(he2 -0.5000)...``; raises ValueError on a length mismatch or non-finite speed."""
    if len(effector_names) != len(speeds_rad_s):
        raise ValueError(f"{len(effector_names)} effectors but {len(speeds_rad_s)} speeds")
    text = "".join([f"({n} {float(s):.4f})" for n, s in zip(effector_names, speeds_rad_s)])
    if "nan)" in text or "inf)" in text:
        bad = [n for n, s in zip(effector_names, speeds_rad_s) if not math.isfinite(s)]
        raise ValueError(f"non-finite joint speed for {bad}")
    return text


# --------------------------------------------------------------------------- parser
def _atoms(e: list, n: int) -> list[str]:
    if len(e) != n + 1 or not all(type(a) is str for a in e[1:]):
        raise ValueError(f"({e[0]} ...) needs {n} plain value(s)")
    return e[1:]


def _init(e: list) -> InitCommand:
    unum, team = 0, None
    for s in e[1:]:
        if type(s) is not list or len(s) != 2 or type(s[1]) is not str:
            raise ValueError("init entries must be (unum N) / (teamname T)")
        if s[0] == "unum":
            unum = int(s[1])
        elif s[0] == "teamname":
            team = s[1]
        else:
            raise ValueError(f"unknown init entry {s[0]!r}")
    return InitCommand(unum, team)


def _one(e: list) -> AgentCommand | None:
    name = e[0]
    if name == "syn":
        _atoms(e, 0)
        return SynCommand()
    if name == "scene":
        if len(e) < 2 or not all(type(a) is str for a in e[1:]):
            raise ValueError("scene needs a path")
        return SceneCommand(e[1], tuple(e[2:]))
    if name == "init":
        return _init(e)
    if name == "beam":
        x, y, a = (float(v) for v in _atoms(e, 3))
        return BeamCommand(x, y, a)
    if name == "say":
        return SayCommand(_atoms(e, 1)[0])
    return JointCommand(name, float(_atoms(e, 1)[0]))


def parse_agent_commands(text: str) -> list[AgentCommand]:
    """All commands of one agent message, in order. Malformed commands are skipped with a
    warning (the real server ignores them); unbalanced parentheses raise ``ProtocolError``."""
    out: list[AgentCommand] = []
    for e in sexp.parse(text):
        if type(e) is not list or not e or type(e[0]) is not str:
            log.warning("skipping stray element %.60s in agent message", sexp.dumps(e))
            continue
        try:
            cmd = _one(e)
        except (ValueError, TypeError, IndexError) as exc:
            log.warning("skipping malformed command %.60s: %s", sexp.dumps(e), exc)
            continue
        if cmd is not None:
            out.append(cmd)
    return out
