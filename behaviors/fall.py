"""Fall detection from the torso's up vector (world model estimate or accelerometer).

Sign convention: the up vector is world up in the torso frame (x right, y forward), so a
robot lying on its back has up along +y and one lying face down along -y. Checked on
``shared/traces/nao0_leanfall_s1.jsonl``: facing +x, its head moves from x = -14.00 to
-14.52 while it falls (a fall backwards, whatever the program's name suggests), and lying
there the accelerometer reads (0.02, +9.79, 0.59).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from behaviors.base import BehaviorContext

UPRIGHT, FRONT, BACK, FALLING = "upright", "front", "back", "falling"


@dataclass
class FallDetector:
    """Low-pass the up vector and report ``upright``/``falling``/``front``/``back``.

    ``front``/``back`` need the tilt to last ``settle_cycles`` (accelerometer spikes on
    impact are not a fall); ``upright`` needs ``up_z`` back above ``recover_up_z``.
    """

    fallen_up_z: float = 0.45  # cos 63 deg
    recover_up_z: float = 0.8
    settle_cycles: int = 8
    alpha: float = 0.3  # low-pass weight of the newest sample

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._up = np.array([0.0, 0.0, 1.0])
        self._tilted = 0
        self.state = UPRIGHT
        self.falls = 0

    def update(self, ctx: BehaviorContext) -> str:
        up = ctx.up_vector()
        self._up = (1 - self.alpha) * self._up + self.alpha * up
        n = float(np.linalg.norm(self._up))
        up_z = self._up[2] / n if n > 1e-9 else 1.0
        if up_z < self.fallen_up_z:
            self._tilted += 1
            if self._tilted >= self.settle_cycles:
                new = BACK if self._up[1] >= 0 else FRONT
                if self.state in (UPRIGHT, FALLING):
                    self.falls += 1
                self.state = new
            elif self.state == UPRIGHT:
                self.state = FALLING
        else:
            self._tilted = 0
            if up_z >= self.recover_up_z or self.state == FALLING:
                self.state = UPRIGHT if up_z >= self.recover_up_z else self.state
        return self.state

    @property
    def fallen(self) -> bool:
        return self.state in (FRONT, BACK)
