"""Exactness check of ``World._motor_substep``'s saturation re-solve.

The library re-solves a substep after switching saturated motors off (``eq_active``) and
replacing them by a constant torque (``qfrc_applied``) with only the pipeline stages that
depend on those two inputs (constraint rows, islands, references, smooth acceleration,
constraint solver) instead of a full ``mj_forward``. This script runs the same seeded
scenarios with the library World and with a subclass whose re-solve is a full
``mj_forward`` from the same warm start and requires bitwise-identical state
(qpos, qvel, qacc, warm start, efc forces, unrounded sensor state) after every cycle and
identical perceptions.

    .venv/bin/python benchmarks/check_resolve_exact.py [--robots 24] [--cycles 400]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import mujoco
import numpy as np

from simulator.bench import _march_speeds
from simulator.world import World


class OldWorld(World):
    """World whose saturation re-solve is a full ``mj_forward`` (from the same warm start)."""

    resolves = 0

    def _resolve(self, applied: np.ndarray) -> None:
        OldWorld.resolves += 1
        d = self.data
        d.qacc_warmstart[:] = d.qacc
        mujoco.mj_forward(self.model, d)
        applied[:] = d.qfrc_applied


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _state(w: World) -> dict[str, np.ndarray]:
    d = w.data
    return {
        "qpos": d.qpos,
        "qvel": d.qvel,
        "qacc": d.qacc,
        "qacc_warmstart": d.qacc_warmstart,
        "qfrc_constraint": d.qfrc_constraint,
        "efc_force": d.efc_force[: d.nefc],
        "eq_active": d.eq_active,
        "qfrc_applied": d.qfrc_applied,
        "acc": w._acc,
        "frp_f": w._frp_f,
        "frp_c": w._frp_c,
        "frp_on": w._frp_on,
        "frozen": w.frozen,
        "diverged": w.diverged,
        "motor_comp": w._motor_comp if w._motor_comp is not None else np.zeros(0),
    }


def run(
    types: list[int], independent: bool, cycles: int, seed: int, limit_jitter: bool, march: bool = False
) -> tuple[int, float, float]:
    """Run old and new side by side; return (re-solves, old cpu s, new cpu s)."""
    old = OldWorld(types, independent=independent, seed=seed)
    new = World(types, independent=independent, seed=seed)
    n = len(types)
    rng = np.random.default_rng(seed + 1)
    for w in (old, new):
        for i in range(n):
            if independent:
                w.place_facing(i, -14.0, 3.0 * (i % 6) - 7.5, 0.4, 0.0)
            else:  # close together so that robots touch
                w.place_facing(i, 0.35 * (i % 4), 0.35 * (i // 4), 0.4, 45.0 * i)
    jl = len(old.layout.joint_names)
    maxs = old._max_speed
    OldWorld.resolves = 0
    t_old = t_new = 0.0
    cmd = np.zeros((n, jl))
    for c in range(cycles):
        if march:  # agent-sim bench's command pattern (few saturations)
            cmd = _march_speeds(c, n, old.layout.joint_names)
        elif c % 7 == 0:  # random speeds, often at the joints' max: saturates motors
            cmd = rng.uniform(-1.5, 1.5, (n, jl)) * maxs
            cmd[rng.random((n, jl)) < 0.2] = 0.0
            if c % 70 == 35:  # some robots idle (auto-disable / wake-up paths)
                cmd[rng.random(n) < 0.3] = 0.0
        if limit_jitter and c % 50 == 0:
            lim = rng.uniform(0.5, 12.0, (n, jl))
            old.torque_limit_nm[:] = lim
            new.torque_limit_nm[:] = lim
        if c == cycles // 2:  # a reset in the middle (velocities reset, drag skip)
            for w in (old, new):
                w.place_facing(0, 0.0 if not independent else -14.0, -7.5, 0.4, 10.0)
        for w in (old, new):
            w.set_joint_speeds(cmd)
        for w in (old, new) if c % 2 == 0 else (new, old):  # alternate the order (caches)
            a = time.process_time()
            w.step()
            if w is old:
                t_old += time.process_time() - a
            else:
                t_new += time.process_time() - a
        so, sn = _state(old), _state(new)
        for k in so:
            if not _same(so[k], sn[k]):
                diff = np.max(np.abs(np.asarray(so[k], float) - np.asarray(sn[k], float))) if so[k].shape == sn[k].shape else "shape"
                raise SystemExit(f"MISMATCH cycle {c} field {k}: max |diff| = {diff}")
        po, pn = old.perceive(), new.perceive()
        for f in dataclasses.fields(po):
            if not _same(getattr(po, f.name), getattr(pn, f.name)):
                raise SystemExit(f"MISMATCH cycle {c} perception {f.name}")
    return OldWorld.resolves, t_old, t_new


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=24)
    ap.add_argument("--cycles", type=int, default=400)
    ap.add_argument("--seed", type=int, default=3)
    a = ap.parse_args()
    cases = [
        ("independent type-0, agent-sim bench commands", [0] * a.robots, True, a.cycles, False, True),
        ("independent type-0, random saturating speeds", [0] * a.robots, True, a.cycles, False, False),
        ("independent type-0, random speeds and torque limits", [0] * a.robots, True, a.cycles, True, False),
        ("field, 8 mixed types touching", [0, 1, 2, 3, 4, 0, 1, 2], False, a.cycles // 2, True, False),
    ]
    for name, types, indep, cycles, jitter, march in cases:
        r, to, tn = run(types, indep, cycles, a.seed, jitter, march)
        rc = len(types) * cycles
        print(
            f"{name}: {cycles} cycles x {len(types)} robots bitwise identical; "
            f"{r} re-solves; CPU old {1e6 * to / rc:.1f} us/robot-cycle, new {1e6 * tn / rc:.1f} us/robot-cycle "
            f"({100 * (1 - tn / to):.1f}% less)"
        )
    print("OK")
    return 0


if __name__ == "__main__":
    sys.exit(main())
