"""Forward kinematics constants and batched evaluation from a ``RobotSpec``.

Product-of-exponentials form: every body is unrotated in the zero pose, so a point p of
a body (zero-pose torso coordinates) moves to ``A_1(A_2(...A_L(p)))`` with
``A_j(x) = a_j + Rot(axis_j, q_j) (x - a_j)``, ``a_j`` the joint anchor in zero-pose
torso coordinates and the chain running torso -> body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.constants import DEG
from agent.robot import RobotSpec
from agent.worldmodel.rotation import chain_product, hinge_matrices, homogeneous_rodrigues, skew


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
    index: np.ndarray  # (2,) [yaw_index, pitch_index]
    kh: np.ndarray  # (2, 4, 4) homogeneous hinge matrices (``rotation.homogeneous_rodrigues``)
    k2h: np.ndarray  # (2, 4, 4)

    @classmethod
    def from_robot(cls, robot: RobotSpec) -> "HeadGeometry":
        j1, j2 = robot.joint("hj1"), robot.joint("hj2")
        k1, k2 = skew(np.array(j1.axis, float)), skew(np.array(j2.axis, float))
        a1 = np.add(robot.body_pos_in_torso_m(j1.child), j1.anchor_m)
        a2 = np.add(robot.body_pos_in_torso_m(j2.child), j2.anchor_m)
        i1, i2 = robot.joint_index("hj1"), robot.joint_index("hj2")
        kh, k2h = hinge_matrices(np.stack([k1, k2]), np.stack([a1, a2]))
        return cls(i1, i2, k1, k1 @ k1, k2, k2 @ k2, a1, a2, np.array(robot.body_pos_in_torso_m("head"), float),
                   np.array([i1, i2]), kh, k2h)

    def transform(self, joint_deg: np.ndarray) -> np.ndarray:
        """Head frame (centred on the head) -> zero-pose torso frame, (N, 4, 4) homogeneous."""
        t = homogeneous_rodrigues(self.kh, self.k2h, joint_deg[:, self.index] * DEG)  # (N, 2, 4, 4)
        m = t[:, 0] @ t[:, 1]
        m[:, :3, 3] += m[:, :3, :3] @ self.head_centre_m  # origin at the head centre
        return m

    def pose(self, joint_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Head centre (N, 3) and head->torso rotation (N, 3, 3) from joint angles (N, J)."""
        m = self.transform(joint_deg)
        return m[:, :3, 3], m[:, :3, :3]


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
    pad_index: np.ndarray  # (B, L') joint_index padded to a power-of-two chain length
    pad_scale: np.ndarray  # (B, L') deg -> rad for real links, 0 for padding
    kh: np.ndarray  # (B, L', 4, 4) homogeneous hinge matrices (``rotation.homogeneous_rodrigues``)
    k2h: np.ndarray  # (B, L', 4, 4)
    corners_h: np.ndarray  # (B, 4, 4) homogeneous corners as columns (x, y, z, 1 rows)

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
        l_pad = 1 << max(n_l - 1, 0).bit_length()  # chain_product needs a power of two
        kh, k2h = np.zeros((n_b, l_pad, 4, 4)), np.zeros((n_b, l_pad, 4, 4))
        kh[:, :n_l], k2h[:, :n_l] = hinge_matrices(k, anc)
        idx_pad, act_pad = np.zeros((n_b, l_pad), int), np.zeros((n_b, l_pad))
        idx_pad[:, :n_l], act_pad[:, :n_l] = idx, act
        corners = np.array(corners)
        corners_h = np.concatenate([corners, np.ones(corners.shape[:-1] + (1,))], axis=-1).swapaxes(-1, -2)
        return cls(idx, act, k, k @ k, anc, corners, tuple(names), idx_pad, DEG * act_pad, kh, k2h, corners_h)

    def chain_transforms(self, joint_deg: np.ndarray) -> np.ndarray:
        """Zero-pose torso coords of each sole body -> torso frame, (N, B, 4, 4) homogeneous."""
        q = joint_deg[:, self.pad_index] * self.pad_scale  # (N, B, L') rad, padding 0
        return chain_product(homogeneous_rodrigues(self.kh, self.k2h, q))

    def corners_in_torso(self, joint_deg: np.ndarray) -> np.ndarray:
        """Sole corners (N, B, 4, 3) in the torso frame for joint angles (N, J) in degrees."""
        return (self.chain_transforms(joint_deg)[..., :3, :] @ self.corners_h).swapaxes(-1, -2)

    def corner_heights(self, joint_deg: np.ndarray, up: np.ndarray) -> np.ndarray:
        """``corners_in_torso(joint_deg) . up`` (N, B, 4) for torso-frame directions ``up`` (N, 3)."""
        m = self.chain_transforms(joint_deg)  # (N, B, 4, 4)
        f = up[:, None, None, :] @ m[..., :3, :]  # (N, B, 1, 4): the height functional per body
        return (f @ self.corners_h)[..., 0, :]
