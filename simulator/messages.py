"""World arrays -> :class:`agent.perception.Perception` objects (the encoder's input).

The World produces a :class:`~agent.perception.PerceptionBatch` (one row per robot)
and the vision module the seen players and the optional cheats; the server adds
what only it knows (clock, game state, hear). This module puts one robot's share of
that into a ``Perception`` whose serialisation (``agent.protocol.encode_perception``)
is the real server's text: joints in message order, FRP only with contact, ``See``
with landmarks in scene order, the ball, the ``P`` groups, then lines.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agent.perception import (
    LANDMARK_NAMES,
    ForceReading,
    GameState,
    Hear,
    Perception,
    PerceptionBatch,
    SeenPlayer,
    Vision,
)
from agent.robot import RobotSpec

Polar = tuple[float, float, float]
#: One seen robot as ``simulator.vision.observe`` lists it: (team name, unum, {part: polar}).
SeenRow = tuple[str, int, dict[str, Polar]]


@dataclass(frozen=True)
class Cheats:
    """``mypos``/``myorien``/``ballpos`` of one robot (team frame, already rounded)."""

    mypos_m: tuple[float, float, float]
    myorien_deg: float
    ballpos_m: tuple[float, float, float]


def _vec(a: np.ndarray) -> tuple[float, float, float]:
    x, y, z = a.tolist()
    return (x, y, z)


def vision_from_batch(batch: PerceptionBatch, i: int, players: Sequence[SeenRow] = (),
                      cheats: Cheats | None = None) -> Vision:
    """The ``See`` content of row ``i``: landmarks (scene order), ball, players, cheats, lines."""
    objects: dict[str, Polar] = {}
    seen_lm, pol_lm = batch.landmark_seen[i].tolist(), batch.landmark_pol[i].tolist()
    for name, ok, pol in zip(LANDMARK_NAMES, seen_lm, pol_lm):
        if ok:
            objects[name] = tuple(pol)
    if batch.ball_seen[i]:
        objects["B"] = _vec(batch.ball_pol[i])
    seen = [SeenPlayer(team=str(team), unum=int(unum), parts={p: tuple(float(v) for v in pol) for p, pol in parts.items()})
            for team, unum, parts in players]
    n_lines = int(batch.line_count[i])
    lines = [(tuple(a), tuple(b)) for a, b in batch.line_pol[i, :n_lines].tolist()]
    v = Vision(objects=objects, players=seen, lines=lines)
    if cheats is not None:
        v.mypos_m = cheats.mypos_m
        v.myorien_deg = cheats.myorien_deg
        v.ballpos_m = cheats.ballpos_m
    return v


def perception_from_batch(
    batch: PerceptionBatch,
    i: int,
    robot: RobotSpec,
    *,
    time_s: float,
    game_state: GameState,
    hear: Sequence[Hear] = (),
    vision: Vision | None = None,
    layout: RobotSpec | None = None,
) -> Perception:
    """One robot's message: proprioception from ``batch`` row ``i`` plus the server's parts.

    ``robot`` says which joints and force sensors the message has; ``layout`` is the spec
    whose order the batch columns follow (the World's ``layout``; default ``robot``).
    ``vision`` is None on cycles without ``See``.
    """
    cols = layout if layout is not None else robot
    jcol = {name: k for k, name in enumerate(cols.joint_names)}
    scol = {name: k for k, name in enumerate(cols.force_sensors)}
    row = batch.joint_deg[i].tolist()
    joints = {name: row[jcol[name]] for name in robot.joint_names}
    contact = batch.force_contact[i].tolist()
    forces = {
        name: ForceReading(c_m=_vec(batch.force_c_m[i, scol[name]]), f_n=_vec(batch.force_f_n[i, scol[name]]))
        for name in robot.force_sensors
        if contact[scol[name]]
    }
    return Perception(
        time_s=float(time_s),
        game_state=game_state,
        hear=list(hear),
        gyro_dps=_vec(batch.gyro_dps[i]),
        acc_mps2=_vec(batch.acc_mps2[i]),
        joints_deg=joints,
        forces=forces,
        vision=vision,
    )
