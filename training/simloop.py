"""The agent-in-the-loop simulation of N independent robots: one call = one policy step.

``SimBatch`` couples, for N robots of one type,

* the batched simulator (``simulator.world.World``, independent robots, PlayOn),
* the agent's own world model (``agent.worldmodel.WorldModel``, match-legal input only),
* the agent's action mapping (``agent.action.TargetHold``: targets held, speeds
  recomputed every cycle, head keep-alive) and observation (``agent.observation``),

with the real server's timing (``shared/docs/simspark-reference.md`` §3.2): the reply
to the perception generated after physics step k is first used by physics step k+2
(``ACTION_DELAY_CYCLES = 1`` step runs with the previous reply in between), plus an
optional per-robot extra latency. The policy acts on vision cycles, i.e. every third
cycle, so one ``step_policy`` is three server cycles and ends on a vision perception.

Domain randomisation (``training.config.RandomizationConfig``) is applied here: on the
perception (sensor noise, joint calibration offsets, lost vision), on the command path
(extra latency, lower motor speed limits), on the placement (beam noise, heading) and on
the MuJoCo model / World of each robot (masses, centre-of-mass offsets, motor torque
limits, friction); see ``unsupported_randomization`` for the caveats.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Callable

import mujoco
import numpy as np

from agent.action import DEFAULT_K, TargetHold
from agent.constants import GRAVITY_MPS2
from agent.observation import OBS_LAYOUT_VERSION, build_observation, observation_size
from agent.perception import PLAY_MODES, PerceptionBatch
from agent.robot import RobotSpec, nao
from agent.protocol.rounding import round_like_text
from agent.worldmodel import WorldModel, WorldState, ZPredictor
from agent.worldmodel.state import reset_robots
from simulator.physics_config import DEFAULT_PHYSICS, PhysicsConfig, config_hash
from simulator.placement import PLACE_CLEARANCE_M, place_standing, standing_torso_z_m
from simulator.world import World
from training.config import RandomizationConfig

log = logging.getLogger(__name__)

#: Server cycles per policy step (vision period, paper §3.3).
CONTROL_PERIOD_CYCLES = 3
#: Physics steps run with the previous reply between a perception and its reply (§3.2).
ACTION_DELAY_CYCLES = 1
#: One unit of the server's 2-decimal printing (sensor noise is given in these).
QUANTUM = 0.01
#: Decimals of the joint speeds in the agent's command text (``agent.protocol.joint_speed_command``).
SPEED_DECIMALS = 4

__all__ = ["ACTION_DELAY_CYCLES", "CONTROL_PERIOD_CYCLES", "PLACE_CLEARANCE_M", "QUANTUM", "SPEED_DECIMALS", "SimBatch",
           "merge_states", "standing_torso_z_m", "unsupported_randomization"]


def merge_states(mask: np.ndarray, new: WorldState, old: WorldState) -> WorldState:
    """Rows of ``new`` where ``mask``, of ``old`` elsewhere."""
    out = {}
    for name in old.__dataclass_fields__:
        a, b = getattr(new, name), getattr(old, name)
        m = np.asarray(mask).reshape((-1,) + (1,) * (a.ndim - 1))
        out[name] = np.where(m, a, b)
    return WorldState(**out)


def unsupported_randomization(rand: RandomizationConfig) -> list[str]:
    """Fields of ``rand`` that are set but have no effect in this simulator.

    Every field is implemented (docs/training.md has the table). Caveats: friction
    randomises only the sliding coefficient of the robot-floor pairs (not the ODE-style
    slip), and joint offsets are calibration offsets of the readings, not of the motors.
    """
    return []


class SimBatch:
    """N robots of one type, each in its own (non-interacting) world, agent in the loop.

    ``reset_rows(mask, x, y, facing, pose)`` places robots (beam semantics: upright,
    velocities zeroed, joints set to ``pose``) and gives them a fresh world model fed
    with the perception of the placed robot at rest; ``step_policy(x)`` runs three
    cycles with the policy output ``x`` (N, B) in [-1, 1]; ``observation(counter)``
    is the (N, D) float32 policy input. Ground truth is ``self.world``'s.
    """

    def __init__(
        self,
        robot_type: int,
        n: int,
        seed: int = 0,
        rand: RandomizationConfig = RandomizationConfig(),
        z_predictor: ZPredictor | None = None,
        physics: PhysicsConfig = DEFAULT_PHYSICS,
        k: float = DEFAULT_K,
        vision_noise: bool = True,
    ) -> None:
        self.robot: RobotSpec = nao(robot_type)
        self.n = int(n)
        self.rand = rand
        self.rng = np.random.default_rng(seed)
        self.world = World([robot_type] * self.n, independent=True, seed=seed, config=physics, vision_noise=vision_noise)
        self.world.play_mode[:] = PLAY_MODES.index("PlayOn")
        self.physics_hash = config_hash(physics)
        self.wm = WorldModel(self.robot, z_predictor=z_predictor)
        self.state = self.wm.initial_state(self.n)
        self.hold = TargetHold(self.robot, self.n, k=k, hold_cycles=CONTROL_PERIOD_CYCLES)
        self.n_joints = len(self.robot.joint_names)
        self.body_idx = np.array([self.robot.joint_names.index(j) for j in self.robot.body_joint_names])
        self.obs_dim = observation_size(self.robot)
        self.act_dim = len(self.robot.body_joint_names)
        self.orientation_bias_deg = 0.0
        max_delay = ACTION_DELAY_CYCLES + max(0, int(rand.extra_latency_cycles))
        self._hist = np.zeros((max_delay + 1, self.n, self.n_joints))  # [0] = newest reply
        self.delay = np.full(self.n, ACTION_DELAY_CYCLES, np.int64)
        self.joint_offset_deg = np.zeros((self.n, self.n_joints))
        self.speed_scale = np.ones(self.n)
        self._rows = np.arange(self.n)
        self._model_defaults = self._capture_model_defaults()
        self._torque0 = np.array(self.world.torque_limit_nm, copy=True)
        if rand.friction_scale > 0:
            # MuJoCo mixes friction by max: with the floor at 0 the robot geom's own value is the pair's
            m = self.world.model
            m.geom_friction[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor"), 0] = 0.0
        self.cycle_count = 0
        self._standing_z: dict[bytes, float] = {}  # torso height that rests a pose on its soles

    # ------------------------------------------------------------------ randomisation
    def _capture_model_defaults(self) -> dict[str, np.ndarray]:
        m = self.world.model
        bodies = [[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"r{i}/{b.name}") for b in self.robot.bodies] for i in range(self.n)]
        geoms = [[g for g in range(m.ngeom) if m.geom_bodyid[g] in set(row)] for row in bodies]
        self._bodies, self._geoms = bodies, geoms
        return {
            "body_mass": m.body_mass.copy(),
            "body_inertia": m.body_inertia.copy(),
            "body_ipos": m.body_ipos.copy(),
            "geom_friction": m.geom_friction.copy(),
        }

    def _randomize_physics(self, i: int) -> None:
        """Draw robot ``i``'s masses, COM offsets, torque limits and friction (model arrays)."""
        r, m, d0, g = self.rand, self.world.model, self._model_defaults, self.rng
        b = np.array(self._bodies[i])
        if r.mass_scale > 0:
            s = 1.0 + g.uniform(-r.mass_scale, r.mass_scale, b.size)
            m.body_mass[b] = d0["body_mass"][b] * s
            m.body_inertia[b] = d0["body_inertia"][b] * s[:, None]
        if r.com_offset_m > 0:
            m.body_ipos[b] = d0["body_ipos"][b] + g.uniform(-r.com_offset_m, r.com_offset_m, (b.size, 3))
            # MuJoCo skips body_ipos for bodies compiled with the COM at the frame origin
            # ("sameframe"): without this the offset would be silently ignored
            m.body_sameframe[b] = 0
        if r.motor_torque_scale > 0:  # the World's per-motor limit (ODE FMax), N*m
            self.world.torque_limit_nm[i] = self._torque0[i] * (1.0 + g.uniform(-r.motor_torque_scale, r.motor_torque_scale, self.n_joints))
        if r.friction_scale > 0:  # robot-floor sliding friction (max-mixed with the floor's, set to 0)
            geo = np.array(self._geoms[i])
            m.geom_friction[geo, 0] = d0["geom_friction"][geo, 0] * (1.0 + g.uniform(-r.friction_scale, r.friction_scale))
        if r.motor_speed_scale > 0:
            self.speed_scale[i] = 1.0 - g.uniform(0.0, r.motor_speed_scale)
        if r.joint_offset_deg > 0:
            self.joint_offset_deg[i] = g.uniform(-r.joint_offset_deg, r.joint_offset_deg, self.n_joints)
        if r.extra_latency_cycles > 0:
            self.delay[i] = ACTION_DELAY_CYCLES + g.integers(0, r.extra_latency_cycles + 1)

    def _corrupt(self, p: PerceptionBatch) -> PerceptionBatch:
        """Apply the sensor-side randomisation to a perception (in place)."""
        r, g = self.rand, self.rng
        no_contact = ~p.force_contact
        p.force_f_n[no_contact] = 0.0  # a diverged-and-replaced robot may carry stale NaNs here
        p.force_c_m[no_contact] = 0.0
        if r.joint_offset_deg > 0:
            p.joint_deg += self.joint_offset_deg
        if r.sensor_noise > 0:
            s = r.sensor_noise * QUANTUM
            p.gyro_dps += g.normal(0.0, s * 100.0, p.gyro_dps.shape)  # deg/s: 1 quantum = 1 deg/s
            p.acc_mps2 += g.normal(0.0, s * 10.0, p.acc_mps2.shape)
            p.joint_deg += g.normal(0.0, s * 10.0, p.joint_deg.shape)
        if r.vision_drop_prob > 0 and p.vision.any():
            lost = p.vision & (g.random(self.n) < r.vision_drop_prob)
            p.vision[lost] = False
            p.landmark_seen[lost] = False
            p.ball_seen[lost] = False
            p.line_count[lost] = 0
        return p

    # ------------------------------------------------------------------ placement
    def reset_rows(self, mask: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, facing_deg: np.ndarray, pose_deg: np.ndarray) -> None:
        """Place the robots in ``mask`` standing in ``pose_deg`` ((J,) or (N, J), layout order).

        Beam noise and the heading spread of the randomisation are added here. The world
        model of these robots restarts from the perception of the placed robot at rest.
        """
        mask = np.asarray(mask, bool)
        if not mask.any():
            return
        r, g = self.rand, self.rng
        pose = np.broadcast_to(np.asarray(pose_deg, float), (self.n, self.n_joints))
        for i in np.flatnonzero(mask):
            x, y, f = float(x_m[i]), float(y_m[i]), float(facing_deg[i])
            if r.beam_noise:
                x += g.uniform(-0.05, 0.05)
                y += g.uniform(-0.05, 0.05)
                f += g.uniform(-10.0, 10.0)
            if r.heading_deg > 0:
                f += g.uniform(-r.heading_deg, r.heading_deg)
            self._randomize_physics(i)
            key = pose[i].tobytes()
            if key not in self._standing_z:
                self._standing_z[key] = standing_torso_z_m(self.robot, pose[i]) + PLACE_CLEARANCE_M
            # the server's training placement runs the same function (observation parity)
            place_standing(self.world, i, x, y, f, pose[i], self._standing_z[key])
        # the robot holds the pose until the policy acts: replies = P-control to the pose
        body_pose = pose[:, self.body_idx]
        self.hold.targets_deg[mask] = body_pose[mask]
        self.hold.has_targets[mask] = True
        self.hold.age[mask] = 0
        self._hist[:, mask] = 0.0
        p = self.world.perceive()
        p.acc_mps2[mask] = (0.0, 0.0, GRAVITY_MPS2)  # at rest after the beam (the real robot waited for PlayOn)
        p.gyro_dps[mask] = 0.0
        p = self._corrupt(p)
        fresh = self.wm.update(reset_robots(self.state, mask), p)
        self.state = merge_states(mask, fresh, self.state)

    # ------------------------------------------------------------------ stepping
    def _push_reply(self) -> None:
        cmd = self.hold.command(self.state.joint_deg)
        if self.rand.motor_speed_scale > 0:
            lim = np.array([j.max_speed_rad_s for j in self.robot.joints])[None] * self.speed_scale[:, None]
            cmd = np.clip(cmd, -lim, lim)
        self._hist = np.roll(self._hist, 1, axis=0)
        self._hist[0] = round_like_text(cmd, SPEED_DECIMALS)  # what the server parses from the agent's text

    def step_policy(self, x: np.ndarray | None, mask: np.ndarray | None = None, blend: tuple[np.ndarray, np.ndarray] | None = None,
                    override: "Callable[[], tuple[np.ndarray, np.ndarray]] | None" = None) -> None:
        """Three server cycles with new targets from ``x`` (N, B) for the robots in ``mask``.

        ``blend = (weight (N,), pose_deg (N, B))`` mixes the body speeds with P-control to a
        pose, ``(1 - w) * policy + w * pose`` (the stop task's take-over).
        ``override()``, called every cycle with ``self.state`` current, returns ``(rows (N,)
        bool, speeds (N, J) rad/s)``: the reply of those robots is ``speeds`` instead of the
        held targets' (a runtime behaviour driving them, e.g. the sprint env's keyframe start).
        """
        if x is not None:
            self.hold.set_action(np.asarray(x, np.float64), mask)
        w = self.world
        for c in range(CONTROL_PERIOD_CYCLES):
            self._push_reply()
            if blend is not None:
                self._blend_newest(*blend)
            if override is not None:
                rows, speeds = override()
                if np.any(rows):
                    self._hist[0][rows] = round_like_text(np.asarray(speeds, float)[rows], SPEED_DECIMALS)
            w.set_joint_speeds(self._hist[self.delay, self._rows])
            w.step()
            p = self._corrupt(w.perceive())
            self.state = self.wm.update(self.state, p)
            self.cycle_count += 1

    def _blend_newest(self, weight: np.ndarray, pose_deg: np.ndarray) -> None:
        from agent.action import speeds_from_targets

        if not np.any(weight > 0):
            return
        body = self.body_idx
        pose_speed = speeds_from_targets(pose_deg, self.state.joint_deg[:, body], self.robot, self.hold.k)
        wgt = np.clip(weight, 0.0, 1.0)[:, None]
        self._hist[0][:, body] = (1.0 - wgt) * self._hist[0][:, body] + wgt * pose_speed

    # ------------------------------------------------------------------ observation
    def observation(self, counter: np.ndarray, target_heading_deg: np.ndarray | float = 0.0,
                    orientation_bias_deg: np.ndarray | float | None = None) -> np.ndarray:
        """(N, D) float32 policy input; ``counter`` = policy steps since the behaviour started;
        ``orientation_bias_deg`` (scalar or (N,), deg) defaults to ``self.orientation_bias_deg``."""
        s = replace(
            self.state,
            counter=np.asarray(counter, np.int32).copy(),
            target_heading_deg=np.broadcast_to(np.asarray(target_heading_deg, float), (self.n,)).copy(),
        )
        bias = self.orientation_bias_deg if orientation_bias_deg is None else orientation_bias_deg
        return build_observation(s, self.robot, orientation_bias_deg=bias)

    @property
    def obs_layout_version(self) -> str:
        return str(OBS_LAYOUT_VERSION)
