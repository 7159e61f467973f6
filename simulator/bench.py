"""Throughput benchmark of the embedded simulator (``agent-sim bench``).

Counts simulated robot-cycles (0.02 s of one robot, perception and vision hook on,
``DEFAULT_PHYSICS``) per wall-clock second, using both cores via :class:`ParallelWorld`.
"""

from __future__ import annotations

import logging
import os
import time

import numpy as np

from simulator.physics_config import DEFAULT_PHYSICS, PhysicsConfig, config_hash
from simulator.world import ParallelWorld, World

log = logging.getLogger(__name__)


def _march_speeds(t: int, n: int, jn: tuple[str, ...]) -> np.ndarray:
    """Some joint motion so that the contact solver works as in training (knee/hip swing)."""
    cmds = np.zeros((n, len(jn)))
    phase = np.arange(n) * 0.3 + t * 0.02 * 2 * np.pi * 1.5
    for name, amp in (("rlj3", 1.0), ("llj3", -1.0), ("rlj4", -1.0), ("llj4", 1.0)):
        cmds[:, jn.index(name)] = amp * np.sin(phase)
    cmds[:, jn.index("hj1")] = 0.01 * (1 if t % 2 else -1)
    return cmds


def run_bench(robots: int, seconds: float, workers: int | None = None, config: PhysicsConfig = DEFAULT_PHYSICS) -> dict:
    """Step ``robots`` independent NAOs for about ``seconds`` and report the throughput.

    Returns ``robot_cycles_per_s``, ``cycles``, ``robots``, ``workers``, ``wall_s``,
    ``config_hash``, ``load_avg`` (1-min load average at the end) and
    ``robot_cycles_per_cpu_s``: the throughput an otherwise idle machine would give,
    from the CPU time actually used (busiest worker + the driving process, which
    runs while the workers wait) -- comparable between runs on a loaded machine. ``workers`` defaults to the number of CPU cores (at most 2 used
    when ``robots`` is small). ``workers=1`` runs a plain World in this process.
    """
    workers = workers or min(os.cpu_count() or 1, 2)
    types = [0] * robots
    if workers <= 1:
        w = World(types, independent=True, seed=0, config=config)
        jn = w.layout.joint_names
        for i in range(robots):
            w.place_facing(i, -14.0 + 0.0 * i, 3.0 * (i % 6) - 7.5, 0.4, 0.0)
        step = lambda t: (w.set_joint_speeds(_march_speeds(t, robots, jn)), w.step(), w.perceive())  # noqa: E731
        close = lambda: None  # noqa: E731
        worker_cpu = lambda: [0.0]  # noqa: E731
    else:
        pw = ParallelWorld(types, workers=workers, independent=True, seed=0, config=config)
        jn = pw.layout.joint_names
        step = lambda t: pw.cycle(_march_speeds(t, robots, jn))  # noqa: E731
        close = pw.close
        worker_cpu = lambda: pw.call("cpu_time_s")  # noqa: E731
    try:
        for t in range(5):  # warm-up (process start, first contacts)
            step(t)
        cpu_w0 = np.array(worker_cpu())
        t0, c0 = time.perf_counter(), time.process_time()
        cycles = 0
        while time.perf_counter() - t0 < seconds:
            step(cycles)
            cycles += 1
        wall = time.perf_counter() - t0
        cpu_main = time.process_time() - c0
        cpu_w = np.array(worker_cpu()) - cpu_w0
    finally:
        close()
    res = {
        "robot_cycles_per_s": robots * cycles / wall,
        "cycles": cycles,
        "robots": robots,
        "workers": workers,
        "wall_s": wall,
        "config_hash": config_hash(config),
        "robot_cycles_per_cpu_s": robots * cycles / (float(cpu_w.max()) + cpu_main) if workers > 1 else robots * cycles / cpu_main,
        "load_avg": os.getloadavg()[0],
    }
    log.info("bench: %s", res)
    return res
