"""Vector environments of the sprint and stop skills (paper §3.5) over the batched simulator.

Both are *batched* environments (``training.vec``: ``reset``/``step`` on arrays with a
leading robot axis, auto-reset) built on ``training.simloop.SimBatch``, i.e. the
agent's own world model, observation builder and action mapping run in the loop on
match-legal, noisy perceptions with the real action period (one env step = one policy
step = 3 server cycles, ending on a vision cycle) and the one-cycle action delay.
``make_vec_env`` wraps them as Stable-Baselines3 ``VecEnv`` (in-process or split over
worker processes for both cores).

SprintEnv
=========

Observation
    ``Box(-inf, inf, (D,), float32)``, D = 80 for types 0-3 (108 for type 4): the
    layout of ``agent.observation`` (index table: ``agent.observation.layout_markdown``
    and ``docs/observation.md``), target direction +x (orientation = heading error).
    ``counter`` is the number of env steps since the episode started (0 at reset).
Action
    ``Box(-1, 1, (B,), float32)``, B = 20 (22 for type 4): one value per body joint in
    ``RobotSpec.body_joint_names`` order, mapped to a target angle in the joint's range
    and followed by P-control with k = 7 (``agent.action``).
Start
    PlayOn, ball at (0, 8) out of the way, robot at (-14, 0) facing +x (optionally with
    beam noise and a heading spread), standing in the sprint start pose (all joints 0
    except knees -60, hip pitch 30, ankle pitch 30, shoulder pitch -90, elbow yaw
    L -90 / R +90; ``behaviors.keyframe.SPRINT_START_POSE``), at rest.
    With ``SprintConfig.start_mode = "keyframe"`` (default "placed", the above) an episode
    starts as the agent's does on a real server: the robot is placed standing in the zero
    pose at rest (the beam), then the runtime's own ``sprint_pose`` behaviour
    (``behaviors.keyframe.SprintStartPose``, with the head layer of the runtime,
    ``behaviors.head.HeadHold``) crouches it into the start pose until it has settled
    (the behaviour's ``is_finished``: joints within 0.5 deg, gyro within 5 deg/s for 5
    cycles); the policy takes over on that vision cycle, feet loaded and world model warm.
    As in ``StopEnv``, these preludes run on ``keyframe_pool`` extra robots of the same
    world (default: as many as envs) and a slot takes over a settled one (if none is,
    the one longest in its prelude: ``info["early_handover"]``), so no robot is paused.
    ``start_mode = "mixed"`` (``MixedStartSprintEnv``) runs both starts side by side,
    ``keyframe_fraction`` of the envs on the keyframe start.
Reward
    ``r_t = x_t - x_{t-1}``: progress of the ground-truth torso x (m) over the env step
    (the paper's). Optional shaping (``SprintConfig``, all 0 by default):
    ``+ alive_bonus`` on every step that is not a fall, ``- fall_penalty`` on the fall,
    ``- tilt_rate_penalty * (w_x^2 + w_y^2)`` on every step, w the torso's pitch and roll
    rates (rad/s, torso frame x right / y forward, ground truth at the end of the step),
    ``- heading_penalty * e^2`` on every step, e the torso's facing minus
    ``start_heading_deg`` (rad, wrapped to +-pi).
Termination
    fall: torso z < 0.27 m (and, if ``fall_up_z`` > 0, torso up-vector z < ``fall_up_z``);
    finish: torso x > 14 m. Truncation: ``time_limit_s``.
Info at episode end
    ``episode`` {r, l, t}, ``speed_mps`` (x progress / elapsed time), ``fell``,
    ``finished``, ``distance_m`` (x progress), ``displacement_m`` (dx, dy),
    ``sim_error`` (physics diverged: the episode is truncated, not a fall),
    ``terminal_observation``.

StopEnv
=======

Start
    As the sprint, then the given sprint policy (ONNX, onnxruntime) runs for a random
    time in [``run_min_s``, ``run_max_s``] (the paper's test range 0.42-1.80 s; with
    probability ``focus_prob`` in [``focus_min_s``, ``focus_max_s``] instead); the
    stop policy then takes over (with probability ``lean_pick_prob`` the due prelude
    robot leaning forward most, else the most overdue one). The sprint sees its own stored orientation-bias
    correction (model metadata), the stop policy ``sim.orientation_bias_deg`` (0 in
    training). The sprint preludes run on extra robots of the same
    world while the env slots are in their stop episodes (see ``StopEnv``), so the
    stop agent never sees them and no robot state is paused or copied.
Target pose
    ``behaviors.learned.STOP_POSE``: the sprint start pose with the arms lowered, i.e.
    elbow yaw 0 (arms hanging straight down, shoulder pitch -90; the runtime's choice).
Reward
    ``r_t = d_{t-1} - d_t + survive_bonus`` with ``d`` the Euclidean distance (deg) of
    the 20 body joints to the target pose (ground-truth joint angles), plus 1 per
    control step survived. The falling step pays ``-fall_penalty`` (300) instead of the
    survive bonus; the succeeding step adds ``survive_bonus * (max_steps - t)``, the
    bonus of the steps left to the time limit (``success_pays_remaining``), so a policy
    never gains by putting success off.
Take-over
    From ``takeover_after_s`` (1 s) after the hand-over, every cycle's body speeds are
    ``(1 - w) * policy + w * P(target pose)`` with w ramping 0 -> 1 over
    ``takeover_ramp_s`` (the runtime's ``behaviors.learned.Stop`` does the same).
Termination
    fall (torso z < 0.27 m); success after ``stable_for_s`` (2 s) *stable*: every body
    joint within ``stable_joint_err_deg`` of the target and the torso angular speed
    below ``stable_gyro_dps`` on every axis (the runtime's finish test,
    ``behaviors.learned.Stop.is_finished``: 5 deg, 30 deg/s). Truncation: ``time_limit_s``.

Arguments (both): ``robot_type``, ``num_envs``, ``seed``, the task config
(``training.config.SprintConfig`` / ``StopConfig``), ``RandomizationConfig`` and
``zpredictor`` (a fitted ``LinearZPredictor`` file for the world model's torso height;
"" = leg kinematics; ``agent-train --zpredictor``).

Version history
    v1: first version (observation layout ``agent.observation.OBS_LAYOUT_VERSION``).
    v2: StopEnv's sprint preludes see the orientation-bias correction stored in the sprint
    model (v1: none), as the runtime and ``agent-eval stop`` run them; SprintEnv unchanged.
    v3: StopEnv's reward: a fall penalty (300; 50 in the first 2.1M steps of
    ``runs/stop_type0_v3``; v2: none, the fall step still paid the survive bonus) and
    success pays the survive bonus of the remaining steps (v2: success ended the bonus,
    so standing unstably to the limit paid more); SprintEnv unchanged.
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import gymnasium as gym
import numpy as np

from agent.robot import nao
from agent.worldmodel.rotation import forward_lean_deg, wrap_deg
from agent.worldmodel.zpredictor import LinearZPredictor
from behaviors.keyframe import SPRINT_START_POSE, pose_vector
from simulator.physics_config import CYCLE_S, DEFAULT_PHYSICS, config_hash, engine_version
from training.config import SPRINT_START_MODES, SPRINT_TRAINING_START_MODES, RandomizationConfig, SprintConfig, StopConfig
from training.simloop import CONTROL_PERIOD_CYCLES, SimBatch

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

log = logging.getLogger(__name__)

ENV_VERSION = 3
STEP_S = CONTROL_PERIOD_CYCLES * CYCLE_S
BALL_OUT_OF_THE_WAY_M = (0.0, 8.0, 0.042)
#: A torso moving more than this in one env step (0.06 s) means the physics blew up.
MAX_STEP_TRAVEL_M = 1.0
#: Larger observation magnitudes mean a diverged robot (jerk and df/dt legitimately reach ~1e4).
OBS_LIMIT = 1e6


class _MujocoWarnings:
    """Counts MuJoCo's C-level warnings (instead of printing each one) and logs them at DEBUG."""

    count = 0

    def __call__(self, text: str) -> None:
        type(self).count += 1
        log.debug("mujoco: %s", text.strip())


def install_mujoco_warning_counter() -> None:
    """Route MuJoCo warnings of this process to ``log.debug`` (training floods them otherwise)."""
    import mujoco

    if not isinstance(mujoco.get_mju_user_warning(), _MujocoWarnings):
        mujoco.set_mju_user_warning(_MujocoWarnings())


def load_zpredictor(path: str, robot_type: int) -> LinearZPredictor | None:
    """The fitted z-predictor at ``path`` for the envs' world model (None for "": leg kinematics).
    The runtime loads the same file (named in the exported metadata) with the same class."""
    return LinearZPredictor.load(path, nao(robot_type)) if path else None


def _sanitize(obs: np.ndarray) -> np.ndarray:
    return np.clip(np.nan_to_num(obs, nan=0.0, posinf=OBS_LIMIT, neginf=-OBS_LIMIT), -OBS_LIMIT, OBS_LIMIT)


def _pose(robot_type: int, pose: dict[str, float]) -> np.ndarray:
    """A pose over all joints (layout order), head joints 0."""
    return np.nan_to_num(pose_vector(nao(robot_type), pose), nan=0.0)


def stop_pose_deg(robot_type: int) -> np.ndarray:
    """``behaviors.learned.STOP_POSE`` over all joints (robot joint order, deg), head joints 0."""
    from behaviors.learned import STOP_POSE

    return _pose(robot_type, STOP_POSE)


def stop_target_body_deg(robot_type: int) -> np.ndarray:
    """(B,) the stop pose of the body joints (``RobotSpec.body_joint_names`` order), deg."""
    robot = nao(robot_type)
    return stop_pose_deg(robot_type)[[robot.joint_names.index(j) for j in robot.body_joint_names]]


def stop_pose_stable(body_joint_deg: np.ndarray, target_deg: np.ndarray, angvel_dps: np.ndarray, cfg: StopConfig) -> np.ndarray:
    """The stop task's *stable* test (per leading row): every body joint within
    ``cfg.stable_joint_err_deg`` of ``target_deg`` and every torso angular-velocity component
    (deg/s; the gyro on a server) at most ``cfg.stable_gyro_dps``."""
    err = np.abs(np.asarray(body_joint_deg) - target_deg).max(axis=-1)
    still = np.abs(np.asarray(angvel_dps)).max(axis=-1) <= cfg.stable_gyro_dps
    return (err <= cfg.stable_joint_err_deg) & still


class _BatchedTaskEnv:
    """Shared plumbing: spaces, episode bookkeeping, auto-reset."""

    render_mode: str | None = None
    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, robot_type: int, num_envs: int, seed: int, rand: RandomizationConfig, n_robots: int | None = None,
                 zpredictor: str = "") -> None:
        self.robot_type = int(robot_type)
        self.num_envs = int(num_envs)
        self.rand = rand
        self.zpredictor = str(zpredictor or "")
        self.sim = SimBatch(robot_type, num_envs if n_robots is None else n_robots, seed=seed, rand=rand,
                            z_predictor=load_zpredictor(self.zpredictor, robot_type))
        self.sim.world.place_ball(BALL_OUT_OF_THE_WAY_M)
        self.rng = np.random.default_rng(seed + 7)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.sim.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.sim.act_dim,), np.float32)
        n = self.num_envs
        self.steps = np.zeros(n, np.int64)
        self.ep_return = np.zeros(n)
        self.start_x = np.zeros(n)
        self.start_xy = np.zeros((n, 2))
        self.ep_t0 = np.full(n, time.time())
        self.sim_errors = 0  # robots whose physics diverged (episode ended, not counted as a fall)

    @property
    def robot(self):
        return self.sim.robot

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self.rng = np.random.default_rng(seed + 7)
            self.sim.rng = np.random.default_rng(seed)
        install_mujoco_warning_counter()
        self._reset_rows(np.ones(self.num_envs, bool))
        self._last_obs = _sanitize(self._obs())
        return self._last_obs

    def _obs(self) -> np.ndarray:
        return self.sim.observation(self.steps)

    def _env_pos_m(self) -> np.ndarray:
        """(num_envs, 3) ground-truth torso position of each env's robot."""
        return self.sim.world.torso_pos_m()

    def _reset_rows(self, mask: np.ndarray) -> None:
        raise NotImplementedError

    def _refill_slots(self, mask: np.ndarray, due: Callable[[], np.ndarray], max_advances: int) -> None:
        """Prelude pool (keyframe-start sprint, stop): the robots of the slots in ``mask`` restart
        their prelude and the slots take robots whose prelude is ``due``. When every slot
        restarts, all robots restart and the pool advances (at most ``max_advances`` policy
        steps) until enough robots are due."""
        if mask.all():
            self.in_slot[:] = False
            self._start_preludes(np.ones(self.sim.n, bool))
            for _ in range(max_advances):
                if (due() & ~self.in_slot).sum() >= self.num_envs:
                    break
                self._advance(None)
        else:
            old = self.slot_robot[mask]
            self.in_slot[old] = False
            back = np.zeros(self.sim.n, bool)
            back[old] = True
            self._start_preludes(back)
        self._assign(np.flatnonzero(mask))
        self._begin_episodes(mask)

    def _begin_episodes(self, mask: np.ndarray) -> None:
        self.steps[mask] = 0
        self.ep_return[mask] = 0.0
        pos = self._env_pos_m()
        self.start_x[mask] = pos[mask, 0]
        self.start_xy[mask] = pos[mask, :2]
        self.ep_t0[mask] = time.time()

    def _diverged(self, pos_before_m: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Robots whose simulation blew up this step (non-finite values or impossible motion)."""
        pos = self._env_pos_m()
        bad = ~np.isfinite(pos).all(axis=1) | (np.linalg.norm(pos - pos_before_m, axis=1) > MAX_STEP_TRAVEL_M) | (pos[:, 2] > 2.0)
        bad |= ~np.isfinite(obs).all(axis=1) | (np.abs(obs) > OBS_LIMIT).any(axis=1)
        if bad.any():
            self.sim_errors += int(bad.sum())
            log.debug("physics diverged for robots %s; ending their episodes", np.flatnonzero(bad).tolist())
        return bad

    def _finish(self, obs: np.ndarray, rew: np.ndarray, term: np.ndarray, trunc: np.ndarray, extra: dict[str, np.ndarray],
                diverged: np.ndarray | None = None) -> tuple:
        obs = _sanitize(obs)
        if diverged is not None and diverged.any():
            # Not the policy's doing and not an outcome to learn from: end the episode as a
            # *truncation* bootstrapped from the last valid observation, with zero reward, so
            # that blowing up the physics is neither punished nor (vs. falling) rewarded.
            rew = np.where(diverged, 0.0, rew)
            term = term & ~diverged
            trunc = trunc | diverged
            obs[diverged] = self._last_obs[diverged]
            extra = dict(extra, sim_error=diverged)
            for k in ("fell", "finished", "success"):
                if k in extra:
                    extra[k] = extra[k] & ~diverged
        self.ep_return += rew
        done = term | trunc
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            pos = self._env_pos_m()
            x = pos[:, 0]
            now = time.time()
            for i in np.flatnonzero(done):
                elapsed = self.steps[i] * STEP_S
                info = infos[i]
                info["episode"] = {"r": float(self.ep_return[i]), "l": int(self.steps[i]), "t": round(now - self.ep_t0[i], 6)}
                info["terminal_observation"] = obs[i].copy()
                info["distance_m"] = float(x[i] - self.start_x[i])
                info["displacement_m"] = (float(pos[i, 0] - self.start_xy[i, 0]), float(pos[i, 1] - self.start_xy[i, 1]))
                info["speed_mps"] = float((x[i] - self.start_x[i]) / max(elapsed, STEP_S))
                for k, v in extra.items():
                    info[k] = v[i].item() if hasattr(v[i], "item") else v[i]
                if info.get("sim_error"):
                    del info["speed_mps"], info["distance_m"], info["displacement_m"]
            self._reset_rows(done)
            obs = obs.copy()
            obs[done] = _sanitize(self._obs()[done])
        self._last_obs = obs
        return obs, rew.astype(np.float32), term, trunc, infos

    def close(self) -> None:
        pass


class SprintEnv(_BatchedTaskEnv):
    """Batched sprint task (see the module docstring)."""

    START_MODES = SPRINT_START_MODES  # "mixed": ``MixedStartSprintEnv`` (``make_batched_env`` picks it)

    def __init__(self, robot_type: int = 0, num_envs: int = 16, seed: int = 0, cfg: SprintConfig = SprintConfig(),
                 rand: RandomizationConfig = RandomizationConfig(), zpredictor: str = "") -> None:
        if cfg.start_mode not in self.START_MODES:
            hint = " (a 'mixed' start is MixedStartSprintEnv)" if cfg.start_mode in SPRINT_TRAINING_START_MODES else ""
            raise ValueError(f"SprintConfig.start_mode must be one of {self.START_MODES}, got {cfg.start_mode!r}{hint}")
        self.keyframe_start = cfg.start_mode == "keyframe"
        n_robots = num_envs + (cfg.keyframe_pool or num_envs) if self.keyframe_start else None
        super().__init__(robot_type, num_envs, seed, rand, n_robots=n_robots, zpredictor=zpredictor)
        self.cfg = cfg
        self.start_pose_deg = _pose(robot_type, SPRINT_START_POSE)
        self.max_steps = int(round(cfg.time_limit_s / STEP_S))
        if self.keyframe_start:
            self._init_keyframe_start()

    # --- "keyframe" start: preludes of the runtime's sprint_pose behaviour on extra robots
    def _init_keyframe_start(self) -> None:
        from behaviors.base import BuildOptions
        from behaviors.head import HeadHold
        from behaviors.keyframe import SprintStartPose

        m, opts = self.sim.n, BuildOptions(robot=self.robot)
        self.zero_pose_deg = _pose(self.robot_type, {})
        self.slot_robot = np.arange(self.num_envs)
        self.in_slot = np.zeros(m, bool)
        self.prelude_cycles = np.zeros(m, np.int64)
        self.early = np.zeros(self.num_envs, bool)
        self._crouch = [SprintStartPose(opts) for _ in range(m)]
        self._head = [HeadHold(opts) for _ in range(m)]
        self._prelude_max_steps = int(np.ceil((1.0 + self._crouch[0].timeout_s) / STEP_S)) + 2

    def _ctx(self, i: int, vision: bool = False):
        from behaviors.base import BehaviorContext

        s = self.sim.state
        return BehaviorContext(robot=self.robot, cycle=int(self.prelude_cycles[i]), time_s=0.0, play_mode="PlayOn",
                               joint_deg=s.joint_deg[i], acc_mps2=s.acc_mps2[i], gyro_dps=s.gyro_dps[i], vision=vision,
                               up_torso=s.torso_rot[i, 2, :].copy())

    def _prelude_speeds(self) -> tuple[np.ndarray, np.ndarray]:
        """This cycle's reply of every prelude robot: the runtime's body behaviour under its head layer."""
        rows = ~self.in_slot
        speeds = np.zeros((self.sim.n, self.sim.n_joints))
        for i in np.flatnonzero(rows):
            ctx = self._ctx(i)
            cmd = self._head[i].step(ctx).merged_over(self._crouch[i].step(ctx))
            speeds[i] = np.nan_to_num(cmd.speed_rad_s, nan=0.0)
            self.prelude_cycles[i] += 1
        return rows, speeds

    def _start_preludes(self, robots: np.ndarray) -> None:
        if not robots.any():
            return
        m, c = self.sim.n, self.cfg
        self.sim.reset_rows(robots, np.full(m, c.start_x_m), np.full(m, c.start_y_m), np.full(m, c.start_heading_deg), self.zero_pose_deg)
        for i in np.flatnonzero(robots):
            self._crouch[i].reset()
            self._head[i].reset()
            self.prelude_cycles[i] = 0

    def _settled(self) -> np.ndarray:
        out = np.zeros(self.sim.n, bool)
        for i in np.flatnonzero(~self.in_slot):
            out[i] = self._crouch[i].is_finished(self._ctx(i, vision=True))
        return out

    def _advance(self, slot_actions: np.ndarray | None) -> None:
        sim, m = self.sim, self.sim.n
        x = np.zeros((m, sim.act_dim))
        if slot_actions is not None:
            x[self.slot_robot] = slot_actions
        sim.step_policy(x, mask=self.in_slot.copy(), override=self._prelude_speeds)
        pos = sim.world.torso_pos_m()
        pre = ~self.in_slot
        bad = pre & ((pos[:, 2] < self.cfg.fall_z_m) | ~np.isfinite(pos).all(axis=1)
                     | (self.prelude_cycles > 3 * CONTROL_PERIOD_CYCLES * self._prelude_max_steps))
        self._start_preludes(bad)

    def _assign(self, slots: np.ndarray) -> None:
        ready = self._settled()
        for e in slots:
            cand = np.flatnonzero(~self.in_slot)
            ok = cand[ready[cand]]
            r = int(ok[np.argmax(self.prelude_cycles[ok])]) if ok.size else int(cand[np.argmax(self.prelude_cycles[cand])])
            self.early[e] = not ok.size
            self.in_slot[r] = True
            self.slot_robot[e] = r

    def _per_env(self, rows: np.ndarray) -> np.ndarray:
        """Per-robot ``rows`` of the world -> the rows of the env slots' robots."""
        return rows[self.slot_robot] if self.keyframe_start else rows

    def _env_pos_m(self) -> np.ndarray:
        return self._per_env(self.sim.world.torso_pos_m())

    def _env_up_z(self) -> np.ndarray:
        """(num_envs,) world z of each env robot's torso up-vector."""
        return self._per_env(self.sim.world.torso_rotation()[:, 2, 2])

    def _env_tilt_rate_sq(self) -> np.ndarray:
        """(num_envs,) squared pitch + roll rate of each env robot's torso, (rad/s)^2."""
        w = self._per_env(self.sim.world.torso_angvel_rad_s())
        return w[:, 0] ** 2 + w[:, 1] ** 2

    def _env_heading_err_rad(self) -> np.ndarray:
        """(num_envs,) each env robot's torso facing minus the start heading, rad in [-pi, pi)."""
        return np.radians(wrap_deg(self._per_env(self.sim.world.facing_deg()) - self.cfg.start_heading_deg))

    def _obs(self) -> np.ndarray:
        if not self.keyframe_start:
            return self.sim.observation(self.steps)
        counter = np.zeros(self.sim.n, np.int64)
        counter[self.slot_robot] = self.steps
        return self.sim.observation(counter)[self.slot_robot]

    def _reset_rows(self, mask: np.ndarray) -> None:
        n, c = self.num_envs, self.cfg
        if not self.keyframe_start:
            self.sim.reset_rows(mask, np.full(n, c.start_x_m), np.full(n, c.start_y_m), np.full(n, c.start_heading_deg), self.start_pose_deg)
            self._begin_episodes(mask)
            return
        # (re)start of everything: all robots crouch until enough have settled
        self._refill_slots(mask, self._settled, 2 * self._prelude_max_steps)

    def step(self, actions: np.ndarray) -> tuple:
        c = self.cfg
        pos0 = self._env_pos_m()
        if self.keyframe_start:
            self._advance(np.asarray(actions))
        else:
            self.sim.step_policy(actions)
        self.steps += 1
        pos = self._env_pos_m()
        fell = pos[:, 2] < c.fall_z_m
        if c.fall_up_z > 0:
            fell |= self._env_up_z() < c.fall_up_z
        rew = pos[:, 0] - pos0[:, 0] + np.where(fell, -c.fall_penalty, c.alive_bonus)
        if c.tilt_rate_penalty > 0:
            rew = rew - c.tilt_rate_penalty * self._env_tilt_rate_sq()
        if c.heading_penalty > 0:
            rew = rew - c.heading_penalty * self._env_heading_err_rad() ** 2
        finished = pos[:, 0] > c.finish_x_m
        term = fell | finished
        trunc = (self.steps >= self.max_steps) & ~term
        obs = self._obs()
        extra = {"fell": fell, "finished": finished}
        if self.keyframe_start:
            extra["early_handover"] = self.early.copy()
        return self._finish(obs, rew, term, trunc, extra, self._diverged(pos0, obs))


class MixedStartSprintEnv:
    """The sprint task on both starts side by side (``SprintConfig.start_mode = "mixed"``).

    The first ``num_envs - k`` slots start "placed", the last ``k = round(keyframe_fraction *
    num_envs)`` (at least 1 of each) on the "keyframe" start; each part is a ``SprintEnv`` with
    its own world (seeds ``seed`` and ``seed + 500``), stepped one after the other. Same API,
    rewards, terminations and infos as ``SprintEnv``; an ended episode's info says which start it
    had (``keyframe_start``). Trained on the keyframe start alone, a policy forgets the placed one
    (type 4, session 25: 3 -> 12 falls in 200 placed runs), so this keeps both in every update.
    """

    render_mode: str | None = None
    metadata: dict[str, Any] = {"render_modes": []}
    KEYFRAME_SEED_OFFSET = 500

    def __init__(self, robot_type: int = 0, num_envs: int = 16, seed: int = 0, cfg: SprintConfig = SprintConfig(start_mode="mixed"),
                 rand: RandomizationConfig = RandomizationConfig(), zpredictor: str = "") -> None:
        if not 0.0 < cfg.keyframe_fraction < 1.0:
            raise ValueError(f"SprintConfig.keyframe_fraction must be in (0, 1) for a mixed start, got {cfg.keyframe_fraction!r}")
        if num_envs < 2:
            raise ValueError(f"a mixed start needs at least 2 envs (one per start), got {num_envs}")
        k = min(max(int(round(cfg.keyframe_fraction * num_envs)), 1), num_envs - 1)
        self.cfg = cfg
        self.num_envs = int(num_envs)
        self.n_placed = self.num_envs - k
        self.parts = (SprintEnv(robot_type, self.n_placed, seed, replace(cfg, start_mode="placed"), rand, zpredictor=zpredictor),
                      SprintEnv(robot_type, k, seed + self.KEYFRAME_SEED_OFFSET, replace(cfg, start_mode="keyframe"), rand,
                                zpredictor=zpredictor))
        self.robot_type = self.parts[0].robot_type
        self.observation_space = self.parts[0].observation_space
        self.action_space = self.parts[0].action_space

    @property
    def robot(self):
        return self.parts[0].robot

    @property
    def sim_errors(self) -> int:
        return sum(p.sim_errors for p in self.parts)

    def reset(self, seed: int | None = None) -> np.ndarray:
        offsets = (0, self.KEYFRAME_SEED_OFFSET)
        return np.concatenate([p.reset(None if seed is None else seed + o) for p, o in zip(self.parts, offsets)])

    def step(self, actions: np.ndarray) -> tuple:
        actions = np.asarray(actions)
        outs = [p.step(a) for p, a in zip(self.parts, (actions[:self.n_placed], actions[self.n_placed:]))]
        obs, rew, term, trunc = (np.concatenate([o[i] for o in outs]) for i in range(4))
        infos = outs[0][4] + outs[1][4]
        for i, info in enumerate(infos):
            if "episode" in info:
                info["keyframe_start"] = i >= self.n_placed
        return obs, rew, term, trunc, infos

    def close(self) -> None:
        for p in self.parts:
            p.close()


class StopEnv(_BatchedTaskEnv):
    """Batched stop task (see the module docstring).

    The world holds ``num_envs + pool`` robots: ``num_envs`` are in a stop episode (one
    per env slot, driven by the agent), the others run their sprint prelude under the
    sprint policy in the same (non-interacting) world. When a slot's episode ends its
    robot goes back to the start and begins a new prelude, and the slot takes over the
    prelude robot that is most due (reached its sampled run time; if none has, the one
    closest to it -- counted in ``info["early_handover"]``). Preludes that fall, or run
    past ``run_max_s`` unpicked, restart. No robot's physics is paused or transferred,
    so every episode is an exact continuation of its sprint.
    """

    def __init__(self, robot_type: int = 0, num_envs: int = 16, seed: int = 0, cfg: StopConfig = StopConfig(),
                 rand: RandomizationConfig = RandomizationConfig(), sprint_policy: Any = None, pool: int | None = None,
                 zpredictor: str = "") -> None:
        pool = (cfg.pool or num_envs) if pool is None else int(pool)
        super().__init__(robot_type, num_envs, seed, rand, n_robots=num_envs + pool, zpredictor=zpredictor)
        self.cfg = cfg
        m = self.sim.n
        self.start_pose_deg = _pose(robot_type, SPRINT_START_POSE)
        self.target_deg = stop_target_body_deg(robot_type)
        self.max_steps = int(round(cfg.time_limit_s / STEP_S))
        self.takeover_steps = cfg.takeover_after_s / STEP_S
        self.ramp_steps = max(cfg.takeover_ramp_s / STEP_S, 1e-9)
        self.stable_steps_needed = int(round(cfg.stable_for_s / STEP_S))
        self.run_max_steps = int(round(cfg.run_max_s / STEP_S))
        self.sprint_policy = OnnxBatchPolicy(cfg.sprint_model) if sprint_policy is None else sprint_policy
        self.sprint_bias_deg = sprint_orientation_bias_deg(self.sprint_policy)
        self.slot_robot = np.arange(num_envs)
        self.in_slot = np.zeros(m, bool)
        self.robot_steps = np.zeros(m, np.int64)  # policy steps in the robot's current phase
        self.run_target = np.zeros(m, np.int64)  # prelude length (steps) sampled for each robot
        self.handover_speed_mps = np.zeros(m)
        self.stable_steps = np.zeros(num_envs, np.int64)
        self.prev_dist = np.zeros(num_envs)
        self.early = np.zeros(num_envs, bool)

    # --- robots
    def _env_pos_m(self) -> np.ndarray:
        return self.sim.world.torso_pos_m()[self.slot_robot]

    def _obs(self) -> np.ndarray:
        return self._all_obs()[self.slot_robot]

    def _all_obs(self) -> np.ndarray:
        """Every robot's observation: stop-episode robots with ``sim.orientation_bias_deg`` (the
        stop policy's), prelude robots with the sprint model's own stored correction, as the
        runtime's sprint behaviour applies it."""
        bias = np.where(self.in_slot, self.sim.orientation_bias_deg, self.sprint_bias_deg)
        return self.sim.observation(self.robot_steps, orientation_bias_deg=bias)

    def _start_preludes(self, robots: np.ndarray) -> None:
        """Robots (bool mask over all robots) back to the start pose with a fresh run length."""
        m = self.sim.n
        if not robots.any():
            return
        self.sim.reset_rows(robots, np.full(m, -14.0), np.zeros(m), np.zeros(m), self.start_pose_deg)
        self.robot_steps[robots] = 0
        k, c = int(robots.sum()), self.cfg
        run_s = self.rng.uniform(c.run_min_s, c.run_max_s, k)
        if c.focus_prob > 0.0:  # no extra draws otherwise: runs without a focus replay exactly
            run_s = np.where(self.rng.random(k) < c.focus_prob, self.rng.uniform(c.focus_min_s, c.focus_max_s, k), run_s)
        self.run_target[robots] = np.rint(run_s / STEP_S).astype(np.int64)

    def _joint_dist_deg(self) -> np.ndarray:
        j = self.sim.world.joint_deg()[self.slot_robot][:, self.sim.body_idx]
        return np.linalg.norm(j - self.target_deg, axis=1)

    def _assign(self, slots: np.ndarray) -> None:
        """Give each of ``slots`` (env indices) the most due prelude robot."""
        for e in slots:
            cand = np.flatnonzero(~self.in_slot)
            due = self.robot_steps[cand] - self.run_target[cand]
            r = int(cand[np.argmax(due)])
            # no extra draws when off: runs without it replay exactly
            if self.cfg.lean_pick_prob > 0.0 and self.rng.random() < self.cfg.lean_pick_prob:
                ready = cand[due >= 0]
                if ready.size > 1:
                    r = int(ready[np.argmax(forward_lean_deg(self.sim.state.torso_rot[ready]))])
            self.early[e] = due.max() < 0
            self.in_slot[r] = True
            self.slot_robot[e] = r
            self.handover_speed_mps[r] = float(self.sim.world.torso_vel_mps()[r, 0])
            self.robot_steps[r] = 0  # the stop counter starts at the hand-over
        self.stable_steps[slots] = 0
        self.prev_dist[slots] = self._joint_dist_deg()[slots]

    def _advance(self, slot_actions: np.ndarray | None) -> None:
        """One policy step of every robot: slots by ``slot_actions``, preludes by the sprint policy."""
        m, sim = self.sim.n, self.sim
        x = np.zeros((m, sim.act_dim))
        pre = ~self.in_slot
        if pre.any():
            x[pre] = self.sprint_policy(self._all_obs()[pre])
        if slot_actions is not None:
            x[self.slot_robot] = slot_actions
        # the take-over weight of robots in a stop episode; a slot's previous robot (or, before
        # the first hand-over, robot e of slot e) may run a prelude while the slot waits for a
        # due one: it must run the pure sprint
        w = np.zeros(m)
        w[self.slot_robot] = np.clip((self.robot_steps[self.slot_robot] - self.takeover_steps) / self.ramp_steps, 0.0, 1.0)
        w[pre] = 0.0
        sim.step_policy(x, blend=(w, np.broadcast_to(self.target_deg, (m, self.target_deg.size))))
        self.robot_steps += 1
        # preludes that fell or ran too long unpicked start over
        pos = sim.world.torso_pos_m()
        bad = pre & ((pos[:, 2] < self.cfg.fall_z_m) | (self.robot_steps > self.run_max_steps) | ~np.isfinite(pos).all(axis=1))
        self._start_preludes(bad)

    def _reset_rows(self, mask: np.ndarray) -> None:
        """Slots in ``mask`` end their episode: their robots restart a prelude, the slots take due ones."""
        # (re)start of everything: all robots run preludes until enough are due; bounded,
        # since a poor sprint policy may keep falling
        self._refill_slots(mask, lambda: self.robot_steps >= self.run_target, 10 * self.run_max_steps)

    def reset(self, seed: int | None = None) -> np.ndarray:
        self.in_slot[:] = False
        return super().reset(seed)

    def step(self, actions: np.ndarray) -> tuple:
        c, sim = self.cfg, self.sim
        pos0 = self._env_pos_m()
        self._advance(np.asarray(actions))
        self.steps += 1
        r = self.slot_robot
        pos = self._env_pos_m()
        z = pos[:, 2]
        dist = self._joint_dist_deg()
        fell = z < c.fall_z_m
        stable = stop_pose_stable(sim.world.joint_deg()[r][:, sim.body_idx], self.target_deg,
                                  np.degrees(sim.world.torso_angvel_rad_s()[r]), c) & ~fell
        self.stable_steps = np.where(stable, self.stable_steps + 1, 0)
        success = self.stable_steps >= self.stable_steps_needed
        travel_m = np.linalg.norm(pos[:, :2] - pos0[:, :2], axis=1)
        rew = stop_reward(self.prev_dist, dist, fell, success, self.max_steps - self.steps, c, travel_m)
        self.prev_dist = dist
        term = fell | success
        trunc = (self.steps >= self.max_steps) & ~term
        obs = self._obs()
        extra = {"fell": fell, "success": success, "early_handover": self.early.copy(), "handover_speed_mps": self.handover_speed_mps[r].copy()}
        return self._finish(obs, rew, term, trunc, extra, self._diverged(pos0, obs))


def stop_reward(prev_dist_deg: np.ndarray, dist_deg: np.ndarray, fell: np.ndarray, success: np.ndarray,
                steps_left: np.ndarray, cfg: StopConfig, travel_m: np.ndarray | float = 0.0) -> np.ndarray:
    """The stop task's per-step reward (module docstring): pose progress (deg) + survive bonus,
    ``-fall_penalty`` on a fall, the bonus of ``steps_left`` (to the time limit) on success,
    ``-travel_penalty_per_m`` per metre of this step's horizontal torso path ``travel_m``."""
    rew = (prev_dist_deg - dist_deg) + np.where(fell, -cfg.fall_penalty, cfg.survive_bonus)
    if cfg.success_pays_remaining:
        rew = rew + np.where(success, cfg.survive_bonus * np.maximum(steps_left, 0), 0.0)
    if cfg.travel_penalty_per_m:
        rew = rew - cfg.travel_penalty_per_m * np.asarray(travel_m, float)
    return rew


def sprint_orientation_bias_deg(policy: Any) -> float:
    """The orientation-bias correction stored in a sprint policy's metadata (deg; 0 if none).

    Accepts ``OnnxBatchPolicy`` (string metadata) and ``evaluation.policy.BatchPolicy``
    (``PolicyMetadata``); any other callable (a test's stand-in) has no correction."""
    meta = getattr(policy, "metadata", None)
    if meta is None:
        return 0.0
    if isinstance(meta, dict):
        return float(meta.get("orientation_bias_deg", 0.0))
    return float(getattr(meta, "orientation_bias_deg", 0.0))


class OnnxBatchPolicy:
    """A deterministic ONNX policy (``agent-export`` output) over a batch: obs (N, D) -> x (N, B)."""

    def __init__(self, path: str) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run(["action"], {"obs": np.asarray(obs, np.float32)})[0]


# ---------------------------------------------------------------------- factories
def make_batched_env(task: str, robot_type: int, num_envs: int, seed: int, task_cfg: Any, rand: RandomizationConfig,
                     zpredictor: str = "") -> _BatchedTaskEnv | MixedStartSprintEnv:
    """One batched env of ``task`` ("sprint" | "stop"); ``zpredictor``: fitted z-predictor file ("" = leg kinematics)."""
    if task == "sprint":
        if task_cfg.start_mode == "mixed":
            return MixedStartSprintEnv(robot_type, num_envs, seed, task_cfg, rand, zpredictor=zpredictor)
        return SprintEnv(robot_type, num_envs, seed, task_cfg, rand, zpredictor=zpredictor)
    if task == "stop":
        return StopEnv(robot_type, num_envs, seed, task_cfg, rand, zpredictor=zpredictor)
    raise ValueError(f"unknown task {task!r}")


def _factory(task: str, robot_type: int, task_cfg: Any, rand: RandomizationConfig, num_envs: int, seed: int,
             zpredictor: str = "") -> _BatchedTaskEnv | MixedStartSprintEnv:
    return make_batched_env(task, robot_type, num_envs, seed, task_cfg, rand, zpredictor=zpredictor)


def make_vec_env(task: str, robot_type: int, num_envs: int, n_workers: int, seed: int, task_cfg: Any, rand: RandomizationConfig,
                 zpredictor: str = "") -> VecEnv:
    """SB3 ``VecEnv``: ``n_workers`` processes (0 or 1 = in this process)."""
    from training.vec import BatchedVecEnv, SubprocBatchedVecEnv

    if n_workers <= 1:
        return BatchedVecEnv(make_batched_env(task, robot_type, num_envs, seed, task_cfg, rand, zpredictor=zpredictor))
    factory = functools.partial(_factory, task, robot_type, task_cfg, rand, zpredictor=zpredictor)
    return SubprocBatchedVecEnv(factory, num_envs, n_workers=n_workers, seed=seed)


def run_info(task: str, robot_type: int, zpredictor: str = "") -> dict[str, Any]:
    """Facts about the agent/simulator a checkpoint must carry into the exported metadata.

    ``zpredictor`` (the file the envs' world model used) goes in as its file name
    (``zpredictor``, what the metadata names: a file in the model's folder) and its path
    (``zpredictor_path``, which ``agent-export`` copies next to the ONNX file)."""
    from agent.action import DEFAULT_K
    from agent.observation import OBS_LAYOUT_VERSION, observation_size

    robot = nao(robot_type)
    return {
        "env_version": ENV_VERSION,
        "obs_layout_version": str(OBS_LAYOUT_VERSION),
        "obs_dim": observation_size(robot),
        "joint_order": list(robot.body_joint_names),
        "k": float(DEFAULT_K),
        "action_period_cycles": CONTROL_PERIOD_CYCLES,
        "physics_hash": config_hash(DEFAULT_PHYSICS),
        "mujoco_version": engine_version(),
        "zpredictor": Path(zpredictor).name if zpredictor else "",
        "zpredictor_path": str(Path(zpredictor).resolve()) if zpredictor else "",
        "orientation_bias_deg": 0.0,
    }
