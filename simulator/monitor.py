"""The monitor stream (server -> monitor on the monitor port, §3.11), simplified.

On connect the real server sends the environment predicates, the play-mode list and
the game state, then ``(RSG 0 1)`` with the full scene graph; every 0.04 s it sends
the changed game state and ``(RDS 0 1)`` with a scene diff. Here the header matches
the real one up to the scene graph, and the scene is a reduced graph (ball and one
box node per robot torso) sent as a full ``RSG`` every update: enough for a monitor
to follow the game, not a byte copy of SparkMonitor.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agent.perception import PLAY_MODES

#: Environment predicates exactly as the real header starts (monitor_stream_realtime.jsonl).
ENVIRONMENT = (
    "(FieldLength 30)(FieldWidth 20)(FieldHeight 40)(GoalWidth 2.1)(GoalDepth 0.6)(GoalHeight 0.8)"
    "(BorderSize 0)(FreeKickDistance 2)(WaitBeforeKickOff 30)(AgentRadius 0.4)(BallRadius 0.042)"
    "(BallMass 0.026)(RuleGoalPauseTime 3)(RuleKickInPauseTime 1)(RuleHalfTime 300)"
)


@dataclass(frozen=True)
class MonitorGameState:
    """What the game-state part of a monitor message carries."""

    game_time_s: float
    play_mode: str
    score_left: int
    score_right: int
    half: int = 1
    team_left: str | None = None
    team_right: str | None = None


@dataclass(frozen=True)
class MonitorRobot:
    """One robot in the reduced scene: torso pose, world frame."""

    side: str | None  # "left" | "right" | None (no team yet)
    unum: int | None
    torso_pos_m: tuple[float, float, float]
    torso_rot: np.ndarray  # (3, 3) world-from-torso


def _num(x: float) -> str:
    """Short float text as the real stream writes it (``%g``-like, ``0`` for zero)."""
    s = f"{float(x):.6g}"
    return "0" if s in ("-0", "0") else s


def _slt(rot: np.ndarray, pos: Sequence[float]) -> str:
    """``(SLT ...)``: the 4x4 transform column by column."""
    r = np.asarray(rot, dtype=np.float64).reshape(3, 3)
    cols = [*r[:, 0], 0.0, *r[:, 1], 0.0, *r[:, 2], 0.0, *pos, 1.0]
    return "(SLT " + " ".join(_num(v) for v in cols) + ")"


def game_state_text(gs: MonitorGameState, full: bool) -> str:
    """The game-state predicates; ``full`` adds what the header carries once."""
    parts = []
    if full:
        parts.append("(play_modes " + " ".join(PLAY_MODES) + ")")
    parts.append(f"(time {_num(round(gs.game_time_s, 2))})")
    if gs.team_left:
        parts.append(f"(team_left {gs.team_left})")
    if gs.team_right:
        parts.append(f"(team_right {gs.team_right})")
    parts.append(f"(half {gs.half})(score_left {gs.score_left})(score_right {gs.score_right})")
    parts.append(f"(play_mode {PLAY_MODES.index(gs.play_mode) if gs.play_mode in PLAY_MODES else 0})")
    return "".join(parts)


def scene_text(ball_pos_m: Sequence[float], robots: Sequence[MonitorRobot]) -> str:
    """Reduced scene graph: the ball and one node per robot torso."""
    nodes = [
        f"(nd TRF {_slt(np.eye(3), ball_pos_m)}(nd StaticMesh (setVisible 1) (load models/soccerball.obj) "
        "(sSc 0.042 0.042 0.042)(resetMaterials soccerball_rcs-soccerball.png)))"
    ]
    for rb in robots:
        mat = {"left": "matLeft", "right": "matRight"}.get(rb.side or "", "matGrey")
        nodes.append(f"(nd TRF {_slt(rb.torso_rot, rb.torso_pos_m)}(nd SMN (setVisible 1) (load StdUnitBox) "
                     f"(sSc 0.1 0.1 0.18) (sMat {mat})))")
    return "(" + "".join(nodes) + ")"


def header_message(gs: MonitorGameState, ball_pos_m: Sequence[float], robots: Sequence[MonitorRobot]) -> str:
    """First message on a monitor connection: environment, play modes, game state, full scene."""
    return "(" + ENVIRONMENT + game_state_text(gs, full=True) + ")(RSG 0 1)" + scene_text(ball_pos_m, robots)


def update_message(gs: MonitorGameState, ball_pos_m: Sequence[float], robots: Sequence[MonitorRobot]) -> str:
    """A periodic update (every 0.04 s): game state and the full reduced scene."""
    return "(" + game_state_text(gs, full=False) + ")(RSG 0 1)" + scene_text(ball_pos_m, robots)
