"""Per-cycle ground truth of a batched ``simulator.world.World`` while an env drives it.

``training.envs`` steps three server cycles per policy step and exposes no per-cycle
hook, so ``CycleRecorder`` wraps the ``perceive`` method of the env's World instance:
``SimBatch`` calls ``World.perceive()`` once after every ``World.step()`` (and once after
a placement), so each call is one sample of every robot. The perception object is
passed through untouched; the recorder only reads the World's ground truth and the foot
contact flags of that perception (the simulator's own contacts, as the FRP perceptors
report them). The measurement never feeds back into the policy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from simulator.physics_config import CYCLE_S


@dataclass
class Recording:
    """Samples of N robots: arrays with a leading time axis T (one sample per cycle).

    ``t_s`` (T,) time since recording started (the placement is sample 0 at t = 0);
    ``torso_xyz_m`` (T, N, 3); ``up_z`` (T, N) z of the torso's up axis; ``yaw_deg``
    (T, N) facing (0 = +x); ``feet_contact`` (T, N, S) bool; ``extra``: the columns the
    recorder was asked for, by name, each (T, N, ...).
    """

    t_s: np.ndarray
    torso_xyz_m: np.ndarray
    up_z: np.ndarray
    yaw_deg: np.ndarray
    feet_contact: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.t_s.size)

    def robot(self, i: int, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
        """Robot ``i``'s samples ``start:stop`` as a dict of 1-robot arrays."""
        sl = slice(start, stop)
        return {
            "t_s": self.t_s[sl], "xyz_m": self.torso_xyz_m[sl, i], "up_z": self.up_z[sl, i],
            "yaw_deg": self.yaw_deg[sl, i], "feet_contact": self.feet_contact[sl, i],
        }


class CycleRecorder:
    """Attach to a World; ``start()`` begins a recording, ``snapshot()`` returns it.

    ``extra`` names more per-cycle columns, each read from the World by its function (e.g.
    ``{"cmd_rad_s": lambda w: w.joint_speed_commands()}``); they land in ``Recording.extra``.
    """

    def __init__(self, world: Any, extra: Mapping[str, Callable[[Any], np.ndarray]] | None = None) -> None:
        self.world = world
        self._extra = dict(extra or {})
        self._orig = world.perceive
        self._active = False
        self._last_cycle = -1
        self._t0_cycle = 0
        self._cols: dict[str, list[np.ndarray]] = {}
        self._cycles: list[int] = []
        world.perceive = self._perceive  # instance attribute shadows the method

    def detach(self) -> None:
        """Restore the World's own ``perceive``."""
        self.world.perceive = self._orig

    def start(self) -> None:
        """Forget previous samples; the next perception is sample 0."""
        self._active = True
        self._last_cycle = -1
        self._cols = {k: [] for k in ("xyz", "up", "yaw", "contact", *self._extra)}
        self._cycles = []

    def stop(self) -> None:
        self._active = False

    def _perceive(self, *args: Any, **kwargs: Any) -> Any:
        p = self._orig(*args, **kwargs)
        if self._active:
            w = self.world
            sample = {"xyz": w.torso_pos_m(), "up": w.torso_rotation()[:, 2, 2], "yaw": w.facing_deg(),
                      "contact": np.asarray(p.force_contact, bool).copy()}
            sample.update((k, np.array(f(w), copy=True)) for k, f in self._extra.items())
            first = not self._cycles
            if first or w.cycle != self._last_cycle:
                if first:
                    self._t0_cycle = w.cycle
                self._cycles.append(w.cycle)
                for k, v in sample.items():
                    self._cols[k].append(v)
                self._last_cycle = w.cycle
            else:  # a second perception in the same cycle (placement): replace the sample
                for k, v in sample.items():
                    self._cols[k][-1] = v
        return p

    @property
    def n_samples(self) -> int:
        return len(self._cycles)

    def latest(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(torso xyz (N, 3), up z (N,), t_s) of the newest sample."""
        return self._cols["xyz"][-1], self._cols["up"][-1], (self._cycles[-1] - self._t0_cycle) * CYCLE_S

    def snapshot(self) -> Recording:
        c = self._cols
        return Recording(
            t_s=(np.asarray(self._cycles) - self._t0_cycle) * CYCLE_S,
            torso_xyz_m=np.stack(c["xyz"]), up_z=np.stack(c["up"]), yaw_deg=np.stack(c["yaw"]),
            feet_contact=np.stack(c["contact"]), extra={k: np.stack(c[k]) for k in self._extra},
        )
