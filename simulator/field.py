"""Field geometry of the RoboCup 3D soccer field (rcssserver3d 0.7.1).

World frame: origin at the centre spot on the ground, +z up, the left team defends
-x. Values from ``shared/docs/simspark-reference.md`` §4. Landmark positions come
from :data:`agent.robot.LANDMARKS` (not duplicated here). All arrays are read-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.robot import LANDMARKS

FIELD_LENGTH_M = 30.0
FIELD_WIDTH_M = 20.0
HALF_LENGTH_M = FIELD_LENGTH_M / 2
HALF_WIDTH_M = FIELD_WIDTH_M / 2
GOAL_WIDTH_M = 2.1
GOAL_DEPTH_M = 0.6
GOAL_HEIGHT_M = 0.8
PENALTY_LENGTH_M = 1.8
PENALTY_WIDTH_M = 3.9 + GOAL_WIDTH_M  # the field file adds the goal width: 6.0 m total
CENTRE_CIRCLE_RADIUS_M = 2.0  # = FreeKickDistance
FREE_KICK_DISTANCE_M = 2.0
FREE_KICK_MOVE_DIST_M = 2.2
KICK_REPEL_DIST_M = 0.5
GOAL_KICK_DIST_M = 1.0
BALL_RADIUS_M = 0.042
BALL_MASS_KG = 0.026
AGENT_RADIUS_M = 0.4  # torso height on init/beam and spacing unit of init positions


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


#: Landmark names in scene order (the ``landmark_pol`` axis of a PerceptionBatch).
LANDMARK_NAMES: tuple[str, ...] = tuple(LANDMARKS)
#: (8, 3) world positions of the landmarks, LANDMARK_NAMES order.
LANDMARK_POS_M: np.ndarray = _frozen(np.array([LANDMARKS[n] for n in LANDMARK_NAMES]))


def _line_segments() -> np.ndarray:
    """The 21 ``L`` segments in the server's scene order (§4.3), z = 0."""
    hl, hw, pl, pw = HALF_LENGTH_M, HALF_WIDTH_M, PENALTY_LENGTH_M, PENALTY_WIDTH_M / 2
    px = hl - pl
    segs = [
        ((0, -hw), (0, hw)),  # halfway line
        ((hl, -hw), (hl, hw)),  # right goal line
        ((-hl, -hw), (-hl, hw)),  # left goal line
        ((hl, hw), (-hl, hw)),  # side line +y
        ((hl, -hw), (-hl, -hw)),  # side line -y
        ((px, pw), (px, -pw)),  # right penalty area front
        ((px, pw), (hl, pw)),
        ((px, -pw), (hl, -pw)),
        ((-px, pw), (-px, -pw)),  # left penalty area front
        ((-px, pw), (-hl, pw)),
        ((-px, -pw), (-hl, -pw)),
    ]
    r = CENTRE_CIRCLE_RADIUS_M
    for k in range(10):  # centre ring: decagon chords from vertex k*36 deg to (k+1)*36 deg
        a0, a1 = math.radians(36 * k), math.radians(36 * (k + 1))
        segs.append(((r * math.cos(a0), r * math.sin(a0)), (r * math.cos(a1), r * math.sin(a1))))
    out = np.zeros((len(segs), 2, 3))
    out[:, :, :2] = np.array(segs, dtype=np.float64)
    return out


#: (21, 2, 3) begin/end points of the field lines, world frame, scene order.
LINE_SEGMENTS_M: np.ndarray = _frozen(_line_segments())
N_LINES = LINE_SEGMENTS_M.shape[0]


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle on the ground (closed); bounds in m, world frame."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Whether the point(s) (x, y), m, lie in the rectangle (elementwise)."""
        x, y = np.asarray(x), np.asarray(y)
        return (x >= self.x_min) & (x <= self.x_max) & (y >= self.y_min) & (y <= self.y_max)


#: Penalty areas as the rules use them (torso x, y).
LEFT_PENALTY_AREA = Rect(-HALF_LENGTH_M, -HALF_LENGTH_M + PENALTY_LENGTH_M, -PENALTY_WIDTH_M / 2, PENALTY_WIDTH_M / 2)
RIGHT_PENALTY_AREA = Rect(HALF_LENGTH_M - PENALTY_LENGTH_M, HALF_LENGTH_M, -PENALTY_WIDTH_M / 2, PENALTY_WIDTH_M / 2)
#: Goal boxes behind the goal lines (ground footprint; height GOAL_HEIGHT_M).
LEFT_GOAL_BOX = Rect(-HALF_LENGTH_M - GOAL_DEPTH_M, -HALF_LENGTH_M, -GOAL_WIDTH_M / 2, GOAL_WIDTH_M / 2)
RIGHT_GOAL_BOX = Rect(HALF_LENGTH_M, HALF_LENGTH_M + GOAL_DEPTH_M, -GOAL_WIDTH_M / 2, GOAL_WIDTH_M / 2)

#: The ball counts as on the field while |x| < this and |y| < BALL_IN_Y_M (ball completely over the line = out).
BALL_IN_X_M = HALF_LENGTH_M + BALL_RADIUS_M + 0.001
BALL_IN_Y_M = HALF_WIDTH_M + BALL_RADIUS_M + 0.001
#: Goal: ball centre beyond |x| = GOAL_LINE_BALL_X_M with the crossing point inside the mouth.
GOAL_LINE_BALL_X_M = HALF_LENGTH_M + BALL_RADIUS_M

#: Spots (world frame, ball centre).
CENTRE_SPOT_M: tuple[float, float, float] = (0.0, 0.0, BALL_RADIUS_M)
GOAL_KICK_X_M = HALF_LENGTH_M - GOAL_KICK_DIST_M  # +-14.0
CORNER_KICK_X_M = HALF_LENGTH_M - BALL_RADIUS_M  # +-14.958
CORNER_KICK_Y_M = (FIELD_WIDTH_M + GOAL_WIDTH_M) / 4 - BALL_RADIUS_M  # +-5.483 (server's "temporary" value)
KICK_IN_Y_M = HALF_WIDTH_M - BALL_RADIUS_M


def init_position_m(team_side: int, index: int) -> tuple[float, float, float]:
    """Torso position the server gives the ``index``-th (0-based) agent of a team at ``init`` (§4.6).

    ``team_side`` 0 = left (x < 0, faces +x), 1 = right (x > 0, faces -x). The first agent is at
    (-+14.2, 9.2, 0.4); each next one 1.2 m further in -y; below y = -10 the column wraps to
    y = 9.2 and moves 0.8 m towards the centre.
    """
    r = AGENT_RADIUS_M
    x = -HALF_LENGTH_M + 2 * r
    y = HALF_WIDTH_M - 2 * r
    for _ in range(index):
        y -= 3 * r
        if y < -HALF_WIDTH_M:
            y = HALF_WIDTH_M - 2 * r
            x += 2 * r
    return (x if team_side == 0 else -x, y, r)


def init_yaw_deg(team_side: int) -> float:
    """Torso RotZ angle at ``init``: -90 (left team faces +x), +90 (right team faces -x)."""
    return -90.0 if team_side == 0 else 90.0
