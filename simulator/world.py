"""The batched SimSpark-like simulation of N NAOs on one MuJoCo model.

Used by both the TCP server (``independent=False``: one field, robots collide) and
training (``independent=True``: N robots that never touch each other, stepped by one
``mj_step``). See :class:`World` for the contract and ``simulator/WORLD_API.md``.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
from typing import Any, Sequence

import mujoco
import numpy as np

from agent.constants import GRAVITY_MPS2
from agent.perception import PerceptionBatch
from agent.robot import RobotSpec, nao
from simulator.mjcf import build_mjcf
from simulator.physics_config import CYCLE_S, DEFAULT_PHYSICS, PhysicsConfig, config_hash
from simulator.sensors import accelerometer, foot_contact_sums, quat_to_mat, yaw_quat

log = logging.getLogger(__name__)

VISION_INTERVAL = 3
_VISION_KEYS = ("landmark_seen", "landmark_pol", "ball_seen", "ball_pol", "line_count", "line_pol")


def _load_vision() -> Any:
    """``simulator.vision`` if it exists (it is optional), else None."""
    if importlib.util.find_spec("simulator.vision") is None:
        return None
    return importlib.import_module("simulator.vision")


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``slice(a, a + n)`` if the index array ``idx`` is the range a, a+1, ..., else ``idx``."""
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def move_angle_from_facing_deg(facing_deg: float) -> float:
    """Server move/beam angle A for a robot facing ``facing_deg`` (0 = +x, ccw): A = facing - 90."""
    return facing_deg - 90.0


class World:
    """N simulated NAOs (any mix of types 0-4), a floor and a ball; one 0.02 s cycle per ``step()``.

    Construction: ``World(robot_types, independent=True, seed=0, config=DEFAULT_PHYSICS,
    vision=True, vision_noise=True)``. Robot ``i`` starts upright in the zero pose at
    (-1 - 2i, 0) facing +y, soles on the ground, with zero joint commands.

    Joint layout: every per-joint array (commands, ``PerceptionBatch.joint_deg``) uses the
    columns of ``self.layout`` (a RobotSpec): the type-4 spec if any robot is type 4,
    else the first robot's spec; J = ``len(self.layout.joint_names)``. For robots with
    fewer joints (types 0-3 in a world with type 4) the missing columns (``rlj7``,
    ``llj7``) are ignored on input and 0 on output; force sensors likewise (``rf1``,
    ``lf1`` never in contact). Homogeneous worlds therefore use exactly
    ``nao(t).joint_names`` order.

    Commands (server semantics):

    * ``set_joint_speeds(rad_s)`` -- (N, J) target joint speeds, rad/s, clamped to each
      joint's max speed (6.1395; type 2 ankles 8.80667 pitch / 3.47234 roll), motor torque
      limited to +-10 N*m (ODE motor semantics: the target speed is reached within a
      substep using at most 10 N*m x 0.02 s of impulse per cycle). Commands persist until replaced. ``set_joint_speed(i, name, v)``
      changes one. Non-finite values are ignored (previous command kept).
    * ``place(i, x, y, z, heading_deg, keep_joints=True)`` -- the trainer ``move`` /
      ``beam``: torso centre to (x, y, z) (z = 0.4 for beam), upright, rotated RotZ(A) with
      A = ``heading_deg`` = the server's move angle (A = -90 faces +x); joint angles kept
      (or zeroed), every velocity zeroed. ``place_facing(i, x, y, z, facing_deg)`` takes the
      direction the robot faces (0 = +x). Effective from the next ``step()`` (the server's
      pre-physics pass), so the next accelerometer reading sees the velocity reset.
    * ``set_joint_pose(i, joint_deg)`` -- (J,) array (layout order) or {name: deg};
      sets angles, zeroes joint velocities.
    * ``place_ball(pos_m, vel_mps=(0,0,0))``.

    ``step()`` = one server cycle: pre-physics pass (accelerometer sample, drag), then
    ``config.substeps`` MuJoCo steps, then sensors. ``perceive()`` returns the perception the
    server would generate at the end of that cycle:

    * ``gyro_dps`` torso angular velocity in the torso frame (x right, y forward, z up), deg/s;
    * ``acc_mps2`` with the real one-step lag: (v_k - v_{k-1})/0.02 - g, both velocities
      sampled at consecutive pre-physics passes, rotated into the torso frame of the later
      one (+9.81 z at rest; alternates ~0 / ~19.6 while repeatedly moved in the air);
    * ``joint_deg`` hinge angles, deg;
    * ``force_*`` FRP: summed contact force on the foot in the foot frame and the
      |force|-weighted mean contact point relative to the foot centre in the foot frame,
      averaged over the cycle's substeps; only where the foot had contact;
    * vision fields from ``simulator.vision.observe`` on vision cycles only (every 3rd
      cycle per robot; ``self.vision_phase[i]`` counts cycles, a robot sees when
      ``vision_phase % 3 == 0`` after the increment);
    * ``time_s`` = cycles * 0.02, ``game_time_s``/``play_mode`` copied from the public
      arrays ``self.game_time_s``/``self.play_mode`` (the referee's business).

    All values are rounded to 2 decimals like the server's text.

    Auto-disable (ODE emulation, ``config.autodisable``): a robot whose joint commands are
    all exactly 0 and whose dofs all move slower than the thresholds for
    ``config.autodisable_steps`` cycles is frozen: it stays exactly where it is (also in
    the air after a ``place``), reports ACC (0, 0, 9.81) and GYR 0, keeps the FRP it had
    when it froze (cleared by ``place``), until any non-zero joint command (or, on a shared
    field, a contact with another robot or the ball) wakes it. ``frozen`` (N,) bool.

    Ground truth: ``torso_pos_m()`` (N,3), ``torso_rotation()`` (N,3,3) world-from-torso
    (model frame x right, y forward, z up), ``torso_vel_mps()`` (N,3) world,
    ``torso_angvel_rad_s()`` (N,3) torso frame, ``head_pos_m()``, ``head_rotation()``,
    ``com_pos_m()``, ``body_pos_m(name)``, ``ball_pos_m()``, ``ball_vel_mps()``,
    ``facing_deg()`` (direction the torso's forward axis points, 0 = +x), ``joint_deg()``.

    Deterministic: the same seed and the same calls give identical perceptions.
    """

    def __init__(
        self,
        robot_types: Sequence[int],
        independent: bool = True,
        seed: int = 0,
        config: PhysicsConfig = DEFAULT_PHYSICS,
        vision: bool = True,
        vision_noise: bool = True,
    ) -> None:
        self.types = [int(t) for t in robot_types]
        self.n = len(self.types)
        self.independent = bool(independent)
        self.config = config
        self.config_hash = config_hash(config)
        self.specs: list[RobotSpec] = [nao(t) for t in self.types]
        self.layout: RobotSpec = nao(4) if 4 in self.types else self.specs[0]
        self.rng = np.random.default_rng(seed)
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(self.types, config, independent))
        self.data = mujoco.MjData(self.model)
        self._vision_mod = _load_vision() if vision else None
        self.vision_noise = bool(vision_noise)
        self._index()
        n, jl, sl = self.n, len(self.layout.joint_names), len(self.layout.force_sensors)
        self.cycle = 0
        self.game_time_s = np.zeros(n)
        self.play_mode = np.zeros(n, np.int16)  # index into PLAY_MODES; BeforeKickOff
        self.vision_phase = np.zeros(n, np.int64)
        self.cal_offset_m = (
            self._vision_mod.draw_calibration_offset(self.rng, n) if self._vision_mod is not None else np.zeros((n, 3))
        )
        self.frozen = np.zeros(n, bool)
        self._idle = np.zeros(n, np.int64)
        self._cmd = np.zeros((n, jl))
        #: (N, J) per-motor torque limit, N*m (config value; may be randomised by a trainer)
        self.torque_limit_nm = np.full((n, jl), float(config.torque_limit_nm))
        self._acc = np.tile([0.0, 0.0, GRAVITY_MPS2], (n, 1))
        self._v_prev = np.zeros((n, 3))
        self._frp_f = np.zeros((n, sl, 3))
        self._frp_c = np.zeros((n, sl, 3))
        self._frp_on = np.zeros((n, sl), bool)
        self._wake_contact = np.zeros(n, bool)
        #: cycles in which a robot's physics diverged and was restored (see ``_guard_divergence``)
        self.diverged = np.zeros(n, np.int64)
        self.last_vision: dict[str, Any] | None = None
        for i in range(n):
            self.place(i, -1.0 - 2.0 * i, 0.0, self.specs[i].sole_below_torso_m + 0.0002, 0.0, keep_joints=False)
        mujoco.mj_forward(self.model, self.data)
        self._v_prev[:] = self._torso_v()
        self._kin_dirty = False

    # ------------------------------------------------------------------ indexing
    def _index(self) -> None:
        m = self.model
        n, layout = self.n, self.layout
        jl, sl = len(layout.joint_names), len(layout.force_sensors)
        name = lambda obj, s: mujoco.mj_name2id(m, obj, s)  # noqa: E731
        self._root_q = np.zeros(n, np.int64)
        self._root_v = np.zeros(n, np.int64)
        self._q_range = []
        self._v_range = []
        self._jq = np.zeros((n, jl), np.int64)
        self._jv = np.zeros((n, jl), np.int64)
        self._eq = np.zeros((n, jl), np.int64)
        self._jvalid = np.zeros((n, jl), bool)
        self._torso_b = np.zeros(n, np.int64)
        self._head_b = np.zeros(n, np.int64)
        self._foot_b = np.zeros((n, sl), np.int64)
        self._svalid = np.zeros((n, sl), bool)
        self._max_speed = np.zeros((n, jl))
        geom_owner = np.full(m.ngeom, -1, np.int64)  # flat foot-sensor index or -1
        geom_robot = np.full(m.ngeom, -1, np.int64)
        for i, spec in enumerate(self.specs):
            p = f"r{i}/"
            jr = name(mujoco.mjtObj.mjOBJ_JOINT, p + "root")
            self._root_q[i], self._root_v[i] = m.jnt_qposadr[jr], m.jnt_dofadr[jr]
            nq = 7 + len(spec.joints)
            self._q_range.append((int(self._root_q[i]), int(self._root_q[i]) + nq))
            self._v_range.append((int(self._root_v[i]), int(self._root_v[i]) + nq - 1))
            for j in spec.joints:
                c = layout.joint_names.index(j.perceptor)
                jid = name(mujoco.mjtObj.mjOBJ_JOINT, p + j.perceptor)
                self._jq[i, c], self._jv[i, c] = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
                self._eq[i, c] = name(mujoco.mjtObj.mjOBJ_EQUALITY, p + j.effector + "/motor")
                self._jvalid[i, c] = True
                self._max_speed[i, c] = j.max_speed_rad_s
            self._torso_b[i] = name(mujoco.mjtObj.mjOBJ_BODY, p + "torso")
            self._head_b[i] = name(mujoco.mjtObj.mjOBJ_BODY, p + "head")
            for b in spec.bodies:
                if b.collides:
                    geom_robot[name(mujoco.mjtObj.mjOBJ_GEOM, p + b.name)] = i
                if b.touch_sensor:
                    s = layout.force_sensors.index(b.touch_sensor)
                    self._foot_b[i, s] = name(mujoco.mjtObj.mjOBJ_BODY, p + b.name)
                    self._svalid[i, s] = True
                    geom_owner[name(mujoco.mjtObj.mjOBJ_GEOM, p + b.name)] = i * sl + s
        self._geom_owner = geom_owner
        self._geom_robot = geom_robot
        self._floor_g = name(mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self._ball_g = name(mujoco.mjtObj.mjOBJ_GEOM, "ball")
        jb = name(mujoco.mjtObj.mjOBJ_JOINT, "ball/root")
        self._ball_q, self._ball_v = int(m.jnt_qposadr[jb]), int(m.jnt_dofadr[jb])
        self._ball_b = name(mujoco.mjtObj.mjOBJ_BODY, "ball")
        self._jv_flat = self._jv[self._jvalid]
        self._jq_flat = self._jq[self._jvalid]
        self._eq_flat = self._eq[self._jvalid]
        # flat joint index of every equality id (motors only)
        self._eq_to_flat = np.full(m.neq, -1, np.int64)
        self._eq_to_flat[self._eq_flat] = np.arange(self._eq_flat.size)
        self._flat_robot = np.nonzero(self._jvalid)[0]
        self._efc_equality = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        self._dsbl_sensor = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        # _resolve: motor of each dof (-1: none) and the bodies whose xfrc_applied reach it
        anc = np.eye(m.nbody, dtype=bool)  # anc[b, a]: a is b or an ancestor of b
        for b in range(1, m.nbody):
            anc[b] |= anc[m.body_parentid[b]]
        self._motor_subtree = np.ascontiguousarray(anc[:, m.dof_bodyid[self._jv_flat]].T)
        self._dof_motor = np.full(m.nv, -1, np.int64)
        self._dof_motor[self._jv_flat] = np.arange(self._jv_flat.size)
        self._body_ids: dict[int, tuple[tuple[str, ...], np.ndarray]] = {}  # _robot_body_ids: robot -> (names, ids)
        self._integrate = (
            mujoco.mj_Euler if int(m.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_EULER) else mujoco.mj_implicit
        )
        self._root_v3 = self._root_v[:, None] + np.arange(3)
        self._root_w3 = self._root_v3 + 3  # angular velocity dofs
        self._jmissing = None if self._jvalid.all() else ~self._jvalid  # layout columns a robot lacks
        self._root_q3 = self._root_q[:, None] + np.arange(3)
        self._root_q4 = self._root_q[:, None] + 3 + np.arange(4)
        nang = max(b - a - 3 for a, b in self._v_range)
        self._ang_dofs = np.array([[min(a + 3 + k, b - 1) for k in range(nang)] for a, b in self._v_range], np.int64)
        self._foot_b_flat = self._foot_b.reshape(-1)
        self._n_sensors = sl  # len(layout.force_sensors) (a property that rebuilds a tuple)
        self._ar3 = np.arange(3)
        # motor rows come first in efc, in equality-id order (fast path of _motor_substep)
        self._eq_row_flat = self._eq_to_flat[np.sort(self._eq_flat)]
        # the same index arrays as slices where they are ranges (views instead of gathers)
        self._eq_sel = _as_slice(self._eq_flat)
        self._eq_row_sel = _as_slice(self._eq_row_flat)
        self._eq_all_on = False
        self._sat_applied = True
        h = self.config.timestep_s
        self._motor_k_inv = self.config.motor_tau_s * h  # 1 / motor row stiffness
        self._motor_comp = np.zeros(self._eq_flat.size) if self.config.motor_compensate else None
        self._dof_robot = np.full(m.nv, -1, np.int64)
        for i, (a, b) in enumerate(self._v_range):
            self._dof_robot[a:b] = i
        # drag (server DragController): every robot body and the ball
        cfg = self.config
        body_robot = np.full(m.nbody, -1, np.int64)
        for i in range(n):
            body_robot[m.body_rootid == self._torso_b[i]] = i
        rb = np.nonzero(body_robot >= 0)[0]
        self._drag_b = np.concatenate([rb, [self._ball_b]]).astype(np.int64)
        self._drag_robot = np.concatenate([body_robot[rb], [-1]])
        self._drag_root = m.body_rootid[self._drag_b].astype(np.int64)
        self._drag_lin = np.concatenate([np.full(rb.size, cfg.drag_linear), [cfg.ball_drag_linear]])[:, None]
        self._drag_ang = np.concatenate([np.full(rb.size, cfg.drag_angular), [cfg.ball_drag_angular]])[:, None]
        self._drag_skip = np.zeros(n + 1, bool)  # [robot..., ball]: velocities just reset
        # _apply_drag works on the drag bodies in id order: a slice when they are contiguous
        # (views, no gathers or scatters), and one (B, 6) coefficient row per body laid out
        # like xfrc_applied (force from the linear, torque from the angular velocity)
        order = np.argsort(self._drag_b, kind="stable")
        db = self._drag_b[order]
        self._drag_rows = _as_slice(db)
        self._drag_rows_root = self._drag_root[order]
        self._drag_coef = np.concatenate([np.repeat(self._drag_lin[order], 3, 1), np.repeat(self._drag_ang[order], 3, 1)], 1)
        # explicit robot-floor pairs (independent worlds): keep pair friction = max(geom, floor)
        if m.npair:
            self._pair_g = np.where(m.pair_geom1 == self._floor_g, m.pair_geom2, m.pair_geom1).astype(np.int64)
            self._pair_f0 = m.geom_friction[self._pair_g].copy()
        else:
            self._pair_g = None

    # ------------------------------------------------------------------ commands
    def set_joint_speeds(self, rad_s: np.ndarray) -> None:
        """(N, J) target speeds in ``self.layout.joint_names`` order, rad/s (persist)."""
        a = np.asarray(rad_s, dtype=np.float64)
        if a.shape != self._cmd.shape:
            raise ValueError(f"expected shape {self._cmd.shape}, got {a.shape}")
        ok = np.isfinite(a) & self._jvalid
        self._cmd[ok] = np.clip(a, -self._max_speed, self._max_speed)[ok]

    def set_joint_speed(self, i: int, name: str, rad_s: float) -> None:
        """One joint (perceptor or effector name) of robot ``i``, rad/s."""
        if not np.isfinite(rad_s):
            return
        c = self.layout.joint_names.index(self.specs[i].joint(name).perceptor)
        m = self._max_speed[i, c]
        self._cmd[i, c] = min(max(float(rad_s), -m), m)

    def joint_speed_commands(self) -> np.ndarray:
        """Current (clamped) commands, (N, J) rad/s (a copy)."""
        return self._cmd.copy()

    def place(self, i: int, x: float, y: float, z: float, heading_deg: float, keep_joints: bool = True) -> None:
        """Trainer move / beam of robot ``i``: torso centre (x, y, z), m, upright, RotZ(heading_deg).

        ``heading_deg`` is the server's move angle A (A = -90 faces +x). Velocities zeroed.
        """
        q, v = self.data.qpos, self.data.qvel
        a = self._root_q[i]
        q[a : a + 3] = (x, y, z)
        q[a + 3 : a + 7] = yaw_quat(heading_deg)
        if not keep_joints:
            cols = self._jvalid[i]
            q[self._jq[i][cols]] = 0.0
        v0, v1 = self._v_range[i]
        v[v0:v1] = 0.0
        self._frp_on[i] = False
        self._drag_skip[i] = True
        self._kin_dirty = True

    def place_facing(self, i: int, x: float, y: float, z: float, facing_deg: float, keep_joints: bool = True) -> None:
        """``place`` with the direction the robot faces (0 = +x, counter-clockwise)."""
        self.place(i, x, y, z, move_angle_from_facing_deg(facing_deg), keep_joints)

    def set_joint_pose(self, i: int, joint_deg: np.ndarray | dict[str, float]) -> None:
        """Set robot ``i``'s joint angles (deg; layout-order array or {name: deg}); joint velocities zeroed."""
        q, v = self.data.qpos, self.data.qvel
        if isinstance(joint_deg, dict):
            for nm, val in joint_deg.items():
                c = self.layout.joint_names.index(self.specs[i].joint(nm).perceptor)
                q[self._jq[i, c]] = np.radians(val)
                v[self._jv[i, c]] = 0.0
        else:
            a = np.asarray(joint_deg, dtype=np.float64)
            cols = self._jvalid[i]
            q[self._jq[i][cols]] = np.radians(a[cols])
            v[self._jv[i][cols]] = 0.0
        self._drag_skip[i] = True
        self._kin_dirty = True

    def place_ball(self, pos_m: Sequence[float], vel_mps: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Ball centre to ``pos_m`` with linear velocity ``vel_mps`` (angular zeroed)."""
        a, b = self._ball_q, self._ball_v
        self.data.qpos[a : a + 3] = pos_m
        self.data.qpos[a + 3 : a + 7] = (1, 0, 0, 0)
        self.data.qvel[b : b + 3] = vel_mps
        self.data.qvel[b + 3 : b + 6] = 0.0
        self._drag_skip[-1] = True
        self._kin_dirty = True

    # ------------------------------------------------------------------ per-robot state
    #: Per-robot sensor memory: ACC lag (``v_prev``, ``acc``), auto-disable idle count, FRP hold.
    SENSOR_STATE = ("v_prev", "acc", "idle", "frp_on", "frp_f", "frp_c")

    def qpos_range(self, i: int) -> tuple[int, int]:
        """``data.qpos`` slice bounds of robot ``i``: root (3 position + 4 quaternion) then its hinges."""
        return self._q_range[i]

    def qvel_range(self, i: int) -> tuple[int, int]:
        """``data.qvel`` (dof) slice bounds of robot ``i``: root (6) then its hinges."""
        return self._v_range[i]

    def ball_qvel_range(self) -> tuple[int, int]:
        """``data.qvel`` (dof) slice bounds of the ball's free joint (6)."""
        return self._ball_v, self._ball_v + 6

    def clear_solver_state(self, i: int) -> None:
        """Forget robot ``i``'s solver warm start, accelerations and applied forces.

        Zeroes ``data.qacc_warmstart``, ``qacc`` and ``qfrc_applied`` of its dofs and
        ``xfrc_applied`` of its bodies (a diverged robot's NaNs would otherwise survive a
        placement and poison the next solve)."""
        a, b = self._v_range[i]
        d = self.data
        d.qacc_warmstart[a:b] = 0.0
        d.qacc[a:b] = 0.0
        d.qfrc_applied[a:b] = 0.0
        d.xfrc_applied[self._robot_body_ids(i)[1]] = 0.0

    def clear_ball_solver_state(self) -> None:
        """Forget the ball's solver warm start and accelerations (``data.qacc_warmstart`` and
        ``qacc`` of its 6 dofs), as in a freshly built World. Its applied forces are left:
        ``step()`` rewrites the ball's drag and ``place_ball`` zeroes the next one."""
        a, b = self.ball_qvel_range()
        self.data.qacc_warmstart[a:b] = 0.0
        self.data.qacc[a:b] = 0.0

    def shift_robot_x(self, i: int, dx_m: float) -> None:
        """Move robot ``i`` by ``dx_m`` along x (orientation and joints kept), velocities zeroed.

        Unlike ``place``, the FRP memory and this cycle's drag are left as they are (a push,
        not a beam)."""
        self.data.qpos[self._root_q[i]] += dx_m
        a, b = self._v_range[i]
        self.data.qvel[a:b] = 0.0
        self._kin_dirty = True

    def reset_robot_state(self, i: int) -> None:
        """Robot ``i``'s sensor and motor memory as right after a fresh start at rest.

        Accelerometer (0, 0, 9.81) with no lag from the motion before (the previous torso
        velocity is taken as 0: call it after a placement zeroed the velocities), no foot
        contact average, auto-disable idle count 0 and not frozen, zero joint commands, and
        the motors' compliance compensation (previous substep's soft-row offset, see
        ``config.motor_compensate``) at zero, as in a freshly built World. Leaves the
        FRP contact flags (``place`` clears them), the pose and the solver state alone."""
        self._v_prev[i] = 0.0  # the placement zeroed the velocity: no acceleration spike next cycle
        self._acc[i] = (0.0, 0.0, GRAVITY_MPS2)
        self._idle[i] = 0
        self.frozen[i] = False
        self._cmd[i] = 0.0
        self._frp_f[i] = 0.0
        self._frp_c[i] = 0.0
        if self._motor_comp is not None:  # None when PhysicsConfig.motor_compensate is off
            self._motor_comp[self._flat_robot == i] = 0.0

    def sensor_state(self, i: int) -> dict[str, np.ndarray]:
        """A copy of robot ``i``'s sensor memory (keys ``SENSOR_STATE``), e.g. to carry a
        robot into a rebuilt World with ``load_sensor_state``."""
        return {name: np.copy(getattr(self, "_" + name)[i]) for name in self.SENSOR_STATE}

    def load_sensor_state(self, i: int, state: dict[str, np.ndarray]) -> None:
        """Set robot ``i``'s sensor memory from ``sensor_state()`` of this or another World;
        entries whose shape does not fit this World's layout (other force sensors) are skipped."""
        for name, value in state.items():
            a = getattr(self, "_" + name)
            if a.shape[1:] == np.shape(value):
                a[i] = value

    def refresh_kinematics(self) -> None:
        """Body poses (``data.xpos``/``xmat``/...) of the current state: ``mj_kinematics`` if
        anything moved since the last pass, else nothing (the perception does the same)."""
        self._kin()

    # ------------------------------------------------------------------ stepping
    def _torso_v(self) -> np.ndarray:
        return self.data.qvel[self._root_v3]

    def _torso_rot_from_q(self) -> np.ndarray:
        return quat_to_mat(self.data.qpos[self._root_q4])

    def step(self) -> None:
        """Advance every robot by one 0.02 s server cycle."""
        m, d, cfg = self.model, self.data, self.config
        # wake-up: any non-zero command (or a contact from another robot / the ball)
        cmd_nonzero = (self._cmd != 0.0).any(axis=1)
        wake = self.frozen & (cmd_nonzero | self._wake_contact)
        if wake.any():
            self.frozen &= ~wake
            self._idle[wake] = 0
        # pre-physics pass: accelerometer (lags one step), then actuators and drag
        v_now = d.qvel[self._root_v3]
        acc = accelerometer(v_now, self._v_prev, self._torso_rot_from_q(), CYCLE_S)
        self._v_prev = v_now
        cmd = self._cmd[self._jvalid]
        # drag reads body poses: refresh them so that the physics never depends on whether
        # someone (perception, monitor, a trainer) read poses since the last step
        self._kin()
        self._apply_drag()
        if self._pair_g is not None:
            gf = m.geom_friction[self._pair_g]
            if (gf != self._pair_f0).any():  # a trainer changed robot geom friction
                self._pair_f0 = gf.copy()
                mix = np.maximum(gf, m.geom_friction[self._floor_g])
                m.pair_friction[:] = mix[:, [0, 0, 1, 2, 2]]
        frozen_idx = np.nonzero(self.frozen)[0]
        saved = [(d.qpos[slice(*self._q_range[i])].copy()) for i in frozen_idx]
        qpos_before = d.qpos.copy()
        # physics
        n_own = self.n * self._n_sensors
        sums = np.zeros((n_own, 8))  # per foot sensor: force (3), weighted point (3), weight, count
        self._wake_contact[:] = False
        h = cfg.timestep_s
        budget = self._torque_budget()
        mode = cfg.motor_budget
        if mode != "cycle":
            step_budget = self.torque_limit_nm[self._jvalid] * h
            budget = np.zeros_like(step_budget)
        for _ in range(cfg.substeps):
            if mode == "substep":
                budget = step_budget.copy()
            elif mode == "carry":  # unused impulse carries over, never spent ahead
                budget += step_budget
            self._motor_substep(cmd, h, budget)
            if d.ncon:
                self._foot_contacts(sums)
        for i, qs in zip(frozen_idx, saved):
            d.qpos[slice(*self._q_range[i])] = qs
            d.qvel[slice(*self._v_range[i])] = 0.0
        self._guard_divergence(qpos_before)
        self._kin_dirty = True
        # sensors of this cycle
        sl = self._n_sensors
        k = cfg.substeps
        on = (sums[:, 7] > 0).reshape(self.n, sl) & self._svalid
        f_avg = (sums[:, 0:3] / k).reshape(self.n, sl, 3)
        c_avg = (sums[:, 3:6] / np.maximum(sums[:, 6], 1e-12)[:, None]).reshape(self.n, sl, 3)
        if frozen_idx.size:
            live = ~self.frozen
            self._frp_on[live] = on[live]
            self._frp_f[live] = np.where(on[..., None], f_avg, 0.0)[live]
            self._frp_c[live] = np.where(on[..., None], c_avg, 0.0)[live]
            acc[self.frozen] = (0.0, 0.0, GRAVITY_MPS2)
        else:
            self._frp_on[:] = on
            self._frp_f[:] = np.where(on[..., None], f_avg, 0.0)
            self._frp_c[:] = np.where(on[..., None], c_avg, 0.0)
        self._acc = acc
        self.cycle += 1
        self.vision_phase += 1
        if cfg.autodisable:
            self._update_autodisable(cmd_nonzero)

    #: No NAO dof reaches this legitimately (motors stop at 6.1-8.8 rad/s; impact spikes of a
    #: light arm body were seen above 200 rad/s and die out), rad/s or m/s.
    DIVERGENCE_SPEED = 1000.0

    def _guard_divergence(self, qpos_before: np.ndarray) -> None:
        """Restore a robot whose simulation blew up to its pose before this cycle, at rest.

        MuJoCo resets the *whole* model when a state turns non-finite, so one exploding
        robot (e.g. arms jammed against the floor under saturated motors) would teleport
        every robot of the field. Catching the runaway early keeps it local; each event
        is counted in ``diverged`` and logged.
        """
        d = self.data
        v = np.abs(d.qvel)
        bad_dof = ~(v <= self.DIVERGENCE_SPEED)  # also catches nan
        if not bad_dof.any():
            return
        for i in np.unique(self._dof_robot[bad_dof]):
            if i < 0:
                continue
            q, vr = slice(*self._q_range[i]), slice(*self._v_range[i])
            d.qpos[q] = qpos_before[q]
            d.qvel[vr] = 0.0
            self.diverged[i] += 1
            log.warning("robot %d: physics diverged in cycle %d; restored its previous pose at rest", i, self.cycle)

    def _torque_budget(self) -> np.ndarray:
        """Per-motor impulse budget of this cycle (flat motors), N*m*s."""
        return self.torque_limit_nm[self._jvalid] * CYCLE_S

    def _apply_drag(self) -> None:
        """Server drag: F = -c v, T = -c w on every body (robots and ball).

        Uses the body velocities MuJoCo computed at the start of the previous cycle's last
        substep (``cvel``; no extra kinematics pass), i.e. one substep older than the
        server's pre-physics pass -- irrelevant at c = 0.01.

        Set once per cycle (the server's pre-physics pass) in ``xfrc_applied``; zero for
        a robot (or the ball) whose velocities were reset since (``place``)."""
        d = self.data
        rows = self._drag_rows
        cv = d.cvel[rows]
        r = d.xipos[rows] - d.subtree_com[self._drag_rows_root]
        w0, w1, w2 = cv[:, 0], cv[:, 1], cv[:, 2]
        r0, r1, r2 = r[:, 0], r[:, 1], r[:, 2]
        out = np.empty((r.shape[0], 6))
        # v = v_c + w x r (cvel is the velocity of the point at the tree's com)
        out[:, 0] = cv[:, 3] + w1 * r2 - w2 * r1
        out[:, 1] = cv[:, 4] + w2 * r0 - w0 * r2
        out[:, 2] = cv[:, 5] + w0 * r1 - w1 * r0
        out[:, 3:] = cv[:, :3]
        out *= self._drag_coef  # (c_lin v, c_ang w)
        np.negative(out, out=out)
        f = d.xfrc_applied
        f[rows] = out
        if self._drag_skip.any():
            f[self._drag_b[self._drag_skip[self._drag_robot]]] = 0.0
            self._drag_skip[:] = False

    def _motor_substep(self, cmd: np.ndarray, h: float, budget: np.ndarray) -> None:
        """One MuJoCo substep with ODE-like velocity motors.

        Each hinge's motor is an equality row (reference q + v*h, reaches ``v`` within the
        substep). Like ODE's motor row (FMax 10 N*m over a 0.02 s step) a motor may spend at
        most ``torque_limit * cycle`` of impulse per cycle (``budget``, per motor, N*m*s,
        updated in place). A motor whose row would need more than its remaining budget
        is switched off for this substep and applies exactly the remaining budget
        instead (re-solved before integrating, so the limit is never exceeded).
        """
        m, d = self.model, self.data
        ref = d.qpos[self._jq_flat] + cmd * h
        if self._motor_comp is not None:
            ref += self._motor_comp
        m.eq_data[self._eq_sel, 0] = ref
        limit = np.maximum(budget, 0.0) * (1.0 / h)  # N*m allowed in this substep
        active = limit > 0.0
        all_active = bool(active.all())
        if all_active:
            if not self._eq_all_on:
                d.eq_active[self._eq_flat] = 1
                self._eq_all_on = True
        else:
            d.eq_active[self._eq_flat] = active
            self._eq_all_on = False
        if self._sat_applied:
            d.qfrc_applied[self._jv_flat] = 0.0
            self._sat_applied = False
        mujoco.mj_forward(m, d)
        neq = self._eq_flat.size
        if all_active and d.nefc >= neq and d.efc_type[neq - 1] == self._efc_equality:
            # fast path: the motor rows are the first efc rows, in equality-id order
            f = d.efc_force[:neq]
            f_abs = np.abs(f)
            rows = self._eq_row_sel
            if not (f_abs > limit[rows]).any():
                budget[rows] -= f_abs * h
                if self._motor_comp is not None:
                    # the soft row reaches aref - R*f: shift the next reference by R*f/k
                    self._motor_comp[rows] = d.efc_R[:neq] * f * self._motor_k_inv
                self._integrate(m, d)
                return
        if self._motor_comp is not None:
            self._motor_comp[:] = 0.0
        sat_torque = np.zeros_like(cmd)
        eq = self._efc_equality
        applied = d.qfrc_applied.copy()
        for it in range(6):
            if it:
                self._resolve(applied)
            nefc = d.nefc
            rows = np.nonzero(d.efc_type[:nefc] == eq)[0]
            flat = self._eq_to_flat[d.efc_id[rows]]
            f = d.efc_force[rows]
            ok = flat >= 0
            flat, f = flat[ok], f[ok]
            over = np.abs(f) > limit[flat]
            # active set: a switched-off motor whose limit torque would carry the joint past
            # its target speed needs less than the limit -> switch its row back on
            sat = np.nonzero(sat_torque != 0.0)[0]
            back = np.zeros(0, np.int64)
            if sat.size:
                jv = self._jv_flat[sat]
                v_end = d.qvel[jv] + h * d.qacc[jv]
                back = sat[(v_end - cmd[sat]) * np.sign(sat_torque[sat]) > 0.0]
            if not over.any() and back.size == 0:
                break
            if it == 5:
                break
            if back.size:
                sat_torque[back] = 0.0
                active[back] = True
                d.eq_active[self._eq_flat[back]] = 1
                d.qfrc_applied[self._jv_flat[back]] = 0.0
            hit = flat[over]
            sat_torque[hit] = np.sign(f[over]) * limit[hit]
            active[hit] = False
            d.eq_active[self._eq_flat[hit]] = 0
            d.qfrc_applied[self._jv_flat[hit]] = sat_torque[hit]
            self._eq_all_on = False
            self._sat_applied = True
        used = np.zeros_like(cmd)
        used[flat] = np.abs(f)
        used[~active] = np.abs(sat_torque[~active])
        budget -= used * h
        self._integrate(m, d)

    def _resolve(self, applied: np.ndarray) -> None:
        """``mj_forward`` after a change of only ``eq_active`` and ``qfrc_applied``.

        ``applied`` is the ``qfrc_applied`` of the last solve (updated here). Positions and
        velocities are those of the substep's ``mj_forward``, so kinematics, inertia
        (factorised M), collisions, transmission, passive, bias and actuator forces are
        unchanged; only what depends on the set of equality rows or on ``qfrc_applied`` is
        redone, in ``mj_forward``'s order: constraint rows and islands, their references
        (``efc_vel``, ``efc_aref``), ``qfrc_smooth``/``qacc_smooth``, the solver and the
        acceleration sensors. Bitwise identical to a full ``mj_forward`` from the same warm
        start (``benchmarks/check_resolve_exact.py``).

        The solver is warm-started from the solution it is correcting (``qacc`` of the last
        solve), not from the substep's warm start: only the islands of robots whose motors
        changed move, so the others converge at once (sprinting robots: Newton iterations
        per re-solve 39 -> 5.6 for 32 robots, -14 % CPU per env step). The result equals the
        cold re-solve to the solver tolerance (replay metrics change in the 6th digit).

        ``qfrc_smooth`` changes only at the dofs whose ``qfrc_applied`` changed (motor
        dofs); MuJoCo adds ``xfrc_applied`` body by body into the dofs of each body's chain,
        so such a dof's sum is recomputed exactly (same terms, same order) from only the
        bodies of its subtree; the other dofs keep their value.
        """
        m, d = self.model, self.data
        d.qacc_warmstart[:] = d.qacc
        mujoco.mj_makeConstraint(m, d)
        mujoco.mj_island(m, d)
        mujoco.mj_projectConstraint(m, d)
        mujoco.mj_referenceConstraint(m, d)
        changed = np.nonzero(d.qfrc_applied.view(np.int64) != applied.view(np.int64))[0]
        if changed.size:
            k = self._dof_motor[changed]
            if (k >= 0).all():
                keep = self._motor_subtree[k].any(axis=0)
                smooth = d.qfrc_smooth.copy()
                xf = d.xfrc_applied
                xf_all = xf.copy()
                xf[~keep] = 0.0
                mujoco.mj_fwdAcceleration(m, d)  # exact at `changed` only
                xf[:] = xf_all
                smooth[changed] = d.qfrc_smooth[changed]
                d.qfrc_smooth[:] = smooth
                mujoco.mj_solveM(m, d, d.qacc_smooth.reshape(1, -1), smooth.reshape(1, -1))
            else:
                mujoco.mj_fwdAcceleration(m, d)
            applied[:] = d.qfrc_applied
        mujoco.mj_fwdConstraint(m, d)
        if not m.opt.disableflags & self._dsbl_sensor:
            d.flg_rnepost = 0
            mujoco.mj_sensorAcc(m, d)

    def _update_autodisable(self, cmd_nonzero: np.ndarray) -> None:
        cfg, v = self.config, np.abs(self.data.qvel)
        cand = ~self.frozen & ~cmd_nonzero
        self._idle[~self.frozen & cmd_nonzero] = 0
        if not cand.any():
            return
        lin = v[self._root_v3].max(axis=1)
        ang = v[self._ang_dofs].max(axis=1)
        still = (lin <= cfg.autodisable_linear_mps) & (ang <= cfg.autodisable_angular_rad_s)
        self._idle[cand & ~still] = 0
        inc = cand & still
        self._idle[inc] += 1
        freeze = inc & (self._idle >= cfg.autodisable_steps)
        for i in np.nonzero(freeze)[0]:
            self.frozen[i] = True
            a, b = self._v_range[i]
            self.data.qvel[a:b] = 0.0

    def _foot_contacts(self, sums: np.ndarray) -> None:
        """Add this substep's foot contacts to the per-sensor ``sums`` (S_total, 8) of
        :func:`simulator.sensors.foot_contact_sums` (force and |force|-weighted point in the foot frame)."""
        d = self.data
        con = d.contact
        g = con.geom
        o1 = self._geom_owner[g[:, 0]]
        o2 = self._geom_owner[g[:, 1]]
        if not self.independent:
            r1, r2 = self._geom_robot[g[:, 0]], self._geom_robot[g[:, 1]]
            other = (r1 >= 0) & (r2 >= 0) & (r1 != r2) | ((r1 >= 0) & (g[:, 1] == self._ball_g)) | (
                (r2 >= 0) & (g[:, 0] == self._ball_g)
            )
            if other.any():
                self._wake_contact[r1[other & (r1 >= 0)]] = True
                self._wake_contact[r2[other & (r2 >= 0)]] = True
        is1 = o1 >= 0
        any1 = bool(is1.any())  # a foot as geom1 (the floor pairs put it second)
        sel = np.flatnonzero(is1 | (o2 >= 0)) if any1 else np.flatnonzero(o2 >= 0)
        if sel.size == 0:
            return
        adr = con.efc_address[sel]
        if adr.min() < 0:
            ok = adr >= 0
            sel, adr = sel[ok], adr[ok]
            if sel.size == 0:
                return
        f_c = d.efc_force[adr[:, None] + self._ar3]
        frame = con.frame[sel].reshape(-1, 3, 3)
        f_on_g2 = np.einsum("cji,cj->ci", frame, f_c)  # contact frame -> world, force on geom2
        if any1:
            is1 = is1[sel]
            owner = np.where(is1, o1[sel], o2[sel])
            force = np.where(is1[:, None], -f_on_g2, f_on_g2)
        else:
            owner, force = o2[sel], f_on_g2
        body = self._foot_b_flat[owner]
        sums += foot_contact_sums(owner, sums.shape[0], force, con.pos[sel], d.xpos[body], d.xmat[body].reshape(-1, 3, 3))

    # ------------------------------------------------------------------ perception
    def _kin(self) -> None:
        if self._kin_dirty:
            mujoco.mj_kinematics(self.model, self.data)
            self._kin_dirty = False

    def joint_deg(self) -> np.ndarray:
        """(N, J) joint angles in layout order, deg (unrounded; 0 for missing columns)."""
        out = np.degrees(self.data.qpos[self._jq])
        if self._jmissing is not None:
            out[self._jmissing] = 0.0
        return out

    def perceive(self, players: Any = None, own_index: np.ndarray | None = None) -> PerceptionBatch:
        """The perception of every robot after the last ``step()`` (see class docstring).

        ``players``/``own_index`` are passed to ``simulator.vision.observe`` (shared field);
        the full vision result of the last vision cycle is kept in ``self.last_vision``.
        """
        n = self.n
        gyr = np.degrees(self.data.qvel[self._root_w3])
        if self.frozen.any():
            gyr[self.frozen] = 0.0
        b = PerceptionBatch.zeros(  # the non-vision fields computed here, the vision ones empty
            n,
            self.layout,
            time_s=np.full(n, round(self.cycle * CYCLE_S, 2)),
            game_time_s=np.array(self.game_time_s, np.float64),
            play_mode=np.array(self.play_mode, np.int16),
            gyro_dps=np.round(gyr, 2),
            acc_mps2=np.round(self._acc, 2),
            joint_deg=np.round(self.joint_deg(), 2),
            force_contact=self._frp_on.copy(),
            force_c_m=np.round(self._frp_c, 2),
            force_f_n=np.round(self._frp_f, 2),
        )
        if self._vision_mod is not None:
            see = (self.vision_phase % VISION_INTERVAL) == 0
            if see.any():
                idx = np.nonzero(see)[0]
                self._kin()
                obs = self._vision_mod.observe(
                    self.head_pos_m()[idx],
                    self.head_rotation()[idx],
                    np.broadcast_to(self.ball_pos_m(), (idx.size, 3)),
                    self.rng,
                    self.cal_offset_m[idx],
                    self.vision_noise,
                    players=players,
                    own_index=None if own_index is None else np.asarray(own_index)[idx],
                )
                if idx.size == n:  # every robot sees (the usual case): plain copies
                    b.vision[:] = True
                    for key in _VISION_KEYS:
                        getattr(b, key)[...] = obs[key]
                else:
                    b.vision[idx] = True
                    for key in _VISION_KEYS:
                        getattr(b, key)[idx] = obs[key]
                obs["robots"] = idx
                self.last_vision = obs
        return b

    # ------------------------------------------------------------------ ground truth
    def torso_pos_m(self) -> np.ndarray:
        """(N, 3) torso centres, world, m."""
        return self.data.qpos[self._root_q3]

    def torso_rotation(self) -> np.ndarray:
        """(N, 3, 3) world-from-torso (model frame x right, y forward, z up)."""
        return self._torso_rot_from_q()

    def torso_vel_mps(self) -> np.ndarray:
        """(N, 3) torso linear velocity, world, m/s."""
        return self._torso_v()

    def torso_angvel_rad_s(self) -> np.ndarray:
        """(N, 3) torso angular velocity in the torso frame, rad/s."""
        return self.data.qvel[self._root_v3 + 3]

    def facing_deg(self) -> np.ndarray:
        """(N,) world direction of the torso's forward (+y) axis projected on the ground, deg (0 = +x)."""
        r = self.torso_rotation()
        return np.degrees(np.arctan2(r[:, 1, 1], r[:, 0, 1]))

    def head_pos_m(self) -> np.ndarray:
        """(N, 3) head centres, world, m (the server's ``mypos`` for the left team)."""
        self._kin()
        return self.data.xpos[self._head_b].copy()

    def head_rotation(self) -> np.ndarray:
        """(N, 3, 3) world-from-head."""
        self._kin()
        return self.data.xmat[self._head_b].reshape(-1, 3, 3).copy()

    def body_pos_m(self, name: str) -> np.ndarray:
        """(N, 3) centre of body ``name`` (e.g. ``rfoot``) of every robot, world."""
        self._kin()
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"r{i}/{name}") for i in range(self.n)]
        return self.data.xpos[ids].copy()

    def body_poses(self, i: int) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """Robot ``i``'s bodies in its spec order: names, (B, 3) centres and (B, 3, 3) world-from-body."""
        self._kin()
        names, ids = self._robot_body_ids(i)
        return names, self.data.xpos[ids].copy(), self.data.xmat[ids].reshape(-1, 3, 3).copy()

    def _robot_body_ids(self, i: int) -> tuple[tuple[str, ...], np.ndarray]:
        """Robot ``i``'s body names in its spec order and their body ids (looked up once)."""
        cached = self._body_ids.get(i)
        if cached is None:
            names = tuple(b.name for b in self.specs[i].bodies)
            ids = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"r{i}/{n}") for n in names])
            cached = self._body_ids[i] = (names, ids)
        return cached

    def com_pos_m(self) -> np.ndarray:
        """(N, 3) whole-robot centre of mass, world."""
        self._kin()
        m, d = self.model, self.data
        out = np.zeros((self.n, 3))
        for i in range(self.n):
            ids = np.nonzero(m.body_rootid == self._torso_b[i])[0]
            w = m.body_mass[ids]
            out[i] = (d.xipos[ids] * w[:, None]).sum(0) / w.sum()
        return out

    def ball_pos_m(self) -> np.ndarray:
        """(3,) ball centre, world."""
        return self.data.qpos[self._ball_q : self._ball_q + 3].copy()

    def ball_rotation(self) -> np.ndarray:
        """(3, 3) world-from-ball."""
        return quat_to_mat(self.data.qpos[None, self._ball_q + 3 : self._ball_q + 7])[0]

    def ball_vel_mps(self) -> np.ndarray:
        """(3,) ball linear velocity, world."""
        return self.data.qvel[self._ball_v : self._ball_v + 3].copy()


# ---------------------------------------------------------------------- two cores
def _shm_layout(n: int, layout: RobotSpec) -> tuple[list[tuple[str, tuple, Any, int]], int]:
    """Field table (name, shape, dtype, byte offset) and total size of a worker's shared block.

    The block holds the (n, J) float64 joint commands (name ``"_cmds"``) followed by every
    :class:`PerceptionBatch` field of ``n`` robots."""
    import dataclasses

    proto = PerceptionBatch.zeros(n, layout)
    table = []
    off = 0
    items = [("_cmds", (n, len(layout.joint_names)), np.dtype(np.float64))]
    items += [(f.name, getattr(proto, f.name).shape, getattr(proto, f.name).dtype) for f in dataclasses.fields(PerceptionBatch)]
    for name_, shape, dt in items:
        off = -(-off // 8) * 8
        table.append((name_, shape, dt, off))
        off += int(np.prod(shape)) * dt.itemsize
    return table, max(off, 8)


def _shm_views(buf, table) -> dict[str, np.ndarray]:
    return {nm: np.ndarray(shape, dtype=dt, buffer=buf, offset=off) for nm, shape, dt, off in table}


def _worker(
    conn, types: list[int], independent: bool, seed: int, config: PhysicsConfig, vision: bool, shm_name: str | None = None
) -> None:
    """Worker process of :class:`ParallelWorld`: serves method calls on its own World.

    With ``shm_name`` the ``cycle_shm`` op exchanges commands and perceptions through a
    shared-memory block (no pickling of arrays)."""
    w = World(types, independent=independent, seed=seed, config=config, vision=vision)
    shm = views = None
    if shm_name is not None:
        from multiprocessing import shared_memory

        shm = shared_memory.SharedMemory(name=shm_name)
        views = _shm_views(shm.buf, _shm_layout(w.n, w.layout)[0])
    while True:
        msg = conn.recv()
        if msg is None:
            break
        op, args = msg
        try:
            if op == "cycle_shm":
                has_cmds, n_steps = args
                if has_cmds:
                    w.set_joint_speeds(views["_cmds"].copy())
                for _ in range(n_steps):
                    w.step()
                p = w.perceive()
                for nm, v in views.items():
                    if nm != "_cmds":
                        v[...] = getattr(p, nm)
                conn.send(("ok", None))
            elif op == "cycle":
                cmds, n_steps = args
                if cmds is not None:
                    w.set_joint_speeds(cmds)
                for _ in range(n_steps):
                    w.step()
                conn.send(("ok", w.perceive()))
            elif op == "cpu_time_s":  # CPU seconds this worker has used (benchmarks)
                import time

                conn.send(("ok", time.process_time()))
            else:
                conn.send(("ok", getattr(w, op)(*args)))
        except Exception as exc:  # report to the parent instead of dying silently
            conn.send(("error", repr(exc)))
    if shm is not None:
        views = None
        shm.close()
    conn.close()


class ParallelWorld:
    """N robots split over ``workers`` processes, each with its own :class:`World` (two cores).

    Robot ``i`` lives in worker ``i // chunk``. Worker k uses seed ``seed + k``, so results
    are deterministic for a given (seed, workers). Batch API:

    * ``cycle(cmds=None, n_steps=1) -> PerceptionBatch`` -- set (N, J) joint speeds (or keep
      them), step every worker in parallel, return the concatenated perception;
    * ``call(method, *args)`` -- run a World method in every worker and return the list of
      results (e.g. ``call("torso_pos_m")``); ``gather(method)`` concatenates array results;
    * ``place(i, ...)``, ``place_facing(i, ...)``, ``set_joint_pose(i, ...)`` route to the
      owning worker with the local index.

    Close with ``close()`` (or use as a context manager).
    """

    def __init__(
        self,
        robot_types: Sequence[int],
        workers: int = 2,
        independent: bool = True,
        seed: int = 0,
        config: PhysicsConfig = DEFAULT_PHYSICS,
        vision: bool = True,
    ) -> None:
        import multiprocessing as mp

        types = [int(t) for t in robot_types]
        self.n = len(types)
        workers = max(1, min(workers, self.n))
        self.chunk = -(-self.n // workers)
        self.layout = nao(4) if 4 in types else nao(types[0])
        from multiprocessing import shared_memory

        ctx = mp.get_context("spawn")
        self._conns = []
        self._procs = []
        self._shms = []
        self._views: list[dict[str, np.ndarray]] = []
        for k in range(workers):
            part = types[k * self.chunk : (k + 1) * self.chunk]
            if not part:
                break
            table, size = _shm_layout(len(part), nao(4) if 4 in part else nao(part[0]))
            shm = shared_memory.SharedMemory(create=True, size=size)
            self._shms.append(shm)
            self._views.append(_shm_views(shm.buf, table))
            a, b = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(b, part, independent, seed + k, config, vision, shm.name), daemon=True)
            p.start()
            self._conns.append(a)
            self._procs.append(p)
        self._sizes = [len(types[k * self.chunk : (k + 1) * self.chunk]) for k in range(len(self._conns))]
        self._fields = [f.name for f in __import__("dataclasses").fields(PerceptionBatch)]

    def _recv(self, conn):
        status, val = conn.recv()
        if status != "ok":
            raise RuntimeError(f"ParallelWorld worker failed: {val}")
        return val

    def cycle(self, cmds: np.ndarray | None = None, n_steps: int = 1) -> PerceptionBatch:
        """Set (N, J) joint speeds, rad/s (None: keep them), step ``n_steps`` cycles in every
        worker at once, and return the concatenated perception."""
        offs = np.cumsum([0] + self._sizes)
        if cmds is not None:
            cmds = np.asarray(cmds, dtype=np.float64)
        for k, c in enumerate(self._conns):
            if cmds is not None:
                self._views[k]["_cmds"][...] = cmds[offs[k] : offs[k + 1]]
            c.send(("cycle_shm", (cmds is not None, n_steps)))
        for c in self._conns:
            self._recv(c)
        vs = self._views
        if len(vs) == 1:
            return PerceptionBatch(**{nm: vs[0][nm].copy() for nm in self._fields})
        return PerceptionBatch(**{nm: np.concatenate([v[nm] for v in vs], axis=0) for nm in self._fields})

    def call(self, method: str, *args: Any) -> list[Any]:
        """``World.method(*args)`` in every worker; the list of their results (worker order)."""
        for c in self._conns:
            c.send((method, args))
        return [self._recv(c) for c in self._conns]

    def gather(self, method: str, *args: Any) -> np.ndarray:
        """``call`` with array results concatenated along the robot axis."""
        return np.concatenate(self.call(method, *args), axis=0)

    def _route(self, method: str, i: int, *args: Any) -> Any:
        k, local = divmod(i, self.chunk)
        self._conns[k].send((method, (local, *args)))
        return self._recv(self._conns[k])

    def place(self, i: int, x: float, y: float, z: float, heading_deg: float, keep_joints: bool = True) -> None:
        """``World.place`` of robot ``i`` in its worker."""
        self._route("place", i, x, y, z, heading_deg, keep_joints)

    def place_facing(self, i: int, x: float, y: float, z: float, facing_deg: float, keep_joints: bool = True) -> None:
        """``World.place_facing`` of robot ``i`` in its worker."""
        self._route("place_facing", i, x, y, z, facing_deg, keep_joints)

    def set_joint_pose(self, i: int, joint_deg: np.ndarray | dict[str, float]) -> None:
        """``World.set_joint_pose`` of robot ``i`` in its worker."""
        self._route("set_joint_pose", i, joint_deg)

    def close(self) -> None:
        """Stop the workers and free the shared memory (idempotent)."""
        for c in self._conns:
            try:
                c.send(None)
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=5)
        self._views = []
        for shm in self._shms:
            try:
                shm.close()
                shm.unlink()
            except (FileNotFoundError, BufferError):
                pass
        self._conns, self._procs, self._shms = [], [], []

    def __enter__(self) -> "ParallelWorld":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
