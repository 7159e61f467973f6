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
    """One ``P`` group of a ``(See ...)``: a robot's team, uniform number and seen parts."""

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
    def zeros(cls, n: int, robot: RobotSpec, **filled: np.ndarray) -> "PerceptionBatch":
        """An empty batch (zeros / False, ``play_mode`` -1); the ``filled`` fields are taken
        as given (not copied, not checked), so a producer that computes them allocates
        only the others."""
        j, s, lm = len(robot.joint_names), len(robot.force_sensors), len(LANDMARK_NAMES)
        f8 = np.float64
        empty: dict[str, tuple] = {  # field -> (shape, dtype)
            "time_s": (n, f8), "game_time_s": (n, f8), "gyro_dps": ((n, 3), f8), "acc_mps2": ((n, 3), f8),
            "joint_deg": ((n, j), f8), "force_contact": ((n, s), bool), "force_c_m": ((n, s, 3), f8),
            "force_f_n": ((n, s, 3), f8), "vision": (n, bool), "landmark_seen": ((n, lm), bool),
            "landmark_pol": ((n, lm, 3), f8), "ball_seen": (n, bool), "ball_pol": ((n, 3), f8),
            "line_count": (n, np.int16), "line_pol": ((n, MAX_LINES, 2, 3), f8),
        }
        unknown = set(filled) - set(empty) - {"play_mode"}
        if unknown:
            raise TypeError(f"PerceptionBatch.zeros: unknown fields {sorted(unknown)}")
        fields = {k: filled[k] if k in filled else np.zeros(*spec) for k, spec in empty.items()}
        fields["play_mode"] = filled["play_mode"] if "play_mode" in filled else np.full(n, -1, np.int16)
        return cls(**fields)

    @classmethod
    def from_perceptions(cls, perceptions: list[Perception], robot: RobotSpec) -> "PerceptionBatch":
        """Stack parsed messages; anything the messages lack stays zero / False.

        All sanitised float fields of one message are gathered in one Python row and
        converted with a single ``np.array`` call (the per-element numpy stores of a
        field-by-field fill cost more than the whole conversion at N=1)."""
        n = len(perceptions)
        if n == 0:
            return cls.zeros(0, robot)
        names, sensors = robot.joint_names, robot.force_sensors
        n_j, n_s, n_lm = len(names), len(sensors), len(LANDMARK_NAMES)
        zero3 = (0.0, 0.0, 0.0)
        time_s, game_time_s, play_mode, vision, ball_seen, line_count = [], [], [], [], [], []
        contact, seen, rows = [], [], []
        line_pol = np.zeros((n, MAX_LINES, 2, 3))
        lines_finite = True
        for i, p in enumerate(perceptions):
            time_s.append(p.time_s)
            gs = p.game_state
            if gs is None:
                game_time_s.append(0.0)
                play_mode.append(-1)
            else:
                game_time_s.append(gs.game_time_s)
                play_mode.append(PLAY_MODES.index(gs.play_mode) if gs.play_mode in PLAY_MODES else -1)
            row: list[float] = []
            ext = row.extend
            ext(zero3 if p.gyro_dps is None else p.gyro_dps)
            ext(zero3 if p.acc_mps2 is None else p.acc_mps2)
            jd = p.joints_deg
            ext([0.0 if (a := jd.get(name)) is None else a for name in names])
            fs, cs, fn = p.forces, [], []
            for name in sensors:
                fr = fs.get(name)
                contact.append(fr is not None)
                if fr is None:
                    cs.extend(zero3)
                    fn.extend(zero3)
                else:
                    cs.extend(fr.c_m)
                    fn.extend(fr.f_n)
            ext(cs)
            ext(fn)
            v = p.vision
            if v is None:
                vision.append(False)
                seen.extend([False] * n_lm)
                ext([0.0] * (3 * n_lm + 3))
                ball_seen.append(False)
                line_count.append(0)
            else:
                vision.append(True)
                objs = v.objects
                for name in LANDMARK_NAMES:
                    pol = objs.get(name)
                    seen.append(pol is not None)
                    ext(zero3 if pol is None else pol)
                ball = v.ball
                ball_seen.append(ball is not None)
                ext(zero3 if ball is None else ball)
                n_lines = min(len(v.lines), MAX_LINES)
                line_count.append(n_lines)
                if n_lines:
                    line_pol[i, :n_lines] = v.lines[:n_lines]
                    lines_finite = False  # checked below
            rows.append(row)
        width = 6 + n_j + 6 * n_s + 3 * n_lm + 3
        if any(len(r) != width for r in rows):
            raise ValueError("a perception vector has the wrong length")
        block = np.array(rows, np.float64)
        # nan in a message must not poison the estimates: treat as missing
        if not np.isfinite(block).all():
            np.nan_to_num(block, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        if not lines_finite and not np.isfinite(line_pol).all():
            np.nan_to_num(line_pol, copy=False, nan=0.0, posinf=0.0, neginf=0.0)

        def cols(a: int, b: int, shape: tuple[int, ...]) -> np.ndarray:
            out = block[:, a:b]
            return (out if n == 1 else out.copy()).reshape((n,) + shape)  # n == 1: disjoint contiguous views

        o_f = 6 + n_j
        o_lm = o_f + 6 * n_s
        return cls(
            time_s=np.array(time_s, np.float64), game_time_s=np.array(game_time_s, np.float64),
            play_mode=np.array(play_mode, np.int16), gyro_dps=cols(0, 3, (3,)), acc_mps2=cols(3, 6, (3,)),
            joint_deg=cols(6, o_f, (n_j,)), force_contact=np.array(contact, bool).reshape(n, n_s),
            force_c_m=cols(o_f, o_f + 3 * n_s, (n_s, 3)), force_f_n=cols(o_f + 3 * n_s, o_lm, (n_s, 3)),
            vision=np.array(vision, bool), landmark_seen=np.array(seen, bool).reshape(n, n_lm),
            landmark_pol=cols(o_lm, o_lm + 3 * n_lm, (n_lm, 3)), ball_seen=np.array(ball_seen, bool),
            ball_pol=cols(o_lm + 3 * n_lm, width, (3,)), line_count=np.array(line_count, np.int16), line_pol=line_pol,
        )
