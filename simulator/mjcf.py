"""MJCF generation for one or many SimSpark NAOs from the parametric ``RobotSpec``.

Naming: robot ``i``'s elements are prefixed ``r{i}/`` (bodies ``r0/torso``, joints
``r0/rlj4``, actuators ``r0/rle4``, geoms ``r0/rfoot``); the ball is ``ball`` and the
floor ``floor``. Each robot's root is its torso with a free joint ``r{i}/root``.

Frames: every body is unrotated in the zero pose, so body frames equal the robot
model frame (x right, y forward, z up); the robot is placed with the torso rotated
about world z (see ``simulator.world``).

Collision filtering (``contype``/``conaffinity``):

* ``independent=True`` -- robots collide with the floor only (never with each other,
  never with the ball); the ball collides with the floor. One model then steps many
  training robots that do not interact. The robot-floor contacts are explicit
  ``<pair>`` elements (robot geoms have contype = conaffinity = 0), so the broad phase
  only sees the ball and the floor; the pairs carry the same parameters as the geom
  defaults (friction max-mixed: slide ``friction[0]``), and ``World`` keeps
  ``pair_friction`` in sync with ``geom_friction`` of the robot geom.
* ``independent=False`` -- one field: robot ``i`` has its own bit, collides with the
  floor, the ball and every *other* robot; never with itself (as the server's
  ``disableInnerCollision``). At most 30 robots.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from agent.robot import RobotSpec, nao
from simulator.field import BALL_MASS_KG, BALL_RADIUS_M
from simulator.physics_config import PhysicsConfig, config_hash

MAX_FIELD_ROBOTS = 29

_FLOOR_BIT = 1
_BALL_BIT = 2
_ALL_BITS = 0x7FFFFFFF  # MJCF contype/conaffinity are signed 32-bit ints


def _f(x: float) -> str:
    return f"{x:.9g}"


def _v(v: tuple[float, ...]) -> str:
    return " ".join(_f(x) for x in v)


def _collision_bits(i: int, independent: bool) -> tuple[int, int]:
    """(contype, conaffinity) of robot ``i``'s colliding geoms."""
    if independent:
        return 0, 0  # floor contacts come from explicit <pair>s (no broad phase for them)
    bit = 1 << (i + 2)
    return bit, _ALL_BITS & ~bit


def _robot_xml(i: int, spec: RobotSpec, cfg: PhysicsConfig, independent: bool, x_m: float) -> list[str]:
    """Nested <body> elements of robot ``i`` (torso first, children nested)."""
    p = f"r{i}/"
    contype, conaff = _collision_bits(i, independent)
    children: dict[str | None, list] = {}
    for b in spec.bodies:
        children.setdefault(b.parent, []).append(b)
    z0 = spec.sole_below_torso_m + 0.0002

    def geom(b) -> str:
        common = f'name="{p}{b.name}" contype="{contype}" conaffinity="{conaff}" group="1"'
        if b.shape == "box":
            size = _v(tuple(s / 2 for s in b.size_m))
            return f'<geom {common} type="box" size="{size}"/>'
        if b.shape == "sphere":
            return f'<geom {common} type="sphere" size="{_f(b.size_m[0])}"/>'
        if b.shape == "capsule":
            return f'<geom {common} type="capsule" size="{_f(b.size_m[0])} {_f(b.size_m[1] / 2)}"/>'
        raise ValueError(b.shape)

    def emit(b, depth: int) -> list[str]:
        ind = "  " * depth
        pos = (x_m, 0.0, z0) if b.parent is None else b.pos_m
        out = [f'{ind}<body name="{p}{b.name}" pos="{_v(pos)}">']
        ixx, iyy, izz = b.inertia_kg_m2()
        out.append(f'{ind}  <inertial pos="0 0 0" mass="{_f(b.mass_kg)}" diaginertia="{_f(ixx)} {_f(iyy)} {_f(izz)}"/>')
        if b.parent is None:
            # drag (linear and angular, every body) is applied by the World as xfrc_applied
            out.append(f'{ind}  <joint name="{p}root" type="free"/>')
            out.append(f'{ind}  <site name="{p}imu" pos="0 0 0"/>')
        j = spec.joint_of_child(b.name)
        lim = ""
        if cfg.limit_solref is not None:
            lim += f' solreflimit="{_v(cfg.limit_solref)}"'
        if cfg.limit_solimp is not None:
            lim += f' solimplimit="{_v(cfg.limit_solimp)}"'
        if j is not None:
            out.append(
                f'{ind}  <joint name="{p}{j.perceptor}" type="hinge" pos="{_v(j.anchor_m)}" axis="{_v(j.axis)}" '
                f'range="{_f(math.radians(j.min_deg))} {_f(math.radians(j.max_deg))}" limited="true" '
                f'damping="{_f(cfg.joint_damping)}" armature="{_f(cfg.joint_armature)}"{lim}/>'
            )
        if b.collides:
            out.append(ind + "  " + geom(b))
        if b.touch_sensor:
            hx, hy, hz = (s / 2 for s in b.size_m)
            out.append(f'{ind}  <site name="{p}{b.touch_sensor}" type="box" size="{_f(hx + 1e-3)} {_f(hy + 1e-3)} {_f(hz + 1e-3)}"/>')
        for c in children.get(b.name, []):
            out += emit(c, depth + 1)
        out.append(f"{ind}</body>")
        return out

    torso = children[None][0]
    return emit(torso, 2)


def build_mjcf(robots: list[int], config: PhysicsConfig, independent: bool) -> str:
    """MJCF text for NAOs of the given types (0-4), a floor and a ball.

    Robot ``i`` starts standing at x = -1 - 2i, y = 0 (the World places them properly).
    Joint motors (ODE-style velocity motors, driven by ``simulator.world.World``): per
    hinge an equality constraint ``r{i}/{effector}/motor`` (``polycoef[0]`` = position
    reference q + v*h, stiff negative solref = a velocity servo solved together with the
    contacts), in ``RobotSpec.joint_names`` order per robot. The World clamps the command
    to the joint's max speed and limits the motor to ``torque_limit_nm`` (ODE FMax): a row
    that would exceed it is switched off and the limit torque applied instead. (A MuJoCo
    ``<velocity>`` actuator is not used: its implicit damping is invisible to the contact
    solver, so a standing robot rocks on its feet, and it cannot hold a joint rigid.) Sensors per robot: ``r{i}/gyro``,
    ``r{i}/acc`` (MuJoCo's, without the server's lag) and ``r{i}/{rf,lf,...}`` touch.
    """
    if not robots:
        raise ValueError("need at least one robot")
    if not independent and len(robots) > MAX_FIELD_ROBOTS:
        raise ValueError(f"at most {MAX_FIELD_ROBOTS} interacting robots, got {len(robots)}")
    cfg = config
    sr = _v(cfg.contact_solref)
    si = _v(cfg.contact_solimp)
    fr = _v(cfg.friction)
    lines = [
        f'<mujoco model="simspark_nao_x{len(robots)}">',
        '  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
        f'  <option timestep="{_f(cfg.timestep_s)}" integrator="{cfg.integrator}" solver="{cfg.solver}" '
        f'iterations="{cfg.iterations}" ls_iterations="{cfg.ls_iterations}" tolerance="{_f(cfg.tolerance)}" '
        f'cone="{cfg.cone}" impratio="{_f(cfg.impratio)}" gravity="0 0 {_f(cfg.gravity_mps2)}">',
        # sensordata is not used (the World computes the server's sensors itself): no sensor stage
        '    <flag warmstart="enable" sensor="disable"/>',
        "  </option>",
        "  <size memory=\"%dM\"/>" % max(4, 2 * len(robots)),
        "  <custom>",
        f'    <text name="physics_config_hash" data={quoteattr(config_hash(cfg))}/>',
        f'    <numeric name="robot_types" data="{_v(tuple(float(t) for t in robots))}"/>',
        f'    <numeric name="independent" data="{1 if independent else 0}"/>',
        "  </custom>",
        "  <default>",
        f'    <geom solref="{sr}" solimp="{si}" friction="{fr}" condim="3" margin="{_f(cfg.margin_m)}"/>',
        "  </default>",
        "  <worldbody>",
        f'    <geom name="floor" type="plane" size="0 0 1" contype="{_FLOOR_BIT}" conaffinity="{_ALL_BITS}"/>',
        f'    <body name="ball" pos="0 0 {_f(BALL_RADIUS_M)}">',
        '      <freejoint name="ball/root"/>',
        f'      <inertial pos="0 0 0" mass="{_f(BALL_MASS_KG)}" diaginertia="{_v((0.4 * BALL_MASS_KG * BALL_RADIUS_M**2,) * 3)}"/>',
        f'      <geom name="ball" type="sphere" size="{_f(BALL_RADIUS_M)}" contype="{_BALL_BIT}" '
        f'conaffinity="{_FLOOR_BIT if independent else _ALL_BITS}"/>',
        "    </body>",
    ]
    equalities: list[str] = []
    sensors: list[str] = []
    h, tau = cfg.timestep_s, cfg.motor_tau_s
    motor_solref = f"{_f(-1.0 / (tau * h))} {_f(-1.0 / tau)}"
    d_imp = cfg.motor_impedance
    motor_solimp = f"{_f(d_imp)} {_f(d_imp)} 0.001 0.5 2"
    for i, t in enumerate(robots):
        spec = nao(t)
        lines += _robot_xml(i, spec, cfg, independent, -1.0 - 2.0 * i)
        for j in spec.joints:
            equalities.append(
                f'    <joint name="r{i}/{j.effector}/motor" joint1="r{i}/{j.perceptor}" polycoef="0 1 0 0 0" '
                f'solref="{motor_solref}" solimp="{motor_solimp}"/>'
            )
        sensors.append(f'    <gyro name="r{i}/gyro" site="r{i}/imu"/>')
        sensors.append(f'    <accelerometer name="r{i}/acc" site="r{i}/imu"/>')
        for s in spec.force_sensors:
            sensors.append(f'    <touch name="r{i}/{s}" site="r{i}/{s}"/>')
    lines.append("  </worldbody>")
    if independent:
        # explicit robot-floor pairs (same parameters as the geom defaults / mixing)
        pf = _v((cfg.friction[0], cfg.friction[0], cfg.friction[1], cfg.friction[2], cfg.friction[2]))
        srf = "" if cfg.friction_solref is None else f' solreffriction="{_v(cfg.friction_solref)}"'
        lines.append("  <contact>")
        for i, t in enumerate(robots):
            for b in nao(t).bodies:
                if b.collides:
                    lines.append(
                        f'    <pair geom1="floor" geom2="r{i}/{b.name}" condim="3" friction="{pf}" solref="{sr}" '
                        f'solimp="{si}" margin="{_f(cfg.margin_m)}"{srf}/>'
                    )
        lines.append("  </contact>")
    lines.append("  <equality>")
    lines += equalities
    lines.append("  </equality>")
    lines.append("  <sensor>")
    lines += sensors
    lines.append("  </sensor>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"
