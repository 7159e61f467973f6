"""Parametric description of the SimSpark NAO, robot types 0-4.

One description serves every consumer: the protocol codec (joint and force-sensor
order in messages), the world model and observation (joint ranges, sizes), the
action mapping (speed limits) and the embedded simulator (MJCF generation).

All numbers come from ``shared/docs/simspark-reference.md`` §1 (rcssserver3d 0.7.1,
``naorobottypes.rb`` and the ``rsg/agent/nao/*.rsg`` files).

Frames: the robot model frame is x = robot's right, y = forward, z = up; every body
position is given relative to its parent body's centre in the zero pose (head
straight, arms stretched forward, legs straight). Right-side parts have +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

Vec3 = tuple[float, float, float]

#: Maximum joint speed of every hinge, rad/s (351.77 deg/s).
DEFAULT_MAX_SPEED_RAD_S = math.pi * 351.77 / 180.0
#: Motor torque limit of every hinge, N*m.
MOTOR_MAX_TORQUE_NM = 10.0
#: Torso height set by ``init``/``beam``, m.
BEAM_TORSO_Z_M = 0.4


@dataclass(frozen=True)
class BodySpec:
    """A rigid body of the robot.

    ``shape`` is ``box`` (size = full x, y, z extents, m), ``sphere`` (size = (radius,))
    or ``capsule`` (size = (radius, cylinder length) along local z).
    """

    name: str
    parent: str | None
    pos_m: Vec3  # centre relative to the parent's centre, model frame, zero pose
    shape: str
    size_m: tuple[float, ...]
    mass_kg: float
    collides: bool
    touch_sensor: str | None = None  # FRP name (lf, rf, lf1, rf1) when the body feeds one

    def inertia_kg_m2(self) -> Vec3:
        """Principal inertia about the centre of a uniform solid (ODE's formulas)."""
        m = self.mass_kg
        if self.shape == "box":
            x, y, z = self.size_m
            return (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)
        if self.shape == "sphere":
            r = self.size_m[0]
            i = 0.4 * m * r * r
            return (i, i, i)
        if self.shape == "capsule":  # ODE dMassSetCapsuleTotal, axis z
            r, length = self.size_m
            m_cyl = m * (math.pi * r * r * length) / (math.pi * r * r * length + 4.0 / 3.0 * math.pi * r**3)
            m_hemi = m - m_cyl  # both caps together
            izz = m_cyl * r * r / 2 + m_hemi * 0.4 * r * r
            ixx = (
                m_cyl * (0.25 * r * r + length * length / 12)
                + m_hemi * (0.4 * r * r + 0.375 * r * length + 0.25 * length * length)
            )
            return (ixx, ixx, izz)
        raise ValueError(f"unknown shape {self.shape!r}")


@dataclass(frozen=True)
class JointSpec:
    """A hinge between ``child`` and its parent body.

    ``anchor_m`` is given in the child's frame (relative to the child's centre);
    ``axis`` in the model frame. Angles are reported in degrees by the server,
    commands are velocities in rad/s.
    """

    perceptor: str  # name in (HJ (n ...)), e.g. "rlj4"
    effector: str  # command predicate, e.g. "rle4"
    child: str
    axis: Vec3
    anchor_m: Vec3
    min_deg: float
    max_deg: float
    max_speed_rad_s: float = DEFAULT_MAX_SPEED_RAD_S
    conventional_name: str = ""

    @property
    def range_deg(self) -> tuple[float, float]:
        return (self.min_deg, self.max_deg)


@dataclass(frozen=True)
class TypeParams:
    """The parameters in which heterogeneous robot types differ (naorobottypes.rb)."""

    hip1_rel_torso_x_m: float = 0.055
    hip1_rel_torso_z_m: float = -0.115
    thigh_rel_hip2_z_m: float = -0.04
    ankle_rel_shank_z_m: float = -0.055
    elbow_rel_upperarm_y_m: float = 0.07
    ankle_pitch_speed_rad_s: float = DEFAULT_MAX_SPEED_RAD_S
    ankle_roll_speed_rad_s: float = DEFAULT_MAX_SPEED_RAD_S
    toe_length_m: float | None = None
    description: str = "standard"


TYPE_PARAMS: dict[int, TypeParams] = {
    0: TypeParams(),
    1: TypeParams(
        thigh_rel_hip2_z_m=-0.05832,
        ankle_rel_shank_z_m=-0.07332,
        elbow_rel_upperarm_y_m=0.10664,
        description="longer legs and arms",
    ),
    2: TypeParams(
        ankle_pitch_speed_rad_s=8.80667,
        ankle_roll_speed_rad_s=3.47234,
        description="faster ankle pitch, slower ankle roll",
    ),
    3: TypeParams(
        hip1_rel_torso_x_m=0.072954143,
        thigh_rel_hip2_z_m=-0.067868424,
        ankle_rel_shank_z_m=-0.082868424,
        elbow_rel_upperarm_y_m=0.125736848,
        description="longer legs and arms + wider hip",
    ),
    4: TypeParams(toe_length_m=0.035517656, description="toe model"),
}

ROBOT_TYPES: tuple[int, ...] = tuple(sorted(TYPE_PARAMS))

#: Landmarks the vision perceptor reports, in scene order, with world positions (m).
LANDMARKS: dict[str, Vec3] = {
    "G1L": (-15.0, 1.05, 0.8),
    "G2L": (-15.0, -1.05, 0.8),
    "G2R": (15.0, -1.05, 0.8),
    "G1R": (15.0, 1.05, 0.8),
    "F1L": (-15.0, 10.0, 0.0),
    "F2L": (-15.0, -10.0, 0.0),
    "F1R": (15.0, 10.0, 0.0),
    "F2R": (15.0, -10.0, 0.0),
}

#: Robot parts other robots see, in the order the real server lists them.
SEEN_PARTS: tuple[str, ...] = ("head", "rlowerarm", "llowerarm", "rfoot", "lfoot")


@dataclass(frozen=True)
class RobotSpec:
    """A complete robot: bodies (parents before children), hinges in message order."""

    robot_type: int
    bodies: tuple[BodySpec, ...]
    joints: tuple[JointSpec, ...]
    params: TypeParams = field(repr=False)
    name: str = "nao"

    # --- protocol facts -------------------------------------------------
    @property
    def scene(self) -> str:
        """Argument of the ``scene`` command that creates this robot."""
        return f"rsg/agent/nao/nao_hetero.rsg {self.robot_type}"

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Perceptor names in message order (hj1, hj2, raj1, ...)."""
        return tuple(j.perceptor for j in self.joints)

    @property
    def effector_names(self) -> tuple[str, ...]:
        return tuple(j.effector for j in self.joints)

    @property
    def force_sensors(self) -> tuple[str, ...]:
        """FRP names in message order (rf, [rf1], lf, [lf1])."""
        return tuple(b.touch_sensor for b in self.bodies if b.touch_sensor)

    @property
    def head_joints(self) -> tuple[str, ...]:
        return ("hj1", "hj2")

    @property
    def body_joint_names(self) -> tuple[str, ...]:
        """Joints the policy controls: all but the head, in message order."""
        return tuple(n for n in self.joint_names if n not in self.head_joints)

    def joint(self, name: str) -> JointSpec:
        """The joint with perceptor or effector ``name`` (KeyError if none)."""
        for j in self.joints:
            if name in (j.perceptor, j.effector):
                return j
        raise KeyError(f"robot type {self.robot_type} has no joint {name!r}")

    def joint_index(self, name: str) -> int:
        """Column of joint ``name`` (perceptor or effector) in ``joint_names``."""
        return self.joint_names.index(self.joint(name).perceptor)

    def body(self, name: str) -> BodySpec:
        """The body called ``name`` (KeyError if none)."""
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"robot type {self.robot_type} has no body {name!r}")

    def joint_of_child(self, child: str) -> JointSpec | None:
        """The joint that moves body ``child`` (None for the torso)."""
        for j in self.joints:
            if j.child == child:
                return j
        return None

    @property
    def total_mass_kg(self) -> float:
        return sum(b.mass_kg for b in self.bodies)

    def body_pos_in_torso_m(self, name: str) -> Vec3:
        """Body centre relative to the torso centre in the zero pose."""
        x = y = z = 0.0
        b: BodySpec | None = self.body(name)
        while b is not None and b.parent is not None:
            x, y, z = x + b.pos_m[0], y + b.pos_m[1], z + b.pos_m[2]
            b = self.body(b.parent)
        return (x, y, z)

    @property
    def sole_below_torso_m(self) -> float:
        """Distance from the torso centre down to the soles in the zero pose."""
        foot = self.body("rfoot")
        return -(self.body_pos_in_torso_m("rfoot")[2] - foot.size_m[2] / 2)


def _arm(side: str, p: TypeParams) -> tuple[list[BodySpec], list[JointSpec]]:
    s = 1.0 if side == "r" else -1.0  # LRFactor
    name = {"r": "r", "l": "l"}[side]
    bodies = [
        BodySpec(f"{name}shoulder", "torso", (s * 0.098, 0.0, 0.075), "sphere", (0.01,), 0.07, False),
        BodySpec(f"{name}upperarm", f"{name}shoulder", (s * 0.01, 0.02, 0.0), "box", (0.07, 0.08, 0.06), 0.15, True),
        BodySpec(f"{name}elbow", f"{name}upperarm", (-s * 0.01, p.elbow_rel_upperarm_y_m, 0.009), "sphere", (0.01,), 0.035, False),
        BodySpec(f"{name}lowerarm", f"{name}elbow", (0.0, 0.05, 0.0), "box", (0.05, 0.11, 0.05), 0.2, True),
    ]
    roll = (-95.0, 1.0) if side == "r" else (-1.0, 95.0)
    elbow_roll = (-1.0, 90.0) if side == "r" else (-90.0, 1.0)
    joints = [
        JointSpec(f"{name}aj1", f"{name}ae1", f"{name}shoulder", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), -120.0, 120.0, conventional_name="shoulder pitch"),
        JointSpec(f"{name}aj2", f"{name}ae2", f"{name}upperarm", (0.0, 0.0, 1.0), (-s * 0.01, -0.02, 0.0), *roll, conventional_name="shoulder roll"),
        JointSpec(f"{name}aj3", f"{name}ae3", f"{name}elbow", (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), -120.0, 120.0, conventional_name="elbow yaw"),
        JointSpec(f"{name}aj4", f"{name}ae4", f"{name}lowerarm", (0.0, 0.0, 1.0), (0.0, -0.05, 0.0), *elbow_roll, conventional_name="elbow roll"),
    ]
    return bodies, joints


def _leg(side: str, p: TypeParams) -> tuple[list[BodySpec], list[JointSpec]]:
    s = 1.0 if side == "r" else -1.0
    n = side
    r_foot, r_toe = (f"{n}f", f"{n}f1")
    c = math.sqrt(0.5)
    bodies = [
        BodySpec(f"{n}hip1", "torso", (s * p.hip1_rel_torso_x_m, -0.01, p.hip1_rel_torso_z_m), "sphere", (0.01,), 0.09, False),
        BodySpec(f"{n}hip2", f"{n}hip1", (0.0, 0.0, 0.0), "sphere", (0.01,), 0.125, False),
        BodySpec(f"{n}thigh", f"{n}hip2", (0.0, 0.01, p.thigh_rel_hip2_z_m), "box", (0.07, 0.07, 0.14), 0.275, True),
        BodySpec(f"{n}shank", f"{n}thigh", (0.0, 0.005, -0.125), "box", (0.08, 0.07, 0.11), 0.225, True),
        BodySpec(f"{n}ankle", f"{n}shank", (0.0, -0.01, p.ankle_rel_shank_z_m), "sphere", (0.01,), 0.125, False),
    ]
    hip_roll = (-45.0, 25.0) if side == "r" else (-25.0, 45.0)
    ankle_roll = (-25.0, 45.0) if side == "r" else (-45.0, 25.0)
    joints = [
        JointSpec(f"{n}lj1", f"{n}le1", f"{n}hip1", (-c, 0.0, s * c), (0.0, 0.0, 0.0), -90.0, 1.0, conventional_name="hip yaw-pitch"),
        JointSpec(f"{n}lj2", f"{n}le2", f"{n}hip2", (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), *hip_roll, conventional_name="hip roll"),
        JointSpec(f"{n}lj3", f"{n}le3", f"{n}thigh", (1.0, 0.0, 0.0), (0.0, -0.01, -p.thigh_rel_hip2_z_m), -25.0, 100.0, conventional_name="hip pitch"),
        JointSpec(f"{n}lj4", f"{n}le4", f"{n}shank", (1.0, 0.0, 0.0), (0.0, -0.01, 0.045), -130.0, 1.0, conventional_name="knee pitch"),
        JointSpec(f"{n}lj5", f"{n}le5", f"{n}ankle", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), -45.0, 75.0, p.ankle_pitch_speed_rad_s, conventional_name="ankle pitch"),
    ]
    if p.toe_length_m is None:
        bodies.append(BodySpec(f"{n}foot", f"{n}ankle", (0.0, 0.03, -0.04), "box", (0.08, 0.16, 0.02), 0.2, True, r_foot))
        joints.append(JointSpec(f"{n}lj6", f"{n}le6", f"{n}foot", (0.0, 1.0, 0.0), (0.0, -0.03, 0.035), *ankle_roll, p.ankle_roll_speed_rad_s, conventional_name="ankle roll"))
    else:
        toe = p.toe_length_m
        foot_len = 0.16 - toe
        ratio = (toe / 0.16) * 0.5
        bodies.append(BodySpec(f"{n}foot", f"{n}ankle", (0.0, foot_len / 2 - 0.05, -0.04), "box", (0.08, foot_len, 0.02), (1 - ratio) * 0.2, True, r_foot))
        bodies.append(BodySpec(f"{n}toe", f"{n}foot", (0.0, 0.08, -0.005), "box", (0.08, toe, 0.01), ratio * 0.2, True, r_toe))
        joints.append(JointSpec(f"{n}lj6", f"{n}le6", f"{n}foot", (0.0, 1.0, 0.0), (0.0, -0.03, 0.035), *ankle_roll, p.ankle_roll_speed_rad_s, conventional_name="ankle roll"))
        joints.append(JointSpec(f"{n}lj7", f"{n}le7", f"{n}toe", (1.0, 0.0, 0.0), (0.0, -toe / 2, -0.005), -1.0, 70.0, conventional_name="toe pitch"))
    return bodies, joints


@lru_cache(maxsize=None)
def nao(robot_type: int = 0) -> RobotSpec:
    """The NAO of the given heterogeneous type (0-4)."""
    if robot_type not in TYPE_PARAMS:
        raise ValueError(f"robot type must be one of {ROBOT_TYPES}, got {robot_type!r}")
    p = TYPE_PARAMS[robot_type]
    bodies = [
        BodySpec("torso", None, (0.0, 0.0, 0.0), "box", (0.10, 0.10, 0.18), 1.2171, True),
        BodySpec("neck", "torso", (0.0, 0.0, 0.09), "capsule", (0.015, 0.08), 0.05, True),
        BodySpec("head", "neck", (0.0, 0.0, 0.065), "sphere", (0.065,), 0.35, True),
    ]
    joints = [
        JointSpec("hj1", "he1", "neck", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), -120.0, 120.0, conventional_name="neck yaw"),
        JointSpec("hj2", "he2", "head", (1.0, 0.0, 0.0), (0.0, 0.0, -0.005), -45.0, 45.0, conventional_name="neck pitch"),
    ]
    for part in (_arm("r", p), _arm("l", p), _leg("r", p), _leg("l", p)):
        bodies += part[0]
        joints += part[1]
    # message order: hj1 hj2 raj1-4 laj1-4 rlj1-6(7) llj1-6(7) -- the order built above
    return RobotSpec(robot_type=robot_type, bodies=tuple(bodies), joints=tuple(joints), params=p)
