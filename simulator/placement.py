"""Standing placement of one robot: the training envs' reset, shared with the server.

``place_standing`` puts robot ``i`` of a ``simulator.world.World`` upright at (x, y),
facing ``facing_deg`` (0 = +x), joints in ``pose_deg``, soles ``PLACE_CLEARANCE_M``
above the ground, at rest, with the robot's sensor memory restarted as after a fresh
start: accelerometer (0, 0, 9.81) and no lag from the motion before, no foot contact, no
auto-disable idle count, no solver warm start or motor compensation, zero joint commands. ``SimBatch.reset_rows``
and the server's training placement (``simulator.game.Game.request_training_placement``)
both call it, so both paths start from bit-identical states.

Note for the World's owner: the sensor-memory reset touches World internals
(``_v_prev``, ``_acc``, ``_idle``, ``_cmd``, ``_frp_f``/``_frp_c``, ``_motor_comp`` via
``_flat_robot``); a public ``World.reset_robot_state(i)`` should
replace that block.
"""

from __future__ import annotations

import numpy as np

from agent.robot import RobotSpec
from agent.worldmodel.zpredictor import LegKinematicsZ, ZFeatures, ZPredictor

#: Extra clearance when placing a robot on its soles, m.
PLACE_CLEARANCE_M = 0.002
GRAVITY_MPS2 = 9.81


def standing_torso_z_m(robot: RobotSpec, pose_deg: np.ndarray, z_predictor: ZPredictor | None = None) -> float:
    """Torso-centre height that puts the lowest sole corner on the ground, torso upright."""
    zp = z_predictor or LegKinematicsZ(robot)
    j = np.asarray(pose_deg, float)[None]
    n_s = len(robot.force_sensors)
    f = ZFeatures(j, np.eye(3)[None], np.zeros((1, 3)), np.array([[0.0, 0.0, GRAVITY_MPS2]]), np.zeros((1, n_s), bool),
                  np.zeros((1, n_s, 3)), np.zeros((1, n_s, 3)))
    return float(zp.predict(f)[0])


def robot_dofs(world, i: int) -> np.ndarray:
    """Velocity (dof) indices of robot ``i``: root (6) then its hinges."""
    import mujoco

    m = world.model
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"r{i}/root")
    a = int(m.jnt_dofadr[root])
    return np.arange(a, a + 6 + len(world.specs[i].joints))


def robot_bodies(world, i: int) -> np.ndarray:
    """Body ids of robot ``i``."""
    import mujoco

    m = world.model
    return np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"r{i}/{b.name}") for b in world.specs[i].bodies])


def clear_solver_state(world, dofs: np.ndarray, bodies: np.ndarray) -> None:
    """Forget the solver warm start and applied forces of these dofs / bodies (a diverged
    robot's NaNs would otherwise survive the placement and poison the next solve)."""
    d = world.data
    d.qacc_warmstart[dofs] = 0.0
    d.qacc[dofs] = 0.0
    d.qfrc_applied[dofs] = 0.0
    d.xfrc_applied[bodies] = 0.0


def reset_sensor_memory(world, i: int) -> None:
    """Robot ``i``'s sensors and motor memory as right after a placement at rest (see the
    module docstring): also the foot-pressure averages and the motors' compliance
    compensation (``World._motor_comp``: the previous substep's soft-row offset, carried
    into the next motor reference), which a freshly built World starts at zero; left over
    from the motion before, it would make the first steps after a placement depend on
    what the robot did before it (an env reset after an episode, the server's robot
    after init and warm-up)."""
    world._v_prev[i] = 0.0  # the placement zeroed the velocity: no acceleration spike next cycle
    world._acc[i] = (0.0, 0.0, GRAVITY_MPS2)
    world._idle[i] = 0
    world.frozen[i] = False
    world._cmd[i] = 0.0
    world._frp_f[i] = 0.0
    world._frp_c[i] = 0.0
    comp = getattr(world, "_motor_comp", None)  # None when PhysicsConfig.motor_compensate is off
    if comp is not None:
        comp[world._flat_robot == i] = 0.0


def place_standing(world, i: int, x_m: float, y_m: float, facing_deg: float, pose_deg: np.ndarray, z_m: float,
                   dofs: np.ndarray | None = None, bodies: np.ndarray | None = None) -> None:
    """Place robot ``i`` standing in ``pose_deg`` ((J,) layout order) with its torso centre at
    ``z_m`` (``standing_torso_z_m + PLACE_CLEARANCE_M`` for soles on the ground)."""
    clear_solver_state(world, robot_dofs(world, i) if dofs is None else dofs, robot_bodies(world, i) if bodies is None else bodies)
    world.set_joint_pose(i, np.asarray(pose_deg, float))
    world.place_facing(i, float(x_m), float(y_m), float(z_m), float(facing_deg), keep_joints=True)
    reset_sensor_memory(world, i)


def place_ball_at_rest(world, pos_m) -> None:
    """The ball at ``pos_m``, still, without solver warm start (as in a freshly built World)."""
    world.place_ball(pos_m, (0.0, 0.0, 0.0))
    b = int(world._ball_v)
    world.data.qacc_warmstart[b:b + 6] = 0.0
    world.data.qacc[b:b + 6] = 0.0
