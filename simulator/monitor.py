"""The monitor stream (server -> monitor on the monitor port, §3.11) in the real server's format.

What rcssserver3d 0.7.1 (SparkMonitor, GameStateItem, MonitorControl) sends, reproduced node for
node (checked against ``/work/shared/traces/monitor_stream_realtime.jsonl``):

* **Header** (on connect, and to every monitor whenever the scene's structure changes):
  ``(`` environment predicates, ``(play_modes ...)``, the game state ``)`` then ``(RSG 0 1)(`` the
  full scene graph ``)``. The game state is ``(time t)``, ``(team_left n)`` / ``(team_right n)``
  once a name is known, ``(half h)(score_left a)(score_right b)(play_mode i)`` (index into
  ``play_modes``).
* **Updates** every 0.04 s (every 2nd cycle): ``((time t)`` + only the game-state fields that
  changed since the last message (team names once) ``)`` then ``(RDS 0 1)(`` the scene diff ``)``.
* **Scene graph** (full): the static field exactly as the real one (2 lights, field and skybox
  meshes, both goals with their 5 empty child transforms, 4 wall boxes, 4 corner-flag and 21 other
  empty transforms: :data:`STATIC_FIELD_RSG`, copied from the recording), the ball
  (``models/soccerball.obj``), then per robot one identity transform holding one transform per body
  part in the NAO's body order (torso, neck, head, right arm, left arm, right leg, left leg), each
  with the part's world pose as ``(SLT ...)`` (4x4, column-major, rotation in the model frame:
  x right, y forward, z up) and the real visual: ``models/naobody<type>.obj``, ``naohead.obj``,
  ``<s>upperarm<type>.obj``, ``<s>lowerarm.obj``, ``<s>thigh.obj``, ``<s>shank<type>.obj``,
  ``<s>foot.obj`` (torso and head meshes under a fixed rotation transform, the torso also with the
  hidden selection cylinder), joints as 1 cm spheres (``matYellow``; ankles ``matRed``), the neck
  capsule. Materials ``matTeam`` / ``matNum`` become ``matLeft`` / ``matRight`` and ``matNum<unum>``
  after ``init``, which (like a body joining or leaving, or ``(reqfullstate)``) sends a new header.
* **Diff syntax** (SparkMonitor with ``mFullState`` false): every node is written, in the same
  nesting as the RSG, without its type for transforms and lights: ``(nd ...)``; a transform adds
  ``(SLT ...)`` only when an element moved by more than 0.005 since it was last written to that
  monitor; meshes are ``(nd StaticMesh)`` / ``(nd SMN)``, with ``(setVisible v)`` in the first diff
  a mesh takes part in.
* Numbers as C++ ``ostream`` writes floats (6 significant digits, ``-0`` kept).

Not reproduced: the empty agent transform the real server shows between an agent's connect and
its ``scene`` command (here a robot appears with its body); the toes of type 4 (not in the
recording: a white box of the toe's size); the real server keeps one diff cache for all monitors
(a monitor that connects resets it for everybody), here every monitor has its own
(:class:`MonitorStream`), so a second monitor also sees ``(setVisible 1)`` in its first diff.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from agent.perception import PLAY_MODES
from agent.protocol.sexp import parse as _sexp_parse

#: Environment predicates exactly as the real header starts (monitor_stream_realtime.jsonl).
ENVIRONMENT = (
    "(FieldLength 30)(FieldWidth 20)(FieldHeight 40)(GoalWidth 2.1)(GoalDepth 0.6)(GoalHeight 0.8)"
    "(BorderSize 0)(FreeKickDistance 2)(WaitBeforeKickOff 30)(AgentRadius 0.4)(BallRadius 0.042)"
    "(BallMass 0.026)(RuleGoalPauseTime 3)(RuleKickInPauseTime 1)(RuleHalfTime 300)"
)

_IDENTITY_SLT = "(SLT 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1)"
#: The static part of the real scene graph (everything before the ball), verbatim from the recording.
STATIC_FIELD_RSG = (
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 -10 10 10 1)(nd Light (setDiffuse 1 1 1 1) (setAmbient 0.8 0.8'
    ' 0.8 1) (setSpecular 0.1 0.1 0.1 1)))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 10 -10 10 1)(nd Light (setDiffuse 1 1 1 1) (setAmbient 0 0 0'
    ' 1) (setSpecular 0.1 0.1 0.1 1)))'
    '(nd TRF (SLT -1 -8.74228e-08 -3.82137e-15 0 0 -4.37114e-08 1 0 -8.74228e-08 1 4.37114e-08 -0 0 0 0'
    ' 1)(nd StaticMesh (setVisible 1) (load models/naosoccerfield.obj) (sSc 2.5 1 2.5)(resetMaterials'
    ' None_rcs-naofield.png)))'
    '(nd TRF (SLT -1 -8.74228e-08 -3.82137e-15 0 0 -4.37114e-08 1 0 -8.74228e-08 1 4.37114e-08 -0 0 0 0'
    ' 1)(nd StaticMesh (setVisible 1) (load models/skybox.obj) (sSc 10 10 10)(resetMaterials'
    ' Material_skyrender_0001.tif Material_skyrender_0002.tif Material_skyrender_0003.tif'
    ' Material_skyrender_0004.tif Material_skyrender_0005.tif Material_skyrender_0006.tif)))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 -15.3 0 0.4 1)(nd TRF (SLT -4.37114e-08 1 4.37114e-08 0 0'
    ' -4.37114e-08 1 0 1 4.37114e-08 1.91069e-15 0 0.3 0 -0.4 1)(nd StaticMesh (setVisible 1)'
    ' (setTransparent) (load models/leftgoal.obj) (sSc 2.18 0.88 0.68)(resetMaterials'
    ' grey_naogoalnet.png yellow)))(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0 -1.07 0 1))(nd TRF (SLT 1 0 0'
    ' 0 0 1 0 0 0 0 1 0 0 1.07 0 1))(nd TRF (SLT 0.866025 0 -0.5 0 0 1 0 0 0.5 0 0.866025 0 -0.06 0 0'
    ' 1))(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0.3 1.05 0.4 1))(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0.3'
    ' -1.05 0.4 1)))'
    '(nd TRF (SLT -1 -8.74228e-08 -0 -0 8.74228e-08 -1 0 0 0 0 1 0 15.3 0 0.4 1)(nd TRF (SLT'
    ' -4.37114e-08 1 4.37114e-08 0 0 -4.37114e-08 1 0 1 4.37114e-08 1.91069e-15 0 0.3 0 -0.4 1)(nd'
    ' StaticMesh (setVisible 1) (setTransparent) (load models/rightgoal.obj) (sSc 2.18 0.88'
    ' 0.68)(resetMaterials grey_naogoalnet.png sky-blue white)))(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0'
    ' -1.07 0 1))(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0 1.07 0 1))(nd TRF (SLT 0.866025 0 -0.5 0 0 1 0 0'
    ' 0.5 0 0.866025 0 -0.06 0 0 1))(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0.3 1.05 0.4 1))(nd TRF (SLT 1'
    ' 0 0 0 0 1 0 0 0 0 1 0 0.3 -1.05 0.4 1)))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 -24.99 0 0 1)(nd SMN (setVisible 1) (load StdUnitBox) (sSc 1'
    ' 51 1) (sMat matGrey)))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 24.99 0 0 1)(nd SMN (setVisible 1) (load StdUnitBox) (sSc 1 51'
    ' 1) (sMat matGrey)))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0 25 0 1)(nd SMN (setVisible 1) (load StdUnitBox) (sSc 50.98 1'
    ' 1) (sMat matGrey)))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0 -25 0 1)(nd SMN (setVisible 1) (load StdUnitBox) (sSc 50.98'
    ' 1 1) (sMat matGrey)))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 -15 10 0 1))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 -15 -10 0 1))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 15 10 0 1))'
    '(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 15 -10 0 1))'
    + ("(nd TRF " + _IDENTITY_SLT + ")") * 21  # the recording's 21 empty identity transforms
)

#: The fixed rotation between the torso / head transform and its mesh (as in the recording).
_MESH_ROT_SLT = "(SLT -1 3.82137e-15 8.74228e-08 -0 8.74228e-08 4.37114e-08 1 0 0 1 -4.37114e-08 0 0 0 0 1)"
#: The hidden selection ring under every torso.
_SELECT_RING = ("(nd TRF " + _IDENTITY_SLT + "(nd SMN (setVisible 0) (setTransparent) (load StdUnitCylinder 1 1) "
                "(sSc 0.2 0.2 0.02) (sMat matSelect)))")
#: A transform is re-sent in a diff when one of its 16 elements moved by more than this (SparkMonitor).
SLT_PRECISION = 0.005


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
    """One robot: its body parts' world poses, in the NAO body order (``RobotSpec.bodies``)."""

    agent_id: int  # identity of the robot's node subtree (a new id = a new subtree = a new header)
    side: str | None  # "left" | "right" | None (no team yet)
    unum: int | None
    robot_type: int
    body_names: tuple[str, ...]
    body_pos_m: np.ndarray  # (B, 3) world
    body_rot: np.ndarray  # (B, 3, 3) world-from-body (model frame: x right, y forward, z up)


@dataclass(frozen=True)
class MonitorScene:
    """Everything one monitor message describes, taken from the game at one instant."""

    game: MonitorGameState
    ball_pos_m: np.ndarray  # (3,)
    ball_rot: np.ndarray  # (3, 3)
    robots: tuple[MonitorRobot, ...] = ()
    body_sizes_m: dict[tuple[int, str], tuple[float, float, float]] = field(default_factory=dict)

    def structure(self) -> tuple:
        """What the node tree's shape and full-state attributes depend on (not the transforms)."""
        return tuple((r.agent_id, r.robot_type, r.side, r.unum, r.body_names) for r in self.robots)


def _g(x: float) -> str:
    """A float as C++ ``ostream << float`` writes it (6 significant digits)."""
    return f"{float(np.float32(x)):g}"


def _slt_rows(rot: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """(B, 16) float32 column-major 4x4 matrices from (B, 3, 3) rotations and (B, 3) positions."""
    b = rot.shape[0]
    m = np.zeros((b, 4, 4), dtype=np.float32)
    m[:, :3, :3] = np.swapaxes(rot, 1, 2)  # row j of m = column j of the rotation
    m[:, 3, :3] = pos
    m[:, 3, 3] = 1.0
    return m.reshape(b, 16)


def _slt_text(row: np.ndarray) -> str:
    return "(SLT " + " ".join(f"{float(v):g}" for v in row) + ")"


def _diff_of(full_text: str, first: bool) -> str:
    """The diff form of fixed nodes written in full form (transforms never change there)."""

    def node(nd: list) -> str:
        kind = nd[1] if len(nd) > 1 and isinstance(nd[1], str) else ""
        kids = "".join(node(c) for c in nd if isinstance(c, list) and c and c[0] == "nd")
        if kind in ("StaticMesh", "SMN"):
            vis = next((a[1] for a in nd if isinstance(a, list) and a and a[0] == "setVisible"), "1")
            return f"(nd {kind}" + (f" (setVisible {vis})" if first else "") + ")"
        return "(nd" + kids + ")"

    return "".join(node(nd) for nd in _sexp_parse(full_text))


_STATIC_DIFF = {True: _diff_of(STATIC_FIELD_RSG, True), False: _diff_of(STATIC_FIELD_RSG, False)}
_BALL_MESH = ("(nd StaticMesh (setVisible 1) (load models/soccerball.obj) (sSc 0.042 0.042 0.042)"
              "(resetMaterials soccerball_rcs-soccerball.png))")
_BALL_MESH_DIFF = {True: "(nd StaticMesh (setVisible 1))", False: "(nd StaticMesh)"}


def _mesh(path: str, scale: float, mats: Sequence[str]) -> str:
    s = _g(scale)
    return f"(nd StaticMesh (setVisible 1) (load {path}) (sSc {s} {s} {s})(resetMaterials {' '.join(mats)}))"


def _smn(load: str, scale: str, mat: str) -> str:
    return f"(nd SMN (setVisible 1) (load {load}) (sSc {scale}) (sMat {mat}))"


def part_visual(name: str, robot_type: int, side: str | None, unum: int | None,
                size_m: tuple[float, float, float] | None = None) -> str:
    """Full-state children of body part ``name``'s transform (the real NAO visuals, rsg/agent/nao)."""
    team = {"left": "matLeft", "right": "matRight"}.get(side or "", "matTeam")
    num = f"matNum{unum}" if side and unum else "matNum"
    t = int(robot_type)
    s, base = name[:1], name[1:]
    if name == "torso":
        return (f"(nd TRF {_MESH_ROT_SLT}" + _mesh(f"models/naobody{t}.obj", 0.1, [num, team, f"matType{t}", "naowhite"])
                + ")" + _SELECT_RING)
    if name == "neck":
        return _smn("StdCapsule 0.015 0.08", "1 1 1", "matDarkGrey")
    if name == "head":
        return f"(nd TRF {_MESH_ROT_SLT}" + _mesh("models/naohead.obj", 0.1, [team, "naoblack", "naogrey", "naowhite"]) + ")"
    if base in ("shoulder", "elbow", "hip1", "hip2"):
        return _smn("StdUnitSphere", "0.01 0.01 0.01", "matYellow")
    if base == "ankle":
        return _smn("StdUnitSphere", "0.01 0.01 0.01", "matRed")
    if base == "upperarm":
        return _mesh(f"models/{s}upperarm{t}.obj", 0.07, [team, f"matType{t}", "naowhite"])
    if base == "lowerarm":
        return _mesh(f"models/{s}lowerarm.obj", 0.05, [team, "naowhite"])
    if base == "thigh":
        return _mesh(f"models/{s}thigh.obj", 0.07, ([num] if s == "r" else []) + [team, "naowhite"])
    if base == "shank":
        return _mesh(f"models/{s}shank{t}.obj", 0.08, [team, f"matType{t}", "naowhite"])
    if base == "foot":
        return _mesh(f"models/{s}foot.obj", 0.08, [team, "naowhite"])
    # not in the recording (type 4 toes): a box of the part's size
    sx, sy, sz = size_m or (0.08, 0.04, 0.02)
    return _smn("StdUnitBox", f"{_g(sx)} {_g(sy)} {_g(sz)}", "naowhite")


class MonitorStream:
    """What one monitor connection has been sent: turns :class:`MonitorScene` s into its messages.

    ``header(scene)`` is the first message; ``update(scene)`` every 0.04 s after it: a diff, or a
    new header when the scene's structure changed (a robot joined/left, a team/unum was set) or
    ``full`` is asked for (the trainer's ``(reqfullstate)``).
    """

    def __init__(self) -> None:
        self._structure: tuple | None = None
        self._slt: dict[object, np.ndarray] = {}  # node key -> last written (16,) / (B, 16) float32
        self._shown: set[object] = set()  # subtrees whose meshes already had a diff (setVisible sent)
        self._reset_game_state()

    def _reset_game_state(self) -> None:
        self._sent_left = self._sent_right = False
        self._last: dict[str, object] = {}

    # ------------------------------------------------------------------ game state
    def _game_state(self, gs: MonitorGameState) -> str:
        parts = [f"(time {_g(gs.game_time_s)})"]
        if not self._sent_left and gs.team_left:
            parts.append(f"(team_left {gs.team_left})")
            self._sent_left = True
        if not self._sent_right and gs.team_right:
            parts.append(f"(team_right {gs.team_right})")
            self._sent_right = True
        mode = PLAY_MODES.index(gs.play_mode) if gs.play_mode in PLAY_MODES else 0
        for key, val in (("half", int(gs.half)), ("score_left", int(gs.score_left)),
                         ("score_right", int(gs.score_right)), ("play_mode", mode)):
            if self._last.get(key) != val:
                self._last[key] = val
                parts.append(f"({key} {val})")
        return "".join(parts)

    # ------------------------------------------------------------------ messages
    def header(self, scene: MonitorScene) -> str:
        """Full state: environment, play modes, game state, ``(RSG 0 1)`` and the whole scene graph."""
        self._reset_game_state()
        self._slt.clear()
        self._structure = scene.structure()
        gs = self._game_state(scene.game)
        ball = _slt_rows(scene.ball_rot[None], np.asarray(scene.ball_pos_m)[None])
        self._slt["ball"] = ball[0]
        out = ["(", ENVIRONMENT, "(play_modes ", " ".join(PLAY_MODES), ")", gs, ")(RSG 0 1)(", STATIC_FIELD_RSG,
               "(nd TRF ", _slt_text(ball[0]), _BALL_MESH, ")"]
        for rb in scene.robots:
            rows = _slt_rows(rb.body_rot, rb.body_pos_m)
            self._slt[rb.agent_id] = rows
            out.append("(nd TRF " + _IDENTITY_SLT)
            for k, name in enumerate(rb.body_names):
                size = scene.body_sizes_m.get((rb.robot_type, name))
                out.append("(nd TRF " + _slt_text(rows[k]) + part_visual(name, rb.robot_type, rb.side, rb.unum, size) + ")")
            out.append(")")
        out.append(")")
        return "".join(out)

    def update(self, scene: MonitorScene, full: bool = False) -> str:
        """The periodic message: changed game state and ``(RDS 0 1)`` diff (or a header, see class)."""
        if full or self._structure is None or scene.structure() != self._structure:
            return self.header(scene)
        out = ["(", self._game_state(scene.game), ")(RDS 0 1)(", _STATIC_DIFF["static" not in self._shown]]
        self._shown.add("static")
        ball = _slt_rows(scene.ball_rot[None], np.asarray(scene.ball_pos_m)[None])[0]
        out.append("(nd")
        if np.abs(ball - self._slt["ball"]).max() > SLT_PRECISION:
            out.append(" " + _slt_text(ball))
            self._slt["ball"] = ball
        out.append(_BALL_MESH_DIFF["ball" not in self._shown] + ")")
        self._shown.add("ball")
        for rb in scene.robots:
            rows = _slt_rows(rb.body_rot, rb.body_pos_m)
            old = self._slt[rb.agent_id]
            moved = np.abs(rows - old).max(axis=1) > SLT_PRECISION
            old[moved] = rows[moved]
            first = ("robot", rb.agent_id) not in self._shown
            self._shown.add(("robot", rb.agent_id))
            out.append("(nd")
            for k, name in enumerate(rb.body_names):
                out.append("(nd " + _slt_text(rows[k]) if moved[k] else "(nd")
                out.append(_visual_diff(name, rb.robot_type, first) + ")")
            out.append(")")
        out.append(")")
        return "".join(out)


@lru_cache(maxsize=None)
def _visual_diff(name: str, robot_type: int, first: bool) -> str:
    """Diff form of body part ``name``'s visuals (a pure function of its arguments: cached)."""
    return _diff_of(part_visual(name, robot_type, None, None), first)
