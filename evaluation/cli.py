"""``agent-eval``: the paper's test protocols (§3.5, §4) -> JSON result and PNG figures.

    agent-eval sprint --model models/sprint_type0.onnx --episodes 1000 --json --plots out/
    agent-eval stop --sprint-model M1 --stop-model M2 --episodes-per-extent 100 --extents 0.42:1.80:0.06
    agent-eval sprint --model M --episodes 3 --host 127.0.0.1 --port 3100 --monitor-port 3200
    agent-eval stop --sprint-model M1 --stop-model M2 --episodes-per-extent 5 --host 127.0.0.1 --port 3100 --monitor-port 3200

Without ``--host`` the embedded simulator runs the episodes (batched, ``--workers``
processes); with it, a SimSpark server does, one episode after the other
(``evaluation.external``: reset by trainer commands, measured from ``mypos``/``myorien``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path
from typing import Any, Sequence

from agent.cli_args import count, port, positive_float, positive_int
from agent.handover_gate import MAX_WAIT_STEPS
from training.config import SPRINT_START_MODES, RandomizationConfig, parse_overrides

log = logging.getLogger("evaluation.cli")


def build_parser() -> argparse.ArgumentParser:
    """The ``agent-eval`` argument parser."""
    p = argparse.ArgumentParser(prog="agent-eval", description="Evaluate sprint/stop policies with the paper's protocols.")
    sub = p.add_subparsers(dest="cmd", required=True)

    def common(s: argparse.ArgumentParser) -> None:
        s.add_argument("--json", action="store_true", help="print the result as one JSON object")
        s.add_argument("--out", type=Path, default=None, help="also write the JSON result to this file")
        s.add_argument("--plots", type=Path, default=None, help="write PNG figures into this directory")
        s.add_argument("--workers", type=count, default=2, help="worker processes (embedded simulator)")
        s.add_argument("--batch", type=positive_int, default=50, help="robots simulated together per batch")
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--nice", type=int, default=0, help="niceness increment of the workers")
        s.add_argument("--no-progress", action="store_true")
        s.add_argument("--host", default=None, help="SimSpark server (default: embedded simulator)")
        s.add_argument("--port", type=port, default=3100, help="server agent port")
        s.add_argument("--monitor-port", type=port, default=3200, help="server monitor (trainer) port")
        s.add_argument("--randomize", default="", help='embedded simulator: JSON of training.config.RandomizationConfig '
                                                      'fields applied to every robot, e.g. \'{"mass_scale": 0.05}\'')

    s = sub.add_parser("sprint", help="falls, Fig. 3, magmaChallenge speed, 28 m speed, heading, flight, Fig. 4a")
    s.add_argument("--model", type=Path, required=True)
    s.add_argument("--episodes", type=positive_int, default=1000)
    s.add_argument("--magma-episodes", type=count, default=None, help="magmaChallenge runs (default: --episodes)")
    s.add_argument("--max-time-s", type=positive_float, default=20.0, help="time limit of a 28 m episode")
    s.add_argument("--start", choices=SPRINT_START_MODES, default="placed",
                   help="embedded simulator: placed at rest in the start pose (the paper's), or keyframe = standing, then "
                        "the runtime's sprint_pose crouch, as the agent starts in a match; episodes begin at the hand-over")
    s.add_argument("--fall-traces", action="store_true",
                   help="embedded simulator: keep the last 2.5 s of every fall (observations, actions, world-model errors) "
                        "and the survivors' signal envelope under \"fall_traces\" (read them with benchmarks/fall_anatomy.py)")
    common(s)
    t = sub.add_parser("stop", help="Fig. 5 sweep over running extents")
    t.add_argument("--sprint-model", type=Path, required=True)
    t.add_argument("--stop-model", type=Path, required=True)
    t.add_argument("--episodes-per-extent", type=positive_int, default=100)
    t.add_argument("--extents", default="0.42:1.80:0.06", help="a:b:step (inclusive) or a,b,c (s)")
    t.add_argument("--gate-lean-deg", type=float, default=None,
                   help="gated hand-over: at the first policy step from the extent whose world-model forward lean "
                        "is at most this (deg), as agent --stop-gate-lean-deg does (default: the gate stored in the stop "
                        "model, if any)")
    t.add_argument("--gate-max-steps", type=count, default=None, help=f"gated hand-over: policy steps (60 ms) it may wait at most (default: the stop model's, else {MAX_WAIT_STEPS})")
    t.add_argument("--no-gate", action="store_true", help="hand over at the extent even if the stop model records a gate")
    t.add_argument("--gate-acc-y", type=float, default=None,
                   help="gated hand-over: also wait while the accelerometer's forward (torso y) value is above this (m/s^2)")
    common(t)
    return p


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from evaluation import evaluate as E

    progress = not args.no_progress
    randomize = parse_overrides("--randomize", args.randomize, RandomizationConfig) if args.randomize else None
    if args.cmd == "stop" and args.gate_acc_y is not None and args.gate_lean_deg is None:
        raise ValueError("--gate-acc-y needs --gate-lean-deg")
    if args.host is not None:
        if randomize:
            raise ValueError("--randomize applies to the embedded simulator only")
        if args.cmd == "sprint" and args.start != "placed":
            raise ValueError("--start applies to the embedded simulator only")
        if args.cmd == "sprint" and args.fall_traces:
            raise ValueError("--fall-traces applies to the embedded simulator only")
        from evaluation import external as X

        if args.cmd == "sprint":
            return X.evaluate_sprint_external(str(args.model), args.host, args.port, args.monitor_port,
                                              episodes=args.episodes, magma_episodes=args.magma_episodes,
                                              max_time_s=args.max_time_s, progress=progress)
        return X.evaluate_stop_external(str(args.sprint_model), str(args.stop_model), args.host, args.port,
                                        args.monitor_port, E.parse_extents(args.extents),
                                        episodes_per_extent=args.episodes_per_extent, progress=progress,
                                        gate_lean_deg=args.gate_lean_deg, gate_max_steps=args.gate_max_steps,
                                        gate_acc_y_mps2=args.gate_acc_y, model_gate=not args.no_gate)
    if args.cmd == "sprint":
        return E.evaluate_sprint(str(args.model), args.episodes, args.workers, args.batch, args.seed, args.max_time_s,
                                 args.magma_episodes, progress, args.nice, randomize, args.start, args.fall_traces)
    return E.evaluate_stop(str(args.sprint_model), str(args.stop_model), E.parse_extents(args.extents),
                           args.episodes_per_extent, args.workers, args.batch, args.seed, progress, args.nice, randomize,
                           args.gate_lean_deg, args.gate_max_steps, args.gate_acc_y, not args.no_gate)


def _brief(result: dict[str, Any], cmd: str) -> str:
    if cmd == "sprint":
        keys = ("episodes", "falls", "magma_speed_mps", "magma_speed_sd_mps", "speed_28m_mps", "heading_dev_mean_deg",
                "heading_dev_sd_deg", "flight_fraction", "wall_time_s")
        return "\n".join(f"{k:>22}: {result.get(k)}" for k in keys)
    lines = [f"episodes {result['episodes']}  falls {result['falls']} ({result.get('sprint_falls', 0)} before the hand-over)  "
             f"successes {result['successes']}",
             "extent_s  max_speed_mps  stop_distance_m  rotation_deg  falls (after s, side)"]
    for r in result["extents"]:
        sides = ", ".join(f"{n} {k}" for k, n in r.get("fall_sides", {}).items())
        times = " ".join(f"{t:.2f}" for t in r.get("fall_times_s", []))
        lines.append(f"{r['extent_s']:8.2f}  {_g(r['max_speed_mps']):>13}  {_g(r['stop_distance_m']):>15}  "
                     f"{_g(r['rotation_deg']):>12}  {r['falls']}" + (f" ({times}; {sides})" if times else ""))
    return "\n".join(lines)


def _g(v: Any) -> str:
    return "-" if v is None else f"{v:.4g}"


def main(argv: Sequence[str] | None = None) -> int:
    """``agent-eval``: run an evaluation and print its result; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from agent.policy.metadata import ModelError
    from evaluation.evaluate import json_safe

    try:
        result = json_safe(_run(args))
    except (ModelError, FileNotFoundError, ConnectionError, ValueError) as e:
        log.error("%s", e)
        return 1
    if args.plots is not None:
        from evaluation import plots

        paths = plots.plot_sprint(result, args.plots) if args.cmd == "sprint" else plots.plot_stop(result, args.plots)
        for p in paths:
            log.info("wrote %s", p)
    text = json.dumps(result, sort_keys=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    try:
        print(text if args.json else _brief(result, args.cmd), flush=True)
    except BrokenPipeError:  # the reader (e.g. ``| head``) left early; the result is in --out when asked for
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
