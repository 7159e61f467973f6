"""Forward kinematics constants and batched evaluation from a ``RobotSpec``.

Product-of-exponentials form: every body is unrotated in the zero pose, so a point p of
a body (zero-pose torso coordinates) moves to ``A_1(A_2(...A_L(p)))`` with
``A_j(x) = a_j + Rot(axis_j, q_j) (x - a_j)``, ``a_j`` the joint anchor in zero-pose
torso coordinates and the chain running torso -> body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.robot import RobotSpec
from agent.worldmodel.rotation import axis_angle_matrices, skew

DEG = np.pi / 180.0


@dataclass(frozen=True)
class HeadGeometry:
    """Neck yaw (hj1) then head pitch (hj2); camera = head centre, head frame axes."""

    yaw_index: int
    pitch_index: int
    yaw_k: np.ndarray
    yaw_k2: np.ndarray
    pitch_k: np.ndarray
    pitch_k2: np.ndarray
    neck_anchor_m: np.ndarray  # zero-pose torso coords
    pitch_anchor_m: np.ndarray
    head_centre_m: np.ndarray

    @classmethod
    def from_robot(cls, robot: RobotSpec) -> "HeadGeometry":
        j1, j2 = robot.joint("hj1"), robot.joint("hj2")
        k1, k2 = skew(np.array(j1.axis, float)), skew(np.array(j2.axis, float))
        a1 = np.add(robot.body_pos_in_torso_m(j1.child), j1.anchor_m)
        a2 = np.add(robot.body_pos_in_torso_m(j2.child), j2.anchor_m)
        return cls(robot.joint_index("hj1"), robot.joint_index("hj2"), k1, k1 @ k1, k2, k2 @ k2,
                   a1, a2, np.array(robot.body_pos_in_torso_m("head"), float))

    def pose(self, joint_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Head centre (N, 3) and head->torso rotation (N, 3, 3) from joint angles (N, J)."""
        r1 = axis_angle_matrices(self.yaw_k, self.yaw_k2, joint_deg[:, self.yaw_index] * DEG)
        r2 = axis_angle_matrices(self.pitch_k, self.pitch_k2, joint_deg[:, self.pitch_index] * DEG)
        inner = (self.pitch_anchor_m - self.neck_anchor_m) + r2 @ (self.head_centre_m - self.pitch_anchor_m)
        centre = self.neck_anchor_m + np.einsum("nij,nj->ni", r1, inner)
        return centre, r1 @ r2


@dataclass(frozen=True)
class SoleGeometry:
    """Bottom corners of every body with a force sensor (feet, type 4 toes) and the
    joint chains that move them; chains are padded to one length with identity links."""

    joint_index: np.ndarray  # (B, L) indices into joint_deg (0 where padded)
    active: np.ndarray  # (B, L) 1.0 real link, 0.0 padding
    k: np.ndarray  # (B, L, 3, 3)
    k2: np.ndarray  # (B, L, 3, 3)
    anchor_m: np.ndarray  # (B, L, 3)
    corners_m: np.ndarray  # (B, 4, 3) zero-pose torso coords
    names: tuple[str, ...]

    @classmethod
    def from_robot(cls, robot: RobotSpec) -> "SoleGeometry":
        chains, corners, names = [], [], []
        for body in robot.bodies:
            if not body.touch_sensor:
                continue
            chain, b = [], body
            while b.parent is not None:
                j = robot.joint_of_child(b.name)
                if j is not None:
                    chain.append(j)
                b = robot.body(b.parent)
            chains.append(chain[::-1])  # torso -> body
            c = np.array(robot.body_pos_in_torso_m(body.name))
            sx, sy, sz = body.size_m
            corners.append([c + (ex * sx / 2, ey * sy / 2, -sz / 2) for ex in (-1, 1) for ey in (-1, 1)])
            names.append(body.name)
        n_b, n_l = len(chains), max(len(c) for c in chains)
        idx = np.zeros((n_b, n_l), int)
        act = np.zeros((n_b, n_l))
        k = np.zeros((n_b, n_l, 3, 3))
        anc = np.zeros((n_b, n_l, 3))
        for bi, chain in enumerate(chains):
            for li, j in enumerate(chain):
                idx[bi, li] = robot.joint_index(j.perceptor)
                act[bi, li] = 1.0
                k[bi, li] = skew(np.array(j.axis, float))
                anc[bi, li] = np.add(robot.body_pos_in_torso_m(j.child), j.anchor_m)
        return cls(idx, act, k, k @ k, anc, np.array(corners), tuple(names))

    def corners_in_torso(self, joint_deg: np.ndarray) -> np.ndarray:
        """Sole corners (N, B, 4, 3) in the torso frame for joint angles (N, J) in degrees."""
        q = joint_deg[:, self.joint_index] * (DEG * self.active)  # (N, B, L)
        rot = axis_angle_matrices(self.k, self.k2, q)  # (N, B, L, 3, 3)
        rot_t = rot.swapaxes(-1, -2)
        # p -> a + R (p - a) = p R^T + (a - a R^T), innermost link first
        offs = self.anchor_m[..., None, :] - self.anchor_m[..., None, :] @ rot_t  # (N, B, L, 1, 3)
        p = self.corners_m
        for li in range(self.joint_index.shape[1] - 1, -1, -1):
            p = p @ rot_t[:, :, li] + offs[:, :, li]
        return p
