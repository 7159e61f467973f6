"""What the server tells one agent in one cycle, in two shapes.

``Perception``      one parsed message, exact enough to re-serialise to the identical
                    text (the protocol codec's object; the simulator's encoder input).
``PerceptionBatch`` the match-legal content of N messages as numpy arrays with a
                    leading batch dimension: what the world model consumes. The
                    batched simulator produces it directly (no strings), the runtime
                    builds it from parsed messages with ``PerceptionBatch.from_perceptions``.

The batch deliberately has no slot for the server's training cheats
(``mypos``/``myorien``/``ballpos``), so nothing downstream can read them.

Units: distances m, angles deg (as the server sends them), gyro deg/s,
accelerometer m/s^2, forces N, time s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agent.robot import LANDMARKS, RobotSpec

Polar = tuple[float, float, float]  # (distance m, horizontal deg (+ left), vertical deg (+ up))
Vec3 = tuple[float, float, float]

#: Landmark order of the ``landmark_pol`` axis of a batch.
LANDMARK_NAMES: tuple[str, ...] = tuple(LANDMARKS)
#: The real field has 21 line segments; each is seen at most once per message.
MAX_LINES = 21

PLAY_MODES: tuple[str, ...] = (
    "BeforeKickOff", "KickOff_Left", "KickOff_Right", "PlayOn", "KickIn_Left", "KickIn_Right",
    "corner_kick_left", "corner_kick_right", "goal_kick_left", "goal_kick_right",
    "offside_left", "offside_right", "GameOver", "Goal_Left", "Goal_Right",
    "free_kick_left", "free_kick_right", "direct_free_kick_left", "direct_free_kick_right",
)  # index order of the real server's play-mode enum (soccertypes.h)


@dataclass
class GameState:
    """``(GS ...)``: unum/team only in the first GS after ``init``."""

    score_left: int
    score_right: int
    game_time_s: float
    play_mode: str
    unum: int | None = None
    team: str | None = None  # "left" | "right"
    #: GS sub-list tags in message order when they differ from the standard layout
    #: (``unum team`` when set, then ``sl sr t pm``); absent values read 0 / "" then.
    layout: tuple[str, ...] | None = None


@dataclass
class Hear:
    """``(hear TEAM TIME DIR MSG)``; ``direction_deg`` is None for ``self``."""

    team: str
    game_time_s: float
    direction_deg: float | None
    message: str


@dataclass
class ForceReading:
    """``(FRP (n rf) (c ...) (f ...))``: contact centre in the foot frame, summed force."""

    c_m: Vec3
    f_n: Vec3


@dataclass
class SeenPlayer:
    team: str
    unum: int
    parts: dict[str, Polar]  # body-part name -> polar, in message order


@dataclass
class Vision:
    """``(See ...)``. ``objects`` keeps landmarks and the ball (name -> polar) in message
    order; ``players`` are the ``P`` groups; ``players_first`` records whether the ``P``
    groups came before the landmark group (the real server's order is not fixed)."""

    objects: dict[str, Polar] = field(default_factory=dict)
    players: list[SeenPlayer] = field(default_factory=list)
    lines: list[tuple[Polar, Polar]] = field(default_factory=list)
    mypos_m: Vec3 | None = None  # training cheat: head centre, team frame
    myorien_deg: float | None = None  # training cheat: heading of the head's forward axis
    ballpos_m: Vec3 | None = None  # training cheat
    players_first: bool = False
    #: Number of ``P`` groups before the landmark group when only some precede it
    #: (None: none or all of them, as ``players_first`` says).
    objects_position: int | None = None

    @property
    def ball(self) -> Polar | None:
        return self.objects.get("B")


@dataclass
class Perception:
    """One server message. ``joints_deg`` and ``forces`` keep message order."""

    time_s: float
    game_state: GameState | None = None
    hear: list[Hear] = field(default_factory=list)
    gyro_dps: Vec3 | None = None
    acc_mps2: Vec3 | None = None
    joints_deg: dict[str, float] = field(default_factory=dict)
    forces: dict[str, ForceReading] = field(default_factory=dict)
    vision: Vision | None = None
    #: Top-level predicates the codec does not know, as text, in message order (not re-encoded).
    unknown: list[str] = field(default_factory=list)

    def without_cheats(self) -> "Perception":
        """A copy with ``mypos``/``myorien``/``ballpos`` removed (what a match gives)."""
        import copy

        p = copy.deepcopy(self)
        if p.vision is not None:
            p.vision.mypos_m = p.vision.myorien_deg = p.vision.ballpos_m = None
        return p


@dataclass
class PerceptionBatch:
    """Match-legal perception of N robots (leading axis), laid out by a ``RobotSpec``.

    Field shapes (N = batch, J = len(robot.joint_names), S = len(robot.force_sensors)):

    time_s          (N,)         float64  simulator clock
    game_time_s     (N,)         float64
    play_mode       (N,)         int16    index into PLAY_MODES (-1 unknown)
    gyro_dps        (N, 3)       float64  torso frame (x right, y forward, z up)
    acc_mps2        (N, 3)       float64  torso frame, +9.81 z at rest
    joint_deg       (N, J)       float64  robot.joint_names order
    force_contact   (N, S)       bool     FRP present this cycle
    force_c_m       (N, S, 3)    float64  contact centre, foot frame (0 without contact)
    force_f_n       (N, S, 3)    float64  force, foot frame (0 without contact)
    vision          (N,)         bool     a See arrived this cycle
    landmark_seen   (N, 8)       bool     LANDMARK_NAMES order
    landmark_pol    (N, 8, 3)    float64  (d m, h deg, v deg)
    ball_seen       (N,)         bool
    ball_pol        (N, 3)       float64
    line_count      (N,)         int16    number of valid rows in line_pol
    line_pol        (N, 21, 2, 3) float64 both endpoints of each seen line
    """

    time_s: np.ndarray
    game_time_s: np.ndarray
    play_mode: np.ndarray
    gyro_dps: np.ndarray
    acc_mps2: np.ndarray
    joint_deg: np.ndarray
    force_contact: np.ndarray
    force_c_m: np.ndarray
    force_f_n: np.ndarray
    vision: np.ndarray
    landmark_seen: np.ndarray
    landmark_pol: np.ndarray
    ball_seen: np.ndarray
    ball_pol: np.ndarray
    line_count: np.ndarray
    line_pol: np.ndarray

    @property
    def size(self) -> int:
        return int(self.time_s.shape[0])

    @classmethod
    def zeros(cls, n: int, robot: RobotSpec) -> "PerceptionBatch":
        j, s, lm = len(robot.joint_names), len(robot.force_sensors), len(LANDMARK_NAMES)
        f8 = np.float64
        return cls(
            time_s=np.zeros(n, f8), game_time_s=np.zeros(n, f8), play_mode=np.full(n, -1, np.int16),
            gyro_dps=np.zeros((n, 3), f8), acc_mps2=np.zeros((n, 3), f8), joint_deg=np.zeros((n, j), f8),
            force_contact=np.zeros((n, s), bool), force_c_m=np.zeros((n, s, 3), f8), force_f_n=np.zeros((n, s, 3), f8),
            vision=np.zeros(n, bool), landmark_seen=np.zeros((n, lm), bool), landmark_pol=np.zeros((n, lm, 3), f8),
            ball_seen=np.zeros(n, bool), ball_pol=np.zeros((n, 3), f8),
            line_count=np.zeros(n, np.int16), line_pol=np.zeros((n, MAX_LINES, 2, 3), f8),
        )

    @classmethod
    def from_perceptions(cls, perceptions: list[Perception], robot: RobotSpec) -> "PerceptionBatch":
        """Stack parsed messages; anything the messages lack stays zero / False."""
        b = cls.zeros(len(perceptions), robot)
        sensors = robot.force_sensors
        for i, p in enumerate(perceptions):
            b.time_s[i] = p.time_s
            if p.game_state is not None:
                b.game_time_s[i] = p.game_state.game_time_s
                b.play_mode[i] = PLAY_MODES.index(p.game_state.play_mode) if p.game_state.play_mode in PLAY_MODES else -1
            if p.gyro_dps is not None:
                b.gyro_dps[i] = p.gyro_dps
            if p.acc_mps2 is not None:
                b.acc_mps2[i] = p.acc_mps2
            for k, name in enumerate(robot.joint_names):
                v = p.joints_deg.get(name)
                if v is not None:
                    b.joint_deg[i, k] = v
            for k, name in enumerate(sensors):
                fr = p.forces.get(name)
                if fr is not None:
                    b.force_contact[i, k] = True
                    b.force_c_m[i, k] = fr.c_m
                    b.force_f_n[i, k] = fr.f_n
            v = p.vision
            if v is not None:
                b.vision[i] = True
                for k, name in enumerate(LANDMARK_NAMES):
                    pol = v.objects.get(name)
                    if pol is not None:
                        b.landmark_seen[i, k] = True
                        b.landmark_pol[i, k] = pol
                if v.ball is not None:
                    b.ball_seen[i] = True
                    b.ball_pol[i] = v.ball
                n_lines = min(len(v.lines), MAX_LINES)
                b.line_count[i] = n_lines
                for k in range(n_lines):
                    b.line_pol[i, k] = v.lines[k]
        # nan in a message must not poison the estimates: treat as missing
        for name in ("gyro_dps", "acc_mps2", "joint_deg", "force_c_m", "force_f_n", "landmark_pol", "ball_pol", "line_pol"):
            a = getattr(b, name)
            if not np.isfinite(a).all():
                np.nan_to_num(a, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return b
