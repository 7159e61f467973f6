"""Server -> agent perception messages: text <-> ``Perception`` (rcssserver3d 0.7.1 format).

``parse_perception`` is lenient where it can be and strict where it must be:

* unbalanced parentheses (a truncated message), an empty message or one without a valid
  ``(time (now T))`` raise ``ProtocolError``;
* an unknown top-level predicate is kept as text in ``Perception.unknown`` (debug log);
* a known predicate with garbage inside is dropped with a warning; inside ``See`` only the
  bad element is dropped.

``encode_perception`` writes the real server's exact text (reference §3.7): predicate order
of the scene-graph walk, floats with 2 decimals, ``-0.00`` kept.
"""

from __future__ import annotations

import logging
from types import MappingProxyType
from typing import Callable

from agent.perception import ForceReading, GameState, Hear, Perception, SeenPlayer, Vision
from agent.protocol import sexp
from agent.protocol.atoms import fixed2
from agent.protocol.errors import ProtocolError
from agent.protocol.perception_fast import GS_BASE_LAYOUT, game_state_from, parse_canonical, standard_gs_layout
from agent.robot import RobotSpec

log = logging.getLogger(__name__)

_GS_INIT = ("unum", "team") + GS_BASE_LAYOUT


class _Malformed(ValueError):
    """A predicate's content does not have the expected shape."""


#: What a bad predicate can raise while being converted.
_BAD = (ValueError, TypeError, IndexError, KeyError)


# --------------------------------------------------------------------------- helpers
def _sub(e: list, tag: str, size: int, idx: int) -> list:
    """Sub-list ``(tag a1 .. a_{size-1})`` of ``e``; looks at position ``idx`` first."""
    s = e[idx] if idx < len(e) else None
    if type(s) is not list or not s or s[0] != tag:
        for s in e:
            if type(s) is list and s and s[0] == tag:
                break
        else:
            raise _Malformed(f"no ({tag} ...)")
    if len(s) != size:
        raise _Malformed(f"({tag} ...) has {len(s) - 1} values, expected {size - 1}")
    return s


def _vec3(s: list) -> tuple[float, float, float]:
    if len(s) != 4:
        raise _Malformed(f"({s[0]} ...) needs 3 values")
    return (float(s[1]), float(s[2]), float(s[3]))


def _pol(s: object) -> tuple[float, float, float]:
    if type(s) is not list or len(s) != 4 or s[0] != "pol":
        raise _Malformed("expected (pol d h v)")
    return (float(s[1]), float(s[2]), float(s[3]))


def _name(x: object) -> str:
    if type(x) is not str:
        raise _Malformed("expected a name")
    return x


# --------------------------------------------------------------------------- predicates
def _time(e: list, p: Perception) -> None:
    p.time_s = float(_sub(e, "now", 2, 1)[1])


def _gs(e: list, p: Perception) -> None:
    vals: dict[str, str] = {}
    tags: list[str] = []
    for s in e[1:]:
        if type(s) is not list or len(s) != 2 or type(s[0]) is not str or type(s[1]) is not str:
            raise _Malformed("GS entries must be (tag value)")
        tag = s[0]
        if tag in _GS_INIT:
            vals[tag] = s[1]
            tags.append(tag)
        else:
            log.debug("GS: ignoring unknown entry %r", tag)
    gs = game_state_from(vals)
    layout = tuple(tags)
    if layout != standard_gs_layout(gs):
        gs.layout = layout
    p.game_state = gs


def _hear(e: list, p: Perception) -> None:
    if len(e) == 5:
        team, t, direction, msg = e[1:]
    elif len(e) == 4:  # older servers: no team label
        team = ""
        t, direction, msg = e[1:]
    else:
        raise _Malformed(f"hear has {len(e) - 1} values, expected 4")
    if type(team) is not str or type(direction) is not str or type(msg) is not str:
        raise _Malformed("hear values must be atoms")
    p.hear.append(Hear(team, float(t), None if direction == "self" else float(direction), msg))


def _gyr(e: list, p: Perception) -> None:
    p.gyro_dps = _vec3(_sub(e, "rt", 4, 2))


def _acc(e: list, p: Perception) -> None:
    p.acc_mps2 = _vec3(_sub(e, "a", 4, 2))


def _hj(e: list, p: Perception) -> None:
    p.joints_deg[_name(_sub(e, "n", 2, 1)[1])] = float(_sub(e, "ax", 2, 2)[1])


def _frp(e: list, p: Perception) -> None:
    name = _name(_sub(e, "n", 2, 1)[1])
    p.forces[name] = ForceReading(_vec3(_sub(e, "c", 4, 2)), _vec3(_sub(e, "f", 4, 3)))


def _player(el: list) -> SeenPlayer:
    team = _name(_sub(el, "team", 2, 1)[1])
    unum = int(_sub(el, "id", 2, 2)[1])
    parts: dict[str, tuple[float, float, float]] = {}
    for s in el[1:]:
        if type(s) is not list or not s:
            raise _Malformed("P entries must be lists")
        tag = s[0]
        if tag == "team" or tag == "id":
            continue
        if len(s) != 2:
            raise _Malformed(f"body part {tag!r} needs one (pol ...)")
        parts[_name(tag)] = _pol(s[1])
    return SeenPlayer(team, unum, parts)


def _see(e: list, p: Perception) -> None:
    v = Vision()
    objects_at: int | None = None  # number of P groups before the first landmark/ball
    for el in e[1:]:
        try:
            if type(el) is not list or not el:
                raise _Malformed("elements must be lists")
            tag = el[0]
            if tag == "P":
                v.players.append(_player(el))
            elif tag == "L":
                if len(el) != 3:
                    raise _Malformed("L needs two (pol ...)")
                v.lines.append((_pol(el[1]), _pol(el[2])))
            elif tag == "mypos":
                v.mypos_m = _vec3(el)
            elif tag == "myorien":
                if len(el) != 2:
                    raise _Malformed("myorien needs one value")
                v.myorien_deg = float(el[1])
            elif tag == "ballpos":
                v.ballpos_m = _vec3(el)
            else:
                if len(el) != 2:
                    raise _Malformed(f"object {tag!r} needs one (pol ...)")
                v.objects[_name(tag)] = _pol(el[1])
                if objects_at is None:
                    objects_at = len(v.players)
        except _BAD as exc:
            log.warning("See: dropping malformed element %.60s: %s", sexp.dumps(el), exc)
    if objects_at:
        v.players_first = True
        if objects_at < len(v.players):
            v.objects_position = objects_at
    p.vision = v


_Handler = Callable[[list, Perception], None]
_HANDLERS: MappingProxyType[str, _Handler] = MappingProxyType(
    {"time": _time, "GS": _gs, "hear": _hear, "GYR": _gyr, "ACC": _acc, "HJ": _hj, "FRP": _frp, "See": _see}
)


# --------------------------------------------------------------------------- public
def parse_perception(text: str) -> Perception:
    """Parse one server message (length prefix removed). Raises ``ProtocolError``."""
    p = parse_canonical(text)
    return p if p is not None else parse_perception_tree(text)


def parse_perception_tree(text: str) -> Perception:
    """``parse_perception`` through the general S-expression tree (any layout, logs problems)."""
    exprs = sexp.parse(text)
    if not exprs:
        raise ProtocolError("empty message")
    p = Perception(time_s=float("nan"))
    have_time = False
    handlers = _HANDLERS
    for e in exprs:
        if type(e) is not list or not e or type(e[0]) is not str:
            log.warning("skipping stray element %.60s", sexp.dumps(e))
            continue
        name = e[0]
        h = handlers.get(name)
        if h is None:
            log.debug("unknown predicate %r kept in Perception.unknown", name)
            p.unknown.append(sexp.dumps(e))
            continue
        try:
            h(e, p)
        except _BAD as exc:
            log.warning("dropping malformed %s predicate %.80s: %s", name, sexp.dumps(e), exc)
            continue
        if h is _time:
            have_time = True
    if not have_time:
        raise ProtocolError("no valid (time (now ...)) predicate")
    return p


def _encode_gs(gs: GameState) -> str:
    values = {
        "unum": str(gs.unum), "team": str(gs.team), "sl": str(gs.score_left), "sr": str(gs.score_right),
        "t": fixed2(gs.game_time_s), "pm": gs.play_mode,
    }
    layout = gs.layout if gs.layout is not None else standard_gs_layout(gs)
    return "(GS" + "".join(f" ({k} {values[k]})" for k in layout) + ")"


def _encode_hear(h: Hear) -> str:
    direction = "self" if h.direction_deg is None else fixed2(h.direction_deg)
    team = f"{h.team} " if h.team else ""
    return f"(hear {team}{fixed2(h.game_time_s)} {direction} {h.message})"


def _p3(v: tuple[float, float, float]) -> str:
    return f"(pol {fixed2(v[0])} {fixed2(v[1])} {fixed2(v[2])})"


def _v3(v: tuple[float, float, float]) -> str:
    return f"{fixed2(v[0])} {fixed2(v[1])} {fixed2(v[2])}"


def _encode_vision(v: Vision) -> str:
    groups = ["".join(f" ({name} {_p3(pol)})" for name, pol in v.objects.items())] if v.objects else []
    players = [
        f" (P (team {pl.team}) (id {pl.unum})" + "".join(f" ({part} {_p3(pol)})" for part, pol in pl.parts.items()) + ")"
        for pl in v.players
    ]
    at = v.objects_position if v.objects_position is not None else (len(players) if v.players_first else 0)
    out = ["(See", *players[:at], *groups, *players[at:]]
    if v.mypos_m is not None:
        out.append(f" (mypos {_v3(v.mypos_m)})")
    if v.myorien_deg is not None:
        out.append(f" (myorien {fixed2(v.myorien_deg)})")
    if v.ballpos_m is not None:
        out.append(f" (ballpos {_v3(v.ballpos_m)})")
    out.extend(f" (L {_p3(a)} {_p3(b)})" for a, b in v.lines)
    out.append(")")
    return "".join(out)


def encode_perception(p: Perception, robot: RobotSpec) -> str:
    """The real server's text for ``p``; joints and force sensors laid out by ``robot``.

    Only what ``p`` holds is written (a missing joint or sensor is left out). Raises
    ``ValueError`` for a joint or force sensor the robot does not have.
    """
    joints = p.joints_deg
    forces = p.forces
    joint_names = robot.joint_names
    extra = [n for n in joints if n not in joint_names] + [n for n in forces if n not in robot.force_sensors]
    if extra:
        raise ValueError(f"robot type {robot.robot_type} has no joint/force sensor {extra}")
    out = [f"(time (now {fixed2(p.time_s)}))"]
    if p.game_state is not None:
        out.append(_encode_gs(p.game_state))
    out.extend(_encode_hear(h) for h in p.hear)
    if p.gyro_dps is not None:
        out.append(f"(GYR (n torso) (rt {_v3(p.gyro_dps)}))")
    if p.acc_mps2 is not None:
        out.append(f"(ACC (n torso) (a {_v3(p.acc_mps2)}))")
    # a touch sensor sits in its body's node, which the walk visits just before that body's hinge
    sensor_of_body = {b.name: b.touch_sensor for b in robot.bodies if b.touch_sensor}
    see_after = robot.head_joints[-1]
    placed: set[str] = set()
    for j in robot.joints:
        sensor = sensor_of_body.get(j.child)
        if sensor is not None and sensor in forces:
            fr = forces[sensor]
            out.append(f"(FRP (n {sensor}) (c {_v3(fr.c_m)}) (f {_v3(fr.f_n)}))")
            placed.add(sensor)
        name = j.perceptor
        if name in joints:
            out.append(f"(HJ (n {name}) (ax {fixed2(joints[name])}))")
        if name == see_after and p.vision is not None:
            out.append(_encode_vision(p.vision))
    for sensor, fr in forces.items():  # a sensor on a body without a hinge (none on the NAO)
        if sensor not in placed:
            out.append(f"(FRP (n {sensor}) (c {_v3(fr.c_m)}) (f {_v3(fr.f_n)}))")
    return "".join(out)
