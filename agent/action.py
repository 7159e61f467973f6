"""Indirect joint control (Abreu, Reis, Lau 2019, §3.3).

The policy outputs x in [-1, 1] per body joint (head excluded, message order). Each maps
to a target angle ``(x + 1)(b - a)/2 + a`` inside the joint's range [a, b]; every cycle
the commanded speed is ``(target - angle)/k`` degrees per 20 ms step (k = 7), clipped to
the joint's server speed limit (``max_speed_rad_s * 0.02`` -> 7.035 deg/step for most
joints; type 2's ankle pitch 10.09 and roll 3.98 deg/step), and sent in rad/s.

Schedule: the policy runs when vision arrives (every 3rd cycle); its targets hold for
3 cycles while speeds are recomputed from the current angles every cycle (``TargetHold``).

Keep-alive: the real server stops simulating a robot whose joints are all commanded
exactly 0 (ODE auto-disable; it then hangs in the air after a move). The head joints are
not controlled by the policy, so ``he1`` alternates +-``HEAD_KEEPALIVE_RAD_S`` every cycle
(net motion ~0.01 deg) and ``he2`` gets 0: the full command is never all zeros.
"""

from __future__ import annotations

import numpy as np

from agent.robot import RobotSpec

CYCLE_S = 0.02
DEFAULT_K = 7.0
HEAD_KEEPALIVE_RAD_S = 0.01


def _body_ranges_deg(robot: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
    js = [robot.joint(n) for n in robot.body_joint_names]
    return np.array([j.min_deg for j in js]), np.array([j.max_deg for j in js])


def max_step_deg(robot: RobotSpec) -> np.ndarray:
    """Server speed limit of every body joint in degrees per 20 ms step."""
    return np.degrees([robot.joint(n).max_speed_rad_s * CYCLE_S for n in robot.body_joint_names])


def targets_from_action(x: np.ndarray, robot: RobotSpec) -> np.ndarray:
    """Policy output (N, B) -> target angles (N, B) in degrees (x clipped to [-1, 1])."""
    a, b = _body_ranges_deg(robot)
    return (np.clip(x, -1.0, 1.0) + 1.0) * (b - a) / 2.0 + a


def speeds_from_targets(targets_deg: np.ndarray, joint_deg: np.ndarray, robot: RobotSpec, k: float = DEFAULT_K) -> np.ndarray:
    """Targets and current angles (N, B) of the body joints (deg) -> speeds (N, B) in rad/s."""
    limit = max_step_deg(robot)
    step_deg = np.clip((targets_deg - joint_deg) / k, -limit, limit)
    return np.radians(step_deg) / CYCLE_S


def full_command_rad_s(body_rad_s: np.ndarray, robot: RobotSpec, cycle: int) -> np.ndarray:
    """Body speeds (N, B) -> speeds (N, J) for all effectors in message order, with the
    head keep-alive (he1 = +-0.01 rad/s alternating with ``cycle``, he2 = 0)."""
    n = body_rad_s.shape[0]
    names = robot.joint_names
    out = np.zeros((n, len(names)))
    head = [names.index(h) for h in robot.head_joints]
    body = [i for i in range(len(names)) if i not in head]
    out[:, body] = body_rad_s
    out[:, head[0]] = HEAD_KEEPALIVE_RAD_S if cycle % 2 == 0 else -HEAD_KEEPALIVE_RAD_S
    return out


class TargetHold:
    """Targets set when the policy runs, speeds recomputed every cycle.

    ``due(vision)`` says which robots should run the policy this cycle (vision arrived,
    no targets yet, or ``hold_cycles`` passed without vision); ``set_targets`` stores the
    policy's targets; ``command(joint_deg)`` returns the full effector speeds (N, J) rad/s.
    """

    def __init__(self, robot: RobotSpec, n: int, k: float = DEFAULT_K, hold_cycles: int = 3) -> None:
        self.robot, self.k, self.hold_cycles = robot, k, hold_cycles
        self._head = [robot.joint_names.index(h) for h in robot.head_joints]
        self._body = [i for i in range(len(robot.joint_names)) if i not in self._head]
        self.targets_deg = np.zeros((n, len(self._body)))
        self.has_targets = np.zeros(n, bool)
        self.age = np.zeros(n, np.int64)
        self.cycle = 0

    def due(self, vision: np.ndarray) -> np.ndarray:
        return np.asarray(vision, bool) | ~self.has_targets | (self.age >= self.hold_cycles)

    def set_action(self, x: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Store the targets of policy outputs ``x`` (N, B) for the robots in ``mask``."""
        m = np.ones(self.targets_deg.shape[0], bool) if mask is None else np.asarray(mask, bool)
        self.targets_deg[m] = targets_from_action(np.asarray(x)[m] if np.ndim(x) == 2 else x, self.robot)
        self.has_targets |= m
        self.age[m] = 0

    def command(self, joint_deg: np.ndarray) -> np.ndarray:
        """Effector speeds (N, J) rad/s for this cycle from the current joint angles (N, J)."""
        body = speeds_from_targets(self.targets_deg, joint_deg[:, self._body], self.robot, self.k)
        body = np.where(self.has_targets[:, None], body, 0.0)
        out = full_command_rad_s(body, self.robot, self.cycle)
        self.cycle += 1
        self.age += 1
        return out
