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

from dataclasses import dataclass

import numpy as np

from agent.constants import CYCLE_S
from agent.robot import RobotSpec

#: Indirect-control divisor: speed = (target - angle) / k deg per cycle (paper §3.3).
DEFAULT_K = 7.0
HEAD_KEEPALIVE_RAD_S = 0.01


@dataclass(frozen=True)
class JointTables:
    """Per-robot constants of the action mapping, computed once per ``RobotSpec``.

    Arrays are read-only; get them with ``joint_tables(robot)`` (cached on the spec)."""

    min_deg: np.ndarray  # (B,) body joint lower limits, deg
    max_deg: np.ndarray  # (B,) upper limits, deg
    half_span_deg: np.ndarray  # (B,) (max - min) / 2
    max_step_deg: np.ndarray  # (B,) server speed limit per 20 ms step, deg
    min_step_deg: np.ndarray  # (B,) -max_step_deg
    head_index: tuple[int, ...]  # indices of the head joints in message order
    body_index: np.ndarray  # (B,) indices of the body joints in message order
    n_joints: int

    @classmethod
    def from_robot(cls, robot: RobotSpec) -> "JointTables":
        names = robot.joint_names
        js = [robot.joint(n) for n in robot.body_joint_names]
        lo = np.array([j.min_deg for j in js], float)
        hi = np.array([j.max_deg for j in js], float)
        head = tuple(names.index(h) for h in robot.head_joints)
        body = np.array([i for i in range(len(names)) if i not in head], np.intp)
        step = np.degrees([j.max_speed_rad_s * CYCLE_S for j in js])
        half, neg = (hi - lo) / 2.0, -step
        for a in (lo, hi, half, step, neg, body):
            a.flags.writeable = False
        return cls(lo, hi, half, step, neg, head, body, len(names))


#: Attribute under which ``joint_tables`` caches its result on a ``RobotSpec`` instance
#: (outside the dataclass fields: equality, hashing and repr are unaffected).
_TABLES_ATTR = "_agent_action_joint_tables"


def joint_tables(robot: RobotSpec) -> JointTables:
    """The action constants of ``robot``, built on first use and cached on the spec."""
    tables = robot.__dict__.get(_TABLES_ATTR)
    if tables is None:
        tables = JointTables.from_robot(robot)
        object.__setattr__(robot, _TABLES_ATTR, tables)  # frozen dataclass: a cache, not a field
    return tables


def max_step_deg(robot: RobotSpec) -> np.ndarray:
    """Server speed limit of every body joint in degrees per 20 ms step."""
    return joint_tables(robot).max_step_deg.copy()


def targets_from_action(x: np.ndarray, robot: RobotSpec) -> np.ndarray:
    """Policy output (N, B) -> target angles (N, B) in degrees (x clipped to [-1, 1])."""
    t = joint_tables(robot)
    out = (np.minimum(np.maximum(x, -1.0), 1.0) + 1.0) * t.half_span_deg  # == (clip(x) + 1)(b - a)/2 exactly
    out += t.min_deg
    return out


def action_from_targets(targets_deg: np.ndarray, robot: RobotSpec) -> np.ndarray:
    """Target angles (N, B) in degrees -> the policy output x (N, B) that maps to them
    (the inverse of ``targets_from_action``; targets outside a joint's range give |x| > 1)."""
    t = joint_tables(robot)
    return (np.asarray(targets_deg, float) - t.min_deg) / t.half_span_deg - 1.0


def speeds_from_targets(targets_deg: np.ndarray, joint_deg: np.ndarray, robot: RobotSpec, k: float = DEFAULT_K) -> np.ndarray:
    """Targets and current angles (N, B) of the body joints (deg) -> speeds (N, B) in rad/s."""
    t = joint_tables(robot)
    step_deg = (np.subtract(targets_deg, joint_deg)) / k
    np.maximum(step_deg, t.min_step_deg, out=step_deg)  # == np.clip, without its dispatch overhead
    np.minimum(step_deg, t.max_step_deg, out=step_deg)
    return np.radians(step_deg) / CYCLE_S


def full_command_rad_s(body_rad_s: np.ndarray, robot: RobotSpec, cycle: int) -> np.ndarray:
    """Body speeds (N, B) -> speeds (N, J) for all effectors in message order, with the
    head keep-alive (he1 = +-0.01 rad/s alternating with ``cycle``, he2 = 0)."""
    t = joint_tables(robot)
    out = np.zeros((body_rad_s.shape[0], t.n_joints))
    out[:, t.body_index] = body_rad_s
    out[:, t.head_index[0]] = HEAD_KEEPALIVE_RAD_S if cycle % 2 == 0 else -HEAD_KEEPALIVE_RAD_S
    return out


class TargetHold:
    """Targets set when the policy runs, speeds recomputed every cycle.

    ``due(vision)`` says which robots should run the policy this cycle (vision arrived,
    no targets yet, or ``hold_cycles`` passed without vision); ``set_targets`` stores the
    policy's targets; ``command(joint_deg)`` returns the full effector speeds (N, J) rad/s.
    """

    def __init__(self, robot: RobotSpec, n: int, k: float = DEFAULT_K, hold_cycles: int = 3) -> None:
        self.robot, self.k, self.hold_cycles = robot, k, hold_cycles
        tables = joint_tables(robot)
        self._head = list(tables.head_index)
        self._body = tables.body_index
        self.targets_deg = np.zeros((n, len(self._body)))
        self.has_targets = np.zeros(n, bool)
        self.age = np.zeros(n, np.int64)
        self.cycle = 0

    def due(self, vision: np.ndarray) -> np.ndarray:
        """(N,) bool: robots whose policy should act now (vision cycle, no targets yet, or held too long)."""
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
