"""Get-up behaviours on the real embedded simulator: a NAO type 0 pushed over forwards or
backwards, at rest, gets up through ``step()`` (joint speeds each 0.02 s cycle, the server's
one-cycle reply delay) and stands still for 1 s afterwards.

"Standing" is torso z > 0.35 m and up_z > 0.9: the type-0 torso centre is only 0.385 m above
the soles with straight legs (0.377 m in ``STAND_POSE``), so 0.40 m is out of reach."""

from __future__ import annotations

import numpy as np
import pytest

from agent.robot import nao
from behaviors.base import CYCLE_S, BehaviorContext, BuildOptions, p_control_rad_s
from behaviors.fall import BACK, FRONT, FallDetector
from behaviors.keyframe import STAND_POSE, pose_vector

ROBOT = nao(0)


class _Sim:
    """One robot in ``simulator.world.World``, replies applied one cycle late (as the server does)."""

    def __init__(self) -> None:
        from simulator.world import World

        self.w = World([0], independent=True, seed=0, vision=False)
        self.pending = np.zeros(len(ROBOT.joint_names))
        self.cycle = 0

    def ctx(self) -> BehaviorContext:
        p = self.w.perceive()
        return BehaviorContext(robot=ROBOT, cycle=self.cycle, time_s=self.cycle * CYCLE_S, play_mode="PlayOn",
                               joint_deg=p.joint_deg[0].copy(), acc_mps2=p.acc_mps2[0].copy(),
                               gyro_dps=p.gyro_dps[0].copy(), up_torso=self.w.torso_rotation()[0][2, :].copy())

    def apply(self, speed_rad_s: np.ndarray) -> None:
        s = np.nan_to_num(speed_rad_s, nan=0.0)
        s[ROBOT.joint_index("hj1")] = 0.01 if self.cycle % 2 else -0.01  # keep alive (head layer)
        self.w.set_joint_speeds(self.pending[None])
        self.pending = s
        self.w.step()
        self.cycle += 1

    def hold(self, pose: dict[str, float], cycles: int) -> None:
        target = pose_vector(ROBOT, pose)
        for _ in range(cycles):
            self.apply(p_control_rad_s(target, self.ctx().joint_deg))

    def state(self) -> tuple[float, float]:
        """Torso z (m) and the z of the torso's up axis."""
        return float(self.w.torso_pos_m()[0, 2]), float(self.w.torso_rotation()[0][2, 2])


def _fallen(side: str, facing_deg: float, side_push_mps: float, push_mps: float, jitter_deg: float, seed: int) -> _Sim:
    """Stand, push the torso forwards (front) or backwards (back), let it come to rest in a jittered pose."""
    sim = _Sim()
    sim.w.place_facing(0, -14.0, 0.0, ROBOT.sole_below_torso_m + 0.0002, facing_deg, keep_joints=False)
    sim.w.set_joint_pose(0, dict(STAND_POSE))
    sim.hold(STAND_POSE, 25)
    rot = sim.w.torso_rotation()[0]
    v0, _ = sim.w.qvel_range(0)
    sim.w.data.qvel[v0:v0 + 3] += (1.0 if side == FRONT else -1.0) * push_mps * rot[:, 1] + side_push_mps * rot[:, 0]
    rng = np.random.default_rng(seed)
    pose = {n: STAND_POSE.get(n, 0.0) + rng.uniform(-jitter_deg, jitter_deg) for n in ROBOT.body_joint_names}
    sim.hold(pose, 150)
    return sim


CASES = [  # side, facing deg, sideways push m/s, push m/s, pose jitter deg, seed
    (FRONT, 11.0, -0.36, 0.85, 0.0, 0),
    (FRONT, -19.0, -0.26, 1.27, 12.0, 1),
    (FRONT, 25.0, 0.34, 0.86, 12.0, 5),
    (BACK, 0.0, 0.0, 1.0, 0.0, 0),
    (BACK, -20.0, 0.3, 0.8, 12.0, 1),
    (BACK, 30.0, -0.3, 1.3, 12.0, 2),
]


@pytest.mark.parametrize("side,facing,side_push,push,jitter,seed", CASES)
def test_getup_stands_the_fallen_robot_up(side, facing, side_push, push, jitter, seed):
    pytest.importorskip("mujoco")
    from behaviors.getup import GetUpBack, GetUpFront

    sim = _fallen(side, facing, side_push, push, jitter, seed)
    z, up_z = sim.state()
    assert z < 0.12 and abs(up_z) < 0.3, "not lying"
    det = FallDetector(settle_cycles=1, alpha=1.0)
    assert det.update(sim.ctx()) == side  # the fall detector names the side
    b = (GetUpFront if side == FRONT else GetUpBack)(BuildOptions(robot=ROBOT))
    assert b.is_ready(sim.ctx())
    b.reset()
    for cycle in range(int(4.0 / CYCLE_S)):
        sim.apply(b.step(sim.ctx()).speed_rad_s)
        if b.is_finished(sim.ctx()):
            break
    assert b.is_finished(sim.ctx()), "not finished within 4 s"
    after = []
    for _ in range(int(1.0 / CYCLE_S)):  # hold the last pose, as the scheduler's next behaviour would
        sim.apply(b.step(sim.ctx()).speed_rad_s)
        after.append(sim.state())
    after = np.array(after)
    assert after[:, 0].min() > 0.35 and after[:, 1].min() > 0.9, f"t={cycle * CYCLE_S:.2f}s min z/up_z {after.min(axis=0)}"
