"""Standing placement of one robot: the training envs' reset, shared with the server.

``place_standing`` puts robot ``i`` of a ``simulator.world.World`` upright at (x, y),
facing ``facing_deg`` (0 = +x), joints in ``pose_deg``, soles ``PLACE_CLEARANCE_M``
above the ground, at rest, with the robot's sensor memory restarted as after a fresh
start: accelerometer (0, 0, 9.81) and no lag from the motion before, no foot contact, no
auto-disable idle count, no solver warm start or motor compensation, zero joint commands
(``World.clear_solver_state``, ``World.reset_robot_state``). ``SimBatch.reset_rows`` and
the server's training placement (``simulator.game.Game.request_training_placement``) both
call it, so both paths start from bit-identical states. Only the World's public API is used (``simulator/WORLD_API.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from agent.robot import RobotSpec
from agent.worldmodel.zpredictor import LegKinematicsZ, ZFeatures, ZPredictor

if TYPE_CHECKING:
    from simulator.world import World

#: Extra clearance when placing a robot on its soles, m.
PLACE_CLEARANCE_M = 0.002


def standing_torso_z_m(robot: RobotSpec, pose_deg: np.ndarray, z_predictor: ZPredictor | None = None) -> float:
    """Torso-centre height that puts the lowest sole corner on the ground, torso upright."""
    zp = z_predictor or LegKinematicsZ(robot)
    return float(zp.predict(ZFeatures.upright_at_rest(pose_deg, len(robot.force_sensors)))[0])


def place_standing(world: World, i: int, x_m: float, y_m: float, facing_deg: float, pose_deg: np.ndarray, z_m: float) -> None:
    """Place robot ``i`` standing in ``pose_deg`` ((J,) layout order) with its torso centre at
    ``z_m`` (``standing_torso_z_m + PLACE_CLEARANCE_M`` for soles on the ground)."""
    world.clear_solver_state(i)  # a diverged robot's NaNs must not survive the placement
    world.set_joint_pose(i, np.asarray(pose_deg, float))
    world.place_facing(i, float(x_m), float(y_m), float(z_m), float(facing_deg), keep_joints=True)
    world.reset_robot_state(i)  # sensors, FRP averages, motor compensation: as a fresh World


def place_ball_at_rest(world: World, pos_m: Sequence[float]) -> None:
    """The ball at ``pos_m``, still, without solver warm start (as in a freshly built World)."""
    world.place_ball(pos_m, (0.0, 0.0, 0.0))
    world.clear_ball_solver_state()
