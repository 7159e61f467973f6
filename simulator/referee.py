"""The rcssserver3d 0.7.1 automatic referee, as small state-holding components.

The caller runs :meth:`Referee.update` once per cycle after the physics step with the
robots' torso positions and the ball; it returns :class:`Actions` (robot moves, ball
placement) for the caller to apply to the physics. Nothing here touches physics.

Teams are sides 0 = left (defends -x), 1 = right. Positions are world frame unless a
name says ``team`` frame. Source: ``shared/docs/simspark-reference.md`` §3.6, §4.6, §5.

Implemented: play modes and game clock (halves, GameOver), beaming rules (noise, clamp),
BeforeKickOff (ball held at the centre, opponents' half cleared), kick-off clearing,
kick-off / free-kick touch -> PlayOn, 15 s no-touch -> drop ball, goals (+3 s pause,
kick-off for the conceding team), ball out -> kick-in / goal kick / corner kick, the fall
("incapable") rule with 0.5 s lift and reposition, trainer commands, team composition.
Simplified (documented): goal detection is the analytic line-crossing test only; the
kick-off-goal legality, double touch, illegal defence, touching and charging rules and
the free-kick opponents' 2 m clearing and the goal-kick "ball left the penalty area"
condition are not implemented; the ball-out team decision
uses the last touching team given by the caller.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from agent.perception import PLAY_MODES
from agent.team import MAX_PER_TYPE, MAX_PLAYERS, MAX_TWO_MOST_USED, MIN_TYPES
from simulator import field as fld

log = logging.getLogger(__name__)

LEFT, RIGHT = 0, 1
BEAM_MODES = frozenset({"BeforeKickOff", "Goal_Left", "Goal_Right"})
PAUSED_MODES = frozenset({"BeforeKickOff", "Goal_Left", "Goal_Right"})
CLOCK_STOPPED_MODES = frozenset({"BeforeKickOff", "GameOver"})
_SUFFIX = ("Left", "Right")
_SUFFIX_LC = ("left", "right")


@dataclass(frozen=True)
class RuleConfig:
    """Rule parameters (naosoccersim.rb values)."""

    cycle_s: float = 0.02
    half_time_s: float = 300.0
    goal_pause_s: float = 3.0
    kick_in_pause_s: float = 1.0
    drop_ball_time_s: float = 15.0
    beam_noise_xy_m: float = 0.05
    beam_noise_deg: float = 10.0
    start_any_field_position: bool = False
    free_kick_move_dist_m: float = fld.FREE_KICK_MOVE_DIST_M
    centre_circle_radius_m: float = fld.CENTRE_CIRCLE_RADIUS_M
    not_standing_z_m: float = 0.25
    ground_z_m: float = 0.15
    not_standing_max_s: float = 30.0
    ground_max_s: float = 15.0
    goalie_not_standing_max_s: float = 60.0
    goalie_ground_max_s: float = 30.0
    standing_reset_s: float = 0.5
    foul_hold_s: float = 0.5
    body_half_extent_m: float = 0.1  # bounding-rect half size around the torso when none is given


# ----------------------------------------------------------------------------- beam, composition


def beam_allowed(play_mode: str) -> bool:
    """Beam is executed only in BeforeKickOff and Goal_Left/Goal_Right."""
    return play_mode in BEAM_MODES


def apply_beam_noise(
    x_m: float, y_m: float, deg: float, rng: np.random.Generator, cfg: RuleConfig = RuleConfig()
) -> tuple[float, float, float]:
    """Beam target (team frame) after the server's noise U(±0.05 m), U(±10°) and clamp."""
    x = x_m + rng.uniform(-1.0, 1.0) * cfg.beam_noise_xy_m
    y = y_m + rng.uniform(-1.0, 1.0) * cfg.beam_noise_xy_m
    a = deg + rng.uniform(-1.0, 1.0) * cfg.beam_noise_deg
    if not cfg.start_any_field_position:
        x, y = clamp_beam(x, y)
    return x, y, a


def clamp_beam(x_m: float, y_m: float) -> tuple[float, float]:
    """x in [-15, 0], y in [-10, 10] (team frame)."""
    return (min(max(x_m, -fld.HALF_LENGTH_M), 0.0), min(max(y_m, -fld.HALF_WIDTH_M), fld.HALF_WIDTH_M))


def team_to_world(x_m: float, y_m: float, deg: float, side: int) -> tuple[float, float, float]:
    """Team-frame beam pose -> world (x, y, torso RotZ angle in deg: -90 faces +x)."""
    if side == LEFT:
        return x_m, y_m, deg - 90.0
    return -x_m, -y_m, deg + 90.0


#: Team composition limits (§1.6): one definition, the agent's team launcher's.
MAX_ROBOTS_OF_ONE_TYPE = MAX_PER_TYPE
MIN_ROBOT_TYPES = MIN_TYPES
MAX_SUM_TWO_TYPES = MAX_TWO_MOST_USED


def check_team_composition(types: Sequence[int]) -> str | None:
    """Error message if a full team's robot types break the limits (§1.6), else None.

    Limits: at most 11 players, at most 7 of one type, at least 3 different types, at most 9
    in the two most used types. The server checks at each ``init``; with fewer than 11
    players only the "at most" limits and the reachability of 3 types are enforced.
    """
    if len(types) > MAX_PLAYERS:
        return f"{len(types)} players, at most {MAX_PLAYERS} allowed"
    if any(t not in range(5) for t in types):
        return f"unknown robot type in {list(types)}"
    counts = sorted(Counter(types).values(), reverse=True)
    if counts and counts[0] > MAX_ROBOTS_OF_ONE_TYPE:
        return f"{counts[0]} robots of one type, at most {MAX_ROBOTS_OF_ONE_TYPE}"
    if sum(counts[:2]) > MAX_SUM_TWO_TYPES:
        return f"{sum(counts[:2])} robots in the two most used types, at most {MAX_SUM_TWO_TYPES}"
    missing = max(0, MIN_ROBOT_TYPES - len(counts))
    if missing > MAX_PLAYERS - len(types):
        return f"{len(counts)} robot types used, at least {MIN_ROBOT_TYPES} required"
    return None


# ----------------------------------------------------------------------------- state


@dataclass
class GameState:
    """Play mode, game clock and score. ``mode_elapsed_s`` counts simulated time in the mode."""

    play_mode: str = "BeforeKickOff"
    game_time_s: float = 0.0
    half: int = 1
    score: list[int] = field(default_factory=lambda: [0, 0])
    mode_elapsed_s: float = 0.0
    kickoffs_this_half: int = 0

    @property
    def play_mode_index(self) -> int:
        return PLAY_MODES.index(self.play_mode)

    def set_mode(self, mode: str) -> None:
        if mode not in PLAY_MODES:
            raise ValueError(f"unknown play mode {mode!r}")
        if mode != self.play_mode:
            log.debug("play mode %s -> %s at t=%.2f", self.play_mode, mode, self.game_time_s)
        self.play_mode = mode
        self.mode_elapsed_s = 0.0

    def tick(self, cfg: RuleConfig) -> None:
        """Advance one cycle: clock (not in BeforeKickOff/GameOver), half time, game over."""
        self.mode_elapsed_s += cfg.cycle_s
        if self.play_mode in CLOCK_STOPPED_MODES:
            return
        self.game_time_s += cfg.cycle_s
        if self.half == 1 and self.game_time_s >= cfg.half_time_s - 1e-9:
            self.half = 2
            self.kickoffs_this_half = 0
            self.set_mode("BeforeKickOff")
        elif self.half == 2 and self.game_time_s >= 2 * cfg.half_time_s - 1e-9:
            self.set_mode("GameOver")


@dataclass(frozen=True)
class RobotMove:
    """Move robot ``index`` so its torso centre is at ``pos_m`` (world); pose kept, velocities zeroed."""

    index: int
    pos_m: tuple[float, float, float]
    reason: str


@dataclass
class Actions:
    """What the caller applies to the physics after :meth:`Referee.update`."""

    robot_moves: list[RobotMove] = field(default_factory=list)
    ball_pos_m: tuple[float, float, float] | None = None  # place ball here, zero velocity
    events: list[str] = field(default_factory=list)


class FallRule:
    """The "incapable" counters per (side, unum) and the lift-and-reposition enforcement."""

    def __init__(self, cfg: RuleConfig) -> None:
        self.cfg = cfg
        self.not_standing = np.zeros((2, 12), np.int64)
        self.ground = np.zeros((2, 12), np.int64)
        self.standing = np.zeros((2, 12), np.int64)
        self.hold = np.full((2, 12), -1, np.int64)  # cycles lifted so far, -1 = not fouled

    def reset(self, side: int | None = None, unum: int | None = None) -> None:
        sel = (slice(None) if side is None else side, slice(None) if unum is None else unum)
        self.not_standing[sel] = 0
        self.ground[sel] = 0
        self.standing[sel] = int(5 / self.cfg.cycle_s)  # server: "has been standing for some time"

    def update(self, torso_pos_m: np.ndarray, side: np.ndarray, unum: np.ndarray) -> np.ndarray:
        """Update counters; returns a bool (R,) of robots committing the foul now."""
        c = self.cfg
        z, inside = torso_pos_m[:, 2], np.abs(torso_pos_m[:, 1]) < fld.HALF_WIDTH_M + 0.1
        low, very_low, up = (z < c.not_standing_z_m) & inside, (z < c.ground_z_m) & inside, z >= c.not_standing_z_m
        ns, gr, st = self.not_standing, self.ground, self.standing
        ns[side[low], unum[low]] += 1
        st[side[low], unum[low]] = 0
        gr[side[very_low], unum[very_low]] += 1
        st[side[up], unum[up]] += 1
        gr[side[up], unum[up]] = 0
        reset = st[side, unum] > round(c.standing_reset_s / c.cycle_s)
        ns[side[reset], unum[reset]] = 0
        goalie = unum == 1
        max_ground = np.where(goalie, c.goalie_ground_max_s, c.ground_max_s) / c.cycle_s
        max_ns = np.where(goalie, c.goalie_not_standing_max_s, c.not_standing_max_s) / c.cycle_s
        foul = (gr[side, unum] > max_ground) | (ns[side, unum] > max_ns)
        return foul & (self.hold[side, unum] < 0)

    def enforce(
        self, foul: np.ndarray, torso_pos_m: np.ndarray, side: np.ndarray, unum: np.ndarray, ball_y_m: float
    ) -> list[RobotMove]:
        """Lift fouled robots for 0.5 s (z = 1.0 + 0.01·k), then put them beside the side line."""
        moves = []
        hold_cycles = round(self.cfg.foul_hold_s / self.cfg.cycle_s)
        for i in np.nonzero(foul)[0]:
            self.hold[side[i], unum[i]] = 0
        for i in range(len(side)):
            s, u = int(side[i]), int(unum[i])
            k = self.hold[s, u]
            if k < 0:
                continue
            x, y = float(torso_pos_m[i, 0]), float(torso_pos_m[i, 1])
            if k < hold_cycles:
                moves.append(RobotMove(i, (x, y, 1.0 + 0.01 * k), "foul hold"))
                self.hold[s, u] = k + 1
            else:
                moves.append(RobotMove(i, reposition_outside_m(s, u, ball_y_m), "incapable"))
                self.hold[s, u] = -1
                self.reset(s, u)
        return moves


def reposition_outside_m(side: int, unum: int, ball_y_m: float, z_m: float = fld.AGENT_RADIUS_M) -> tuple[float, float, float]:
    """Foul reposition spot: (xFac·(7 − unum), ±10.5) on the side line away from the ball."""
    x_fac = -0.6 if side == LEFT else 0.6
    y = -(fld.HALF_WIDTH_M + 0.5) if ball_y_m >= 0 else fld.HALF_WIDTH_M + 0.5
    return (x_fac * (7 - unum), y, z_m)


# ----------------------------------------------------------------------------- referee


class Referee:
    """One match's rules. Call :meth:`update` once per cycle after physics."""

    def __init__(self, rng: np.random.Generator, cfg: RuleConfig = RuleConfig()) -> None:
        self.cfg = cfg
        self.rng = rng
        self.state = GameState()
        self.fall = FallRule(cfg)
        self.last_touch_side: int | None = None
        self._prev_ball: np.ndarray | None = None
        self._pending_ball: tuple[float, float, float] | None = None
        self._drop_clear = False

    # ---- trainer commands -------------------------------------------------
    def set_play_mode(self, mode: str) -> None:
        """``(playMode M)``."""
        self.state.set_mode(mode)

    def kick_off(self, team: str) -> None:
        """``(kickOff Left|Right|None)``: ball to the centre, KickOff_<team>."""
        if team == "None":
            if self.state.kickoffs_this_half == 0:
                side = LEFT if self.state.half == 1 else RIGHT
            else:
                side = int(self.rng.integers(2))
        else:
            side = _SUFFIX.index(team)
        self.state.kickoffs_this_half += 1
        self.state.set_mode(f"KickOff_{_SUFFIX[side]}")
        self._pending_ball = fld.CENTRE_SPOT_M

    def drop_ball(self, ball_pos_m: Sequence[float]) -> None:
        """``(dropBall)``: ball at its spot (out of the penalty areas, inside the side lines), PlayOn.

        Players within 2 m are cleared in the next :meth:`update`.
        """
        x, y = float(ball_pos_m[0]), float(ball_pos_m[1])
        y = min(max(y, -fld.KICK_IN_Y_M), fld.KICK_IN_Y_M)
        for area in (fld.LEFT_PENALTY_AREA, fld.RIGHT_PENALTY_AREA):
            if area.contains(x, y):
                x = area.x_max if x < 0 else area.x_min
                y = area.y_max if y >= 0 else area.y_min
        self._pending_ball = (x, y, fld.BALL_RADIUS_M)
        self._drop_clear = True
        self.state.set_mode("PlayOn")

    def set_time(self, t_s: float) -> None:
        """``(time T)``; ignored if negative."""
        if t_s >= 0:
            self.state.game_time_s = float(t_s)

    def set_score(self, left: int, right: int) -> None:
        """``(score (left L) (right R))``; ignored if negative."""
        if left >= 0 and right >= 0:
            self.state.score = [int(left), int(right)]

    # ---- per-cycle update ---------------------------------------------------
    def update(
        self,
        torso_pos_m: np.ndarray,
        side: np.ndarray,
        unum: np.ndarray,
        ball_pos_m: Sequence[float],
        ball_touch: np.ndarray | None = None,
        body_rect_m: np.ndarray | None = None,
    ) -> Actions:
        """Apply one cycle of rules.

        ``torso_pos_m`` (R, 3), ``side`` (R,) 0/1, ``unum`` (R,) 1..11, ``ball_pos_m`` (3,),
        ``ball_touch`` (R,) robots touching the ball this cycle, ``body_rect_m`` (R, 4)
        x_min, x_max, y_min, y_max of each robot's body (default torso ± body_half_extent_m).
        """
        cfg, st = self.cfg, self.state
        pos = np.asarray(torso_pos_m, dtype=np.float64).reshape(-1, 3)
        side = np.asarray(side, dtype=np.int64)
        unum = np.asarray(unum, dtype=np.int64)
        ball = np.asarray(ball_pos_m, dtype=np.float64)
        touch = np.zeros(len(pos), bool) if ball_touch is None else np.asarray(ball_touch, bool)
        if body_rect_m is None:
            e = cfg.body_half_extent_m
            rect = np.stack([pos[:, 0] - e, pos[:, 0] + e, pos[:, 1] - e, pos[:, 1] + e], axis=1)
        else:
            rect = np.asarray(body_rect_m, dtype=np.float64)
        act = Actions()
        if self._pending_ball is not None:
            act.ball_pos_m = self._pending_ball
            ball = np.array(self._pending_ball)
            self._pending_ball = None
            self._prev_ball = None
        if touch.any():
            self.last_touch_side = int(side[np.nonzero(touch)[0][-1]])
        if self._drop_clear:
            act.robot_moves += self._clear_circle(pos, side, np.arange(len(pos)), ball, cfg.centre_circle_radius_m)
            self._drop_clear = False

        mode = st.play_mode
        if mode == "BeforeKickOff":
            act.ball_pos_m = fld.CENTRE_SPOT_M
            if not cfg.start_any_field_position:
                act.robot_moves += self._clear_opponent_half(pos, side, rect, keep_circle=False)
        elif mode.startswith("KickOff_"):
            kicker = _SUFFIX.index(mode.split("_")[1])
            if not cfg.start_any_field_position:
                act.robot_moves += self._kick_off_clearing(pos, side, rect, kicker)
            if touch.any():
                st.set_mode("PlayOn")
            elif st.mode_elapsed_s >= cfg.drop_ball_time_s - 1e-9:
                self.drop_ball(ball)
                act.events.append("drop ball (kick-off timeout)")
        elif mode in ("Goal_Left", "Goal_Right"):
            scorer = LEFT if mode == "Goal_Left" else RIGHT
            if not cfg.start_any_field_position:
                act.robot_moves += self._kick_off_clearing(pos, side, rect, 1 - scorer)
            if st.mode_elapsed_s >= cfg.goal_pause_s - 1e-9:
                self.kick_off(_SUFFIX[1 - scorer])
                act.ball_pos_m = fld.CENTRE_SPOT_M
                self._pending_ball = None
        elif _is_set_piece(mode):
            if touch.any() and st.mode_elapsed_s > cfg.kick_in_pause_s + 0.03 + 1e-9:
                st.set_mode("PlayOn")
            elif st.mode_elapsed_s >= cfg.drop_ball_time_s - 1e-9:
                self.drop_ball(ball)
                act.events.append("drop ball (set-piece timeout)")
        if st.play_mode not in PAUSED_MODES and st.play_mode != "GameOver" and act.ball_pos_m is None:
            self._check_ball(ball, act)

        # fall rule
        if st.play_mode in PAUSED_MODES:
            self.fall.reset()
        elif len(pos):
            foul = self.fall.update(pos, side, unum)
            act.robot_moves += self.fall.enforce(foul, pos, side, unum, float(ball[1]))

        self._prev_ball = ball.copy()
        st.tick(cfg)
        return act

    # ---- helpers ------------------------------------------------------------
    def _check_ball(self, ball: np.ndarray, act: Actions) -> None:
        prev = self._prev_ball
        x, y, z = ball
        if abs(x) > fld.GOAL_LINE_BALL_X_M:
            cross_y, cross_z = y, z
            if prev is not None and abs(prev[0]) <= fld.GOAL_LINE_BALL_X_M and prev[0] != x:
                t = (np.sign(x) * fld.GOAL_LINE_BALL_X_M - prev[0]) / (x - prev[0])
                cross_y, cross_z = prev[1] + t * (y - prev[1]), prev[2] + t * (z - prev[2])
            if abs(cross_y) < fld.GOAL_WIDTH_M / 2 and cross_z < fld.GOAL_HEIGHT_M:
                scorer = LEFT if x > 0 else RIGHT
                self.state.score[scorer] += 1
                self.state.set_mode(f"Goal_{_SUFFIX[scorer]}")
                act.events.append(f"goal {_SUFFIX_LC[scorer]}")
                return
        if abs(y) >= fld.BALL_IN_Y_M:
            taker = RIGHT if self.last_touch_side == LEFT else LEFT
            if self.last_touch_side is None:
                taker = LEFT if x > 0 else RIGHT
            self.state.set_mode(f"KickIn_{_SUFFIX[taker]}")
            bx = min(max(x, -fld.HALF_LENGTH_M), fld.HALF_LENGTH_M)
            self._pending_ball = (bx, float(np.sign(y)) * fld.KICK_IN_Y_M, fld.BALL_RADIUS_M)
            act.events.append("ball out (side line)")
        elif abs(x) >= fld.BALL_IN_X_M:
            defender = LEFT if x < 0 else RIGHT
            if self.last_touch_side == defender:  # defenders touched last: corner for the attackers
                att = 1 - defender
                self.state.set_mode(f"corner_kick_{_SUFFIX_LC[att]}")
                self._pending_ball = (np.sign(x) * fld.CORNER_KICK_X_M, np.sign(y or 1.0) * fld.CORNER_KICK_Y_M, fld.BALL_RADIUS_M)
            else:
                self.state.set_mode(f"goal_kick_{_SUFFIX_LC[defender]}")
                self._pending_ball = (np.sign(x) * fld.GOAL_KICK_X_M, 0.0, fld.BALL_RADIUS_M)
            act.events.append("ball out (goal line)")

    def _clear_opponent_half(
        self, pos: np.ndarray, side: np.ndarray, rect: np.ndarray, keep_circle: bool, only_side: int | None = None
    ) -> list[RobotMove]:
        """Move robots whose body reaches into the opponents' half to x = ∓U(d, 2d)."""
        d = self.cfg.free_kick_move_dist_m
        moves = []
        for i in range(len(pos)):
            s = int(side[i])
            if only_side is not None and s != only_side:
                continue
            reaches = rect[i, 1] > 0.0 if s == LEFT else rect[i, 0] < 0.0
            if not reaches:
                continue
            if keep_circle and _rect_in_circle(rect[i], self.cfg.centre_circle_radius_m):
                continue
            u = float(self.rng.uniform(d, 2 * d))
            moves.append(RobotMove(i, (-u if s == LEFT else u, float(pos[i, 1]), float(pos[i, 2])), "own half"))
        return moves

    def _kick_off_clearing(self, pos: np.ndarray, side: np.ndarray, rect: np.ndarray, kicker: int) -> list[RobotMove]:
        """Defenders out of the kicker's half and the centre circle; kickers back unless inside the circle."""
        moves = self._clear_opponent_half(pos, side, rect, keep_circle=True, only_side=kicker)
        defenders = np.nonzero(side != kicker)[0]
        moved = {m.index for m in moves}
        moves += self._clear_opponent_half(pos, side, rect, keep_circle=False, only_side=1 - kicker)
        moved |= {m.index for m in moves}
        rest = np.array([i for i in defenders if i not in moved], dtype=np.int64)
        moves += self._clear_circle(pos, side, rest, np.zeros(3), self.cfg.centre_circle_radius_m)
        return moves

    def _clear_circle(
        self, pos: np.ndarray, side: np.ndarray, idx: np.ndarray, centre: np.ndarray, radius_m: float
    ) -> list[RobotMove]:
        """Robots ``idx`` within ``radius_m`` of ``centre`` -> x = centre ∓ U(2.2, 4.2) towards their own goal."""
        moves = []
        for i in idx:
            if np.hypot(pos[i, 0] - centre[0], pos[i, 1] - centre[1]) >= radius_m:
                continue
            dist = float(self.rng.uniform(self.cfg.free_kick_move_dist_m, self.cfg.free_kick_move_dist_m + 2.0))
            x, y = float(centre[0]), float(pos[i, 1])
            if side[i] == LEFT:
                x_new = x - dist
            else:
                x_new = x + dist
            if abs(x_new) > fld.HALF_LENGTH_M:  # would leave the field: move sideways instead
                x_new = float(pos[i, 0])
                y = float(centre[1]) + dist if centre[1] < 0 else float(centre[1]) - dist
            moves.append(RobotMove(int(i), (x_new, y, float(pos[i, 2])), "keep distance"))
        return moves


def _rect_in_circle(rect: np.ndarray, radius_m: float) -> bool:
    xs, ys = rect[:2], rect[2:]
    return bool(all(np.hypot(x, y) <= radius_m for x in xs for y in ys))


def _is_set_piece(mode: str) -> bool:
    return mode.startswith(("KickIn_", "corner_kick_", "goal_kick_", "free_kick_", "direct_free_kick_"))
