"""Standing placement of one robot: the training envs' reset, shared with the server.

``place_standing`` puts robot ``i`` of a ``simulator.world.World`` upright at (x, y),
facing ``facing_deg`` (0 = +x), joints in ``pose_deg``, soles ``PLACE_CLEARANCE_M``
above the ground, at rest, with the robot's sensor memory restarted as after a fresh
start: accelerometer (0, 0, 9.81) and no lag from the motion before, no foot contact, no
auto-disable idle count, no solver warm start or motor compensation, zero joint commands
(``World.reset_robot_state``). ``SimBatch.reset_rows`` and the server's training placement
(``simulator.game.Game.request_training_placement``) both call it, so both paths start
from bit-identical states. Only the World's public API is used (``simulator/WORLD_API.md``).
"""

from __future__ import annotations

import numpy as np

from agent.robot import RobotSpec
from agent.worldmodel.zpredictor import LegKinematicsZ, ZFeatures, ZPredictor

#: Extra clearance when placing a robot on its soles, m.
PLACE_CLEARANCE_M = 0.002


def standing_torso_z_m(robot: RobotSpec, pose_deg: np.ndarray, z_predictor: ZPredictor | None = None) -> float:
    """Torso-centre height that puts the lowest sole corner on the ground, torso upright."""
    zp = z_predictor or LegKinematicsZ(robot)
    return float(zp.predict(ZFeatures.upright_at_rest(pose_deg, len(robot.force_sensors)))[0])


def robot_dofs(world, i: int) -> np.ndarray:
    """Velocity (dof) indices of robot ``i``: root (6) then its hinges."""
    return np.arange(*world.qvel_range(i))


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


def place_standing(world, i: int, x_m: float, y_m: float, facing_deg: float, pose_deg: np.ndarray, z_m: float,
                   dofs: np.ndarray | None = None, bodies: np.ndarray | None = None) -> None:
    """Place robot ``i`` standing in ``pose_deg`` ((J,) layout order) with its torso centre at
    ``z_m`` (``standing_torso_z_m + PLACE_CLEARANCE_M`` for soles on the ground)."""
    clear_solver_state(world, robot_dofs(world, i) if dofs is None else dofs, robot_bodies(world, i) if bodies is None else bodies)
    world.set_joint_pose(i, np.asarray(pose_deg, float))
    world.place_facing(i, float(x_m), float(y_m), float(z_m), float(facing_deg), keep_joints=True)
    world.reset_robot_state(i)  # sensors, FRP averages, motor compensation: as a fresh World


def place_ball_at_rest(world, pos_m) -> None:
    """The ball at ``pos_m``, still, without solver warm start (as in a freshly built World)."""
    world.place_ball(pos_m, (0.0, 0.0, 0.0))
    a, b = world.ball_qvel_range()
    world.data.qacc_warmstart[a:b] = 0.0
    world.data.qacc[a:b] = 0.0
