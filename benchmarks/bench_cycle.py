"""Time one control cycle over the real traces, with the other core busy; prints JSON.

cycle = parse + world model update + observation + ONNX inference (80 -> 64 -> 64 -> 20 MLP)
+ command string, for every message of ``shared/traces/nao0_*.jsonl`` (vision cycles
included). The policy is ``models/sprint_type0.onnx`` when it exists, else a random MLP
exported with torch (or written with onnx.helper when torch is missing) into a temp dir.
Inference runs every cycle here (the runtime runs it every 3rd), which bounds the worst case.

    .venv/bin/python benchmarks/bench_cycle.py [--repeat 3] [--no-busy] [--pin] [--no-gc-freeze]

The machine's 1-minute load average is reported: other processes compete for the two
cores too, and the tail (p99) mostly measures that competition.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent.action import full_command_rad_s, speeds_from_targets, targets_from_action  # noqa: E402
from agent.paths import models_dir, traces_dir  # noqa: E402
from agent.policy.metadata import PolicyMetadata  # noqa: E402
from agent.policy.onnx_policy import load_policy, store_metadata, write_random_policy  # noqa: E402
from agent.perception import PerceptionBatch  # noqa: E402
from agent.robot import nao  # noqa: E402
from agent.runtime import _protocol, freeze_startup_heap  # noqa: E402
from agent.worldmodel import WorldModel  # noqa: E402

OBS_DIM = 80


def _busy(stop: "mp.synchronize.Event") -> None:
    x = 0
    while not stop.is_set():
        for _ in range(10000):
            x += 1


def _observation_fn():
    """agent.observation's builder when present, else a stand-in of the same size and cost class."""
    try:
        from agent import observation

        return (lambda state, robot: observation.build_observation(state, robot)[0]), True
    except (ImportError, AttributeError):
        def stand_in(state, robot):
            return np.concatenate([state.joint_deg[0, 2:] / 100.0, state.d_joint_dps[0, 2:] / 500.0, state.gyro_dps[0] / 100.0,
                                   state.acc_mps2[0] / 10.0, state.force[0].ravel()[:12], [state.z_m[0], state.heading_deg[0] / 180.0,
                                   state.tilt_deg[0] / 90.0, state.counter[0] / 100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])[:OBS_DIM]
        return stand_in, False


def _torch_policy(path: Path, meta: PolicyMetadata) -> Path:
    import onnx
    import torch

    net = torch.nn.Sequential(torch.nn.Linear(OBS_DIM, 64), torch.nn.Tanh(), torch.nn.Linear(64, 64), torch.nn.Tanh(),
                              torch.nn.Linear(64, meta.act_dim), torch.nn.Tanh())
    torch.onnx.export(net, torch.zeros(1, OBS_DIM), str(path), input_names=["obs"], output_names=["action"],
                      dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}}, opset_version=17, dynamo=False)
    model = onnx.load(str(path))
    store_metadata(model, meta)
    onnx.save(model, str(path))
    return path


def _policy(robot, tmp: Path):
    trained = models_dir() / "sprint_type0.onnx"
    if trained.is_file():
        return load_policy(trained, robot), str(trained)
    meta = PolicyMetadata(behavior="sprint", robot_type=0, obs_layout_version="bench", obs_dim=OBS_DIM,
                          act_dim=len(robot.body_joint_names), joint_order=robot.body_joint_names)
    try:
        path, how = _torch_policy(tmp / "sprint_type0.onnx", meta), "random MLP (torch export)"
    except Exception:  # torch missing or its exporter unavailable
        path, how = write_random_policy(tmp / "sprint_type0.onnx", meta), "random MLP (onnx.helper)"
    return load_policy(path, robot, obs_layout_version="bench", obs_dim=OBS_DIM), how


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-busy", action="store_true")
    ap.add_argument("--pin", action="store_true", help="pin the agent to core 0, the busy loop to core 1")
    ap.add_argument("--no-gc-freeze", action="store_true", help="skip the runtime's gc.freeze() after start-up")
    args = ap.parse_args(argv)
    robot = nao(0)
    msgs = []
    for f in sorted(traces_dir().glob("nao0_*.jsonl")):
        for line in f.read_text().splitlines()[1:]:
            msgs.append(json.loads(line)["recv"])
    p = _protocol()
    obs_fn, real_obs = _observation_fn()
    stop = mp.Event()
    busy = None if args.no_busy else mp.Process(target=_busy, args=(stop,), daemon=True)
    pin = args.pin and hasattr(os, "sched_setaffinity") and (os.cpu_count() or 1) > 1
    with tempfile.TemporaryDirectory() as tmp:
        policy, policy_src = _policy(robot, Path(tmp))
        if busy:
            busy.start()
            if pin:  # the busy loop on core 1, the agent on core 0
                os.sched_setaffinity(busy.pid, {1})
        if pin:
            os.sched_setaffinity(0, {0})
        if not args.no_gc_freeze:  # as agent.runtime.run does before its loop
            freeze_startup_heap()
        times_us, vision_us = [], []
        stages: dict[str, list[float]] = {k: [] for k in ("parse", "batch", "world_model", "observation", "inference", "command")}
        eff = robot.effector_names
        for rep in range(args.repeat):
            wm = WorldModel(robot)
            state = wm.initial_state(1)
            for text in msgs:
                t0 = time.perf_counter_ns()
                per = p.parse_perception(text)
                t1 = time.perf_counter_ns()
                batch = PerceptionBatch.from_perceptions([per], robot)
                t2 = time.perf_counter_ns()
                state = wm.update(state, batch)
                t3 = time.perf_counter_ns()
                obs = obs_fn(state, robot)
                t4 = time.perf_counter_ns()
                x = policy.act(obs)
                t5 = time.perf_counter_ns()
                target = targets_from_action(x[None], robot)
                body = speeds_from_targets(target, state.joint_deg[:, 2:], robot)
                cmd = p.joint_speed_command(eff, full_command_rad_s(body, robot, rep)[0])
                t6 = time.perf_counter_ns()
                dt = (t6 - t0) / 1000.0
                if rep > 0 or args.repeat == 1:  # first pass warms caches
                    for k, a, b in zip(stages, (t0, t1, t2, t3, t4, t5), (t1, t2, t3, t4, t5, t6)):
                        stages[k].append((b - a) / 1000.0)
                    times_us.append(dt)
                    if per.vision is not None:
                        vision_us.append(dt)
        assert cmd
    stop.set()
    if busy:
        busy.join(2)
    a, v = np.array(times_us), np.array(vision_us)
    print(json.dumps({
        "cycles": int(a.size), "median_us": round(float(np.median(a)), 1), "p99_us": round(float(np.percentile(a, 99)), 1),
        "max_us": round(float(a.max()), 1), "vision_cycles": int(v.size),
        "vision_median_us": round(float(np.median(v)), 1), "vision_p99_us": round(float(np.percentile(v, 99)), 1),
        "target_p99_us": 1000.0, "busy_core": busy is not None, "gc_freeze": not args.no_gc_freeze,
        "load_avg_1min": round(os.getloadavg()[0], 2), "policy": policy_src,
        "observation": "agent.observation" if real_obs else "stand-in (agent.observation not available)",
        "traces": "nao0_*.jsonl",
        "stages_p50_p99_us": {k: [round(float(np.median(v)), 1), round(float(np.percentile(v, 99)), 1)] for k, v in stages.items()},
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
