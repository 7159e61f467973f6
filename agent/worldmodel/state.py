"""The world model's state: a dataclass of arrays with a leading batch axis N."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np


@dataclass
class WorldState:
    """Everything the world model knows about N robots after the last ``update``.

    Frames/units: positions in the team frame (m), headings in deg with 0 = facing +x
    and positive counter-clockwise (the heading of the torso's forward +y axis projected
    on the ground), IMU in the torso frame, joint angles deg, forces in the foot frame.
    Rates (``d_*``) are per second over the last simulation step(s) (normally 20 ms).
    """

    started: np.ndarray  # (N,) bool, a message was seen
    clock_s: np.ndarray  # (N,) expected simulator time of the last message (phase-locked)
    time_s: np.ndarray  # (N,)
    step_count: np.ndarray  # (N,) int64, cycles since the first message
    dt_s: np.ndarray  # (N,) length of the last step (0.02 unless cycles were missed)
    torso_rot: np.ndarray  # (N, 3, 3) torso -> team frame
    heading_valid: np.ndarray  # (N,) bool, yaw initialised from vision
    heading_deg: np.ndarray  # (N,)
    heading_rate_dps: np.ndarray  # (N,) world-z rate from the gyro
    tilt_deg: np.ndarray  # (N,) angle of the torso z axis from the vertical
    pos_xy_m: np.ndarray  # (N, 2) torso centre, team frame
    pos_valid: np.ndarray  # (N,) bool
    target_heading_deg: np.ndarray  # (N,) direction the behaviour wants to run in
    counter: np.ndarray  # (N,) int32, +1 per vision cycle; behaviours reset it
    z_m: np.ndarray  # (N,) torso centre height (ZPredictor)
    gyro_dps: np.ndarray  # (N, 3)
    acc_mps2: np.ndarray  # (N, 3)
    joint_deg: np.ndarray  # (N, J) robot.joint_names order
    force: np.ndarray  # (N, S, 6) per sensor (c xyz m, f xyz N); zeros without contact
    d_gyro_dps2: np.ndarray  # (N, 3) angular acceleration
    d_acc_mps3: np.ndarray  # (N, 3) jerk
    d_joint_dps: np.ndarray  # (N, J)
    d_force: np.ndarray  # (N, S, 6) (m/s, N/s)
    teleported: np.ndarray  # (N,) bool, a teleport was detected in this cycle
    landmarks_used: np.ndarray  # (N,) int, landmarks in the last vision fix
    vision_heading_deg: np.ndarray  # (N,) heading of the last vision fix (nan: none yet)

    @classmethod
    def zeros(cls, n: int, n_joints: int, n_sensors: int) -> "WorldState":
        f = np.zeros
        rot = np.broadcast_to(np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), (n, 3, 3)).copy()
        return cls(
            started=f(n, bool), clock_s=f(n), time_s=f(n), step_count=f(n, np.int64), dt_s=np.full(n, 0.02),
            torso_rot=rot, heading_valid=f(n, bool), heading_deg=f(n), heading_rate_dps=f(n), tilt_deg=f(n),
            pos_xy_m=f((n, 2)), pos_valid=f(n, bool), target_heading_deg=f(n), counter=f(n, np.int32),
            z_m=f(n), gyro_dps=f((n, 3)), acc_mps2=f((n, 3)), joint_deg=f((n, n_joints)),
            force=f((n, n_sensors, 6)), d_gyro_dps2=f((n, 3)), d_acc_mps3=f((n, 3)),
            d_joint_dps=f((n, n_joints)), d_force=f((n, n_sensors, 6)), teleported=f(n, bool),
            landmarks_used=f(n, np.int64), vision_heading_deg=np.full(n, np.nan),
        )

    @property
    def size(self) -> int:
        return int(self.started.shape[0])

    def copy(self) -> "WorldState":
        return replace(self, **{f.name: getattr(self, f.name).copy() for f in fields(self)})


def with_target(state: WorldState, target_heading_deg: np.ndarray | float) -> WorldState:
    """A state whose target direction is ``target_heading_deg`` (team frame, deg)."""
    return replace(state, target_heading_deg=np.broadcast_to(np.asarray(target_heading_deg, float), state.started.shape).copy())


def heading_to_point_deg(state: WorldState, point_xy_m: np.ndarray) -> np.ndarray:
    """Direction (N,) from the estimated torso position to team-frame points (N, 2) or (2,)."""
    d = np.asarray(point_xy_m, float) - state.pos_xy_m
    return np.degrees(np.arctan2(d[..., 1], d[..., 0]))


#: Within this distance (m) of its target the direction to it is ill-conditioned (a 0.2 m
#: sideways offset turns it by 4 deg at 3 m, 11 deg at 1 m, up to 180 deg as the robot passes
#: the point), so the aim is held (``aim_at_point``).
AIM_HOLD_WITHIN_M = 3.0


def aim_at_point(state: WorldState, point_xy_m: np.ndarray, hold: np.ndarray | bool = False,
                 hold_within_m: float = AIM_HOLD_WITHIN_M) -> WorldState:
    """A state aimed at team-frame points (N, 2) or (2,): the target direction is the direction
    to the point, except where ``hold`` or the robot is within ``hold_within_m`` of it, which
    keep the aim they had. A stop is trained with the direction it had at the hand-over (the
    orientation input stays near 0); re-aiming while it brakes past the point would swing that
    input by up to 180 deg."""
    d = np.asarray(point_xy_m, float) - state.pos_xy_m
    keep = np.asarray(hold, bool) | (np.hypot(d[..., 0], d[..., 1]) < hold_within_m)
    return with_target(state, np.where(keep, state.target_heading_deg, heading_to_point_deg(state, point_xy_m)))


def reset_counter(state: WorldState, mask: np.ndarray | bool = True) -> WorldState:
    """Counter set to 0 where ``mask`` (the behaviour does this when the robot is stopped)."""
    return replace(state, counter=np.where(mask, 0, state.counter).astype(np.int32))


def reset_robots(state: WorldState, mask: np.ndarray) -> WorldState:
    """Forget everything about the robots in ``mask`` (new episode / reconnect)."""
    fresh = WorldState.zeros(state.size, state.joint_deg.shape[1], state.force.shape[1])
    out = {}
    for f in fields(state):
        a, b = getattr(state, f.name), getattr(fresh, f.name)
        m = np.asarray(mask).reshape((-1,) + (1,) * (a.ndim - 1))
        out[f.name] = np.where(m, b, a)
    return WorldState(**out)
