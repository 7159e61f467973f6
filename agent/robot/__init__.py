"""Robot descriptions. Today: the SimSpark NAO (types 0-4)."""

from agent.robot.nao import LANDMARKS, ROBOT_TYPES, SEEN_PARTS, BodySpec, JointSpec, RobotSpec, nao

__all__ = ["BodySpec", "JointSpec", "LANDMARKS", "ROBOT_TYPES", "RobotSpec", "SEEN_PARTS", "nao", "get_robot"]


def get_robot(robot_type: int = 0) -> RobotSpec:
    """The robot description for a SimSpark heterogeneous type."""
    return nao(robot_type)
