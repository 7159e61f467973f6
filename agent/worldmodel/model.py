"""The world model update: perception batch in, new ``WorldState`` out.

Orientation: a full torso->team rotation per robot. Every cycle it is propagated with
the gyro (torso frame, deg/s) and its tilt is pulled towards the accelerometer's
gravity direction (Mahony-style complementary filter, gain ``tilt_gain_per_s``, only
while |acc| is within ``acc_tolerance_mps2`` of g). On vision cycles the landmarks
(flags and goal posts), seen through the head (hj1 yaw, hj2 pitch, head centre from
the RobotSpec) give a 6-DoF fix (``localization.solve_fix``): a rotation correction,
applied with ``yaw_gain`` about the vertical and ``tilt_vision_gain`` about the
horizontal axes, and the torso position, low-passed with ``pos_gain``. The vision
tilt matters: with only the accelerometer the tilt is off by degrees while marching and
the yaw fix inherits ~1 deg errors. A fix that disagrees with the estimate by
more than ``teleport_yaw_deg`` or ``teleport_dist_m`` (well-conditioned fixes only)
is a teleport (trainer move, referee clearing, beam): the filters are reset to it.

Derivatives are backward differences of per-cycle values over the elapsed simulation
time (``dt_s``: 20 ms, more when cycles were missed; the step count comes from the
clock, tracked by a phase-locked expected time since the clock prints 2 decimals). The
orientation rate is not differenced (vision corrections would spike it): it is the
gyro's world-z component, i.e. the derivative of the gyro-propagated heading.

Inputs are match-legal only: ``PerceptionBatch`` has no mypos/myorien/ballpos.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.constants import CYCLE_S, DEG, GRAVITY_MPS2
from agent.perception import PerceptionBatch
from agent.robot import RobotSpec
from agent.worldmodel.kinematics import HeadGeometry
from agent.worldmodel.localization import LANDMARK_XYZ_M, landmark_vectors_from_transform, solve_fix
from agent.worldmodel.rotation import exp_so3, skew, tilt_from_gravity
from agent.worldmodel.state import WorldState
from agent.worldmodel.zpredictor import LegKinematicsZ, ZFeatures, ZPredictor


@dataclass(frozen=True)
class FilterGains:
    """Tuning of the orientation / position filters (documented in the module)."""

    tilt_gain_per_s: float = 1.0
    acc_tolerance_mps2: float = 2.0
    tilt_vision_gain: float = 0.3
    tilt_prior_deg: float = 3.0
    yaw_gain: float = 0.35
    yaw_gain_single: float = 0.1
    pos_gain: float = 0.5
    teleport_yaw_deg: float = 12.0
    teleport_dist_m: float = 0.7
    teleport_max_tilt_deg: float = 45.0
    max_fix_yaw_sigma_deg: float = 3.0


class WorldModel:
    """Constants derived from a ``RobotSpec`` plus the pure ``update`` function."""

    def __init__(self, robot: RobotSpec, z_predictor: ZPredictor | None = None, gains: FilterGains = FilterGains(),
                 team_side: str = "left") -> None:
        self.robot = robot
        self.head = HeadGeometry.from_robot(robot)
        self.z_predictor: ZPredictor = z_predictor if z_predictor is not None else LegKinematicsZ(robot)
        self.gains = gains
        self.landmark_xyz_m = LANDMARK_XYZ_M if team_side == "left" else LANDMARK_XYZ_M * np.array([-1.0, -1.0, 1.0])
        self.n_joints = len(robot.joint_names)
        self.n_sensors = len(robot.force_sensors)
        self._limits_for: FilterGains | None = None
        self._limits = (0.0, 0.0, 0.0)

    def _gain_limits(self) -> tuple[float, float, float]:
        """(max fix yaw sigma rad, teleport yaw rad, cos teleport max tilt) of ``self.gains``,
        recomputed only when the gains object changes."""
        g = self.gains
        if g is not self._limits_for:
            self._limits = (g.max_fix_yaw_sigma_deg * DEG, g.teleport_yaw_deg * DEG, np.cos(g.teleport_max_tilt_deg * DEG))
            self._limits_for = g
        return self._limits

    def initial_state(self, n: int) -> WorldState:
        return WorldState.zeros(n, self.n_joints, self.n_sensors)

    def update(self, state: WorldState, batch: PerceptionBatch) -> WorldState:
        """One cycle for all N robots; returns a new state (the input is not modified)."""
        g = self.gains
        max_yaw_sigma_rad, teleport_yaw_rad, cos_max_tilt = self._gain_limits()
        n = batch.size
        started = state.started
        all_started = bool(started.all())
        # cycles elapsed: the clock prints 2 decimals and drifts, so differences of 0.01 or
        # 0.03 occur without a missed cycle; a phase-locked expected clock disambiguates
        pred = state.clock_s
        steps = np.minimum(np.maximum(np.rint((batch.time_s - pred) / CYCLE_S), 1), 50)  # == np.clip(.., 1, 50)
        if not all_started:
            steps = np.where(started, steps, 1)
        steps = steps.astype(np.int64)
        advanced = pred + steps * CYCLE_S
        clock = advanced + 0.2 * (batch.time_s - advanced)
        steps_total = state.step_count + steps
        if not all_started:
            clock = np.where(started, clock, batch.time_s)
            steps_total = np.where(started, steps_total, 0)
        dt = steps * CYCLE_S

        gyro, acc, joints = batch.gyro_dps, batch.acc_mps2, batch.joint_deg
        force = np.concatenate([batch.force_c_m, batch.force_f_n], axis=-1)

        # --- orientation: gyro propagation + accelerometer tilt correction
        acc_norm = np.sqrt((acc * acc).sum(axis=1))
        acc_ok = np.abs(acc_norm - GRAVITY_MPS2) < g.acc_tolerance_mps2
        a_hat = acc / np.maximum(acc_norm, 1e-9)[:, None]
        rot = state.torso_rot
        up_est = rot[:, 2, :]
        err = (skew(a_hat) @ up_est[:, :, None])[..., 0] * acc_ok[:, None]
        w = gyro * DEG + g.tilt_gain_per_s * err
        rot = rot @ exp_so3(w * dt[:, None])
        if not all_started:  # first message: tilt from the accelerometer, heading 0
            fresh = tilt_from_gravity(np.where(acc_ok[:, None], acc, np.array([0.0, 0.0, 1.0])))
            rot = np.where(started[:, None, None], rot, fresh)

        # torso height from the propagated tilt (also the height prior of the visual fix)
        z = self.z_predictor.predict(ZFeatures(joints, rot, gyro, acc, batch.force_contact, batch.force_c_m, batch.force_f_n))
        heading_valid, pos_valid = state.heading_valid, state.pos_valid
        pos = state.pos_xy_m
        teleported = np.zeros(n, bool)
        landmarks_used, vision_heading = state.landmarks_used, state.vision_heading_deg

        # --- vision: orientation correction, position, teleport detection
        seen = batch.landmark_seen & batch.vision[:, None]
        if seen.any():
            u = landmark_vectors_from_transform(batch.landmark_pol, rot, self.head.transform(joints))
            fix = solve_fix(seen, u, pos, pos_valid, z, self.landmark_xyz_m, g.tilt_prior_deg * DEG)
            corr = fix.correction
            good = (fix.count > 0) & (fix.yaw_sigma_rad < max_yaw_sigma_rad) & np.isfinite(corr).all(axis=(1, 2))
            multi = good & (fix.count >= 2) & np.isfinite(fix.pos_sigma_m)
            fixed_rot = corr @ rot
            fixed_heading = np.arctan2(fixed_rot[:, 1, 1], fixed_rot[:, 0, 1])
            d_yaw = fixed_heading - np.arctan2(rot[:, 1, 1], rot[:, 0, 1])
            d_yaw = (d_yaw + np.pi) % (2 * np.pi) - np.pi
            d_pos = fix.pos_m[:, :2] - pos
            jump = np.hypot(d_pos[:, 0], d_pos[:, 1])
            upright = rot[:, 2, 2] > cos_max_tilt  # heading is ill-defined when lying
            tele = multi & heading_valid & ((upright & (np.abs(d_yaw) > teleport_yaw_rad)) | (pos_valid & (jump > g.teleport_dist_m)))
            full = multi & (~heading_valid | tele)
            # masks times finite gains: the values of the nested np.where, fewer calls
            k_yaw = multi * g.yaw_gain + (good & heading_valid & ~multi) * g.yaw_gain_single
            k_tilt = multi * g.tilt_vision_gain
            gain = np.empty((n, 3))
            gain[:, 0] = k_tilt
            gain[:, 1] = k_tilt
            gain[:, 2] = k_yaw
            phi = np.where(good[:, None], fix.correction_vec, 0.0)
            small = exp_so3(phi * gain) @ rot
            rot = np.where(full[:, None, None], fixed_rot, small)
            pgain = (full | (multi & ~pos_valid)) * 1.0 + (multi & ~full & pos_valid) * g.pos_gain
            pos = pos + pgain[:, None] * d_pos
            teleported = tele
            heading_valid = heading_valid | multi
            pos_valid = pos_valid | multi
            landmarks_used = np.where(batch.vision, fix.count, landmarks_used)
            vision_heading = np.where(good, np.degrees(fixed_heading), vision_heading)

        heading = np.degrees(np.arctan2(rot[:, 1, 1], rot[:, 0, 1]))
        heading_rate = (rot[:, 2, :] * gyro).sum(axis=1)
        tilt = np.degrees(np.arccos(np.minimum(np.maximum(rot[:, 2, 2], -1.0), 1.0)))

        inv_dt = (1.0 / dt if all_started else np.where(started, 1.0 / dt, 0.0))[:, None]
        return WorldState(
            started=np.ones(n, bool), clock_s=clock, time_s=batch.time_s.copy(), step_count=steps_total, dt_s=dt,
            torso_rot=rot, heading_valid=heading_valid, heading_deg=heading, heading_rate_dps=heading_rate,
            tilt_deg=tilt, pos_xy_m=pos, pos_valid=pos_valid, target_heading_deg=state.target_heading_deg,
            counter=(state.counter + batch.vision).astype(np.int32), z_m=z,
            gyro_dps=gyro.copy(), acc_mps2=acc.copy(), joint_deg=joints.copy(), force=force,
            d_gyro_dps2=(gyro - state.gyro_dps) * inv_dt,
            d_acc_mps3=(acc - state.acc_mps2) * inv_dt,
            d_joint_dps=(joints - state.joint_deg) * inv_dt,
            d_force=(force - state.force) * inv_dt[:, :, None],
            teleported=teleported, landmarks_used=landmarks_used, vision_heading_deg=vision_heading,
        )


def update(state: WorldState, batch: PerceptionBatch, model: WorldModel) -> WorldState:
    """Functional form of ``WorldModel.update``."""
    return model.update(state, batch)
