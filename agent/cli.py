"""``agent``: run one player, inspect a trace, or launch a team.

    agent --behavior sprint                   embedded simulator, robot at (-14, 0) facing +x, PlayOn
    agent --host H --port 3100 --unum 7 ...   one player against a real server
    agent inspect TRACE.jsonl --json          world-model report of a recorded trace
    agent team --host H --port 3100           up to 11 players with a legal mix of robot types

Without ``--host`` the embedded simulator is started on free loopback ports (in a thread),
the robot is placed by trainer commands and the play mode set to PlayOn, so a fresh
checkout can run ``agent --behavior sprint`` and see what happened.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
from pathlib import Path
from typing import Any, Sequence

from agent.cli_args import count, port, robot_type, seconds_or_zero, unum
from agent.robot import LANDMARKS

log = logging.getLogger("agent")

SUBCOMMANDS = ("run", "inspect", "team")
#: ``sprint-stop``: the paper's point a -> b (sprint, hand over to stop near ``--target``),
#: which is what ``sprint`` does when a target is given.
ALIASES = {"sprint-stop": "sprint"}
#: Where the embedded run places the robot: team frame x, y (m), heading (deg, 0 = +x).
EMBEDDED_START = (-14.0, 0.0, 0.0)
PLACEMENT_CYCLES = 5  # the trainer move is re-sent this many cycles (as the recordings did)
#: Half length and half width of the field, m: its corner flags (F1R etc.) stand there.
_FIELD_HALF_M = (max(abs(p[0]) for k, p in LANDMARKS.items() if k.startswith("F")),
                 max(abs(p[1]) for k, p in LANDMARKS.items() if k.startswith("F")))


def _on_field(x_m: float, y_m: float) -> bool:
    return abs(x_m) <= _FIELD_HALF_M[0] and abs(y_m) <= _FIELD_HALF_M[1]


def start_embedded_server(*, sync: bool = True, host: str = "127.0.0.1", seed: int = 0) -> Any:
    """The embedded simulator in a background thread on free ports (``agent_port``, ``monitor_port``, ``stop()``)."""
    from simulator.server import start_server

    handle = start_server(host=host, agent_port=0, monitor_port=0, sync=sync, real_time=not sync, seed=seed)
    log.info("embedded simulator: agent port %d, monitor port %d", handle.agent_port, handle.monitor_port)
    return handle


def add_player_options(p: argparse.ArgumentParser) -> None:
    """Add the options of one player (server, team, robot, behaviour) to ``p``."""
    p.add_argument("--host", default=None, help="server host (default: start the embedded simulator)")
    p.add_argument("--port", type=port, default=3100, help="agent port (default 3100)")
    p.add_argument("--monitor-port", type=port, default=3200, help="monitor/trainer port (default 3200)")
    p.add_argument("--team", default="Sprinters", help="team name")
    p.add_argument("--unum", type=unum, default=0, help="uniform number 1-11 (0: the server picks)")
    p.add_argument("--robot-type", type=robot_type, default=0, help="NAO type 0-4")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--sync", dest="sync", action="store_true", default=None, help="sync mode: (syn) every cycle")
    mode.add_argument("--realtime", dest="sync", action="store_false", help="real-time mode (default with --host)")
    p.add_argument("--behavior", default="sprint", help="behaviour to run in PlayOn (default sprint; sprint-stop = sprint, then stop at --target)")
    p.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"), default=None, help="team-frame point to run to")
    p.add_argument("--formation", type=float, nargs=3, metavar=("X", "Y", "DEG"), default=None,
                   help="beam position in BeforeKickOff (default -14 0 0)")
    p.add_argument("--stop-gate-lean-deg", type=float, default=None,
                   help="hand over from sprint to stop only when leaning forward at most this (deg), waiting at most "
                        "--stop-gate-max-steps (default: the gate stored in the stop model, if any, else at once; inf: no gate)")
    p.add_argument("--stop-gate-acc-y", type=float, default=None,
                   help="with --stop-gate-lean-deg: also wait while the accelerometer's forward (torso y) value is above "
                        "this (m/s^2)")
    p.add_argument("--stop-gate-max-steps", type=count, default=None,
                   help="policy steps (60 ms) a due stop waits at most for the gate (default: the stop model's, else 4)")
    p.add_argument("--seconds", type=seconds_or_zero, default=10.0, help="run length in simulation seconds (0: until GameOver)")
    p.add_argument("--models-dir", type=Path, default=None, help="policy folder (default models/)")
    p.add_argument("--sim-seed", type=count, default=0,
                   help="seed of the embedded simulator (vision noise, calibration offset, beam noise; default 0); "
                        "not used with --host")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--log-level", default="WARNING", help="DEBUG, INFO, WARNING, ERROR")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="agent", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command")
    add_player_options(sub.add_parser("run", help="run one player (the default)"))
    ins = sub.add_parser("inspect", help="world-model report of a recorded trace")
    ins.add_argument("trace", type=Path)
    ins.add_argument("--json", action="store_true", help="print one JSON object")
    ins.add_argument("--log-level", default="WARNING")
    from agent.team import add_team_options

    add_team_options(sub.add_parser("team", help="launch a team of players"))
    return p


def _print_summary(summary: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(summary, default=str))
        return
    s = summary
    print(f"player {s['unum']} ({s['side']}, type {s['robot_type']}), behaviour {s['behavior']}: "
          f"{s['cycles']} cycles in {s['sim_time_s']:.2f} s simulated ({s['wall_time_s']:.2f} s wall), "
          f"{s['missed_cycles']} missed, end: {s['end_reason']}")
    print(f"  distance {s['distance_m']:.2f} m (net {s['displacement_m']:.2f} m) in {s['moving_time_s']:.2f} s, "
          f"average speed {s['avg_speed_mps']:.2f} m/s, falls {s['falls']}")
    if s["start_xy_m"] and s["end_xy_m"]:
        print(f"  from ({s['start_xy_m'][0]:.2f}, {s['start_xy_m'][1]:.2f}) to ({s['end_xy_m'][0]:.2f}, {s['end_xy_m'][1]:.2f}) "
              "(world-model estimates)")
    print(f"  behaviours: {' -> '.join(s['behaviors_run']) or '-'}")
    for w in s["warnings"]:
        print(f"  warning: {w}")


def run_player(args: argparse.Namespace) -> dict[str, Any]:
    """Connect (starting the embedded simulator without ``--host``), init, run; the summary as a dict."""
    from agent.connection import AgentConnection, TrainerConnection
    from agent.runtime import build_loop, init_player, run

    embedded = args.host is None
    sync = embedded if args.sync is None else args.sync
    if not embedded and args.sim_seed:
        log.warning("--sim-seed %d is not used with --host (the server there has its own)", args.sim_seed)
    server = start_embedded_server(sync=sync, seed=args.sim_seed) if embedded else None
    try:
        host = "127.0.0.1" if embedded else args.host
        port = server.agent_port if embedded else args.port
        unum = args.unum or (1 if embedded else 0)
        conn = AgentConnection(host, port, sync=sync, retries=10 if embedded else 3)
        trainer = None
        try:
            robot, init = init_player(conn, args.robot_type, unum, args.team)
            formation = tuple(args.formation) if args.formation else EMBEDDED_START
            target = tuple(args.target) if args.target else None
            behavior = ALIASES.get(args.behavior, args.behavior)
            loop = build_loop(robot, init, behavior=behavior, target_m=target, formation_m=formation,
                              models_dir=args.models_dir, stop_gate_lean_deg=args.stop_gate_lean_deg,
                              stop_gate_acc_y_mps2=args.stop_gate_acc_y, stop_gate_max_steps=args.stop_gate_max_steps)
            hook = None
            if embedded:
                trainer = TrainerConnection(host, server.monitor_port, retries=10)
                hook = _embedded_setup(trainer, init.unum, init.side)
            seconds = args.seconds if args.seconds > 0 else None
            summary = run(conn, loop, seconds=seconds, first_message=init.first_message, behavior=behavior,
                          before_reply=hook)
        finally:
            if trainer is not None:
                trainer.close()
            conn.close()
    finally:
        if server is not None:
            server.stop()
    return summary.to_dict()


def _embedded_setup(trainer: Any, unum: int, side: str):
    """Per-cycle hook: place the robot at EMBEDDED_START facing +x, ball out of the way, PlayOn."""
    x, y, heading = EMBEDDED_START
    if side == "right":  # trainer commands are in the world frame
        x, y, heading = -x, -y, heading + 180.0

    def hook(cycle: int) -> None:
        if cycle < PLACEMENT_CYCLES:
            trainer.place_agent(unum, side, x, y, heading)
            if cycle == 0:
                trainer.move_ball(0.0, 9.0)
                trainer.play_mode("PlayOn")

    return hook


def _inspect(args: argparse.Namespace) -> int:
    from agent.inspect_trace import inspect_trace

    report = inspect_trace(args.trace)
    print(json.dumps(report, default=str) if args.json else json.dumps(report, indent=2, default=str))
    return 0


def _on_sigterm(signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agent``; returns the exit status (no traceback for expected failures)."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if not args_list or (args_list[0] not in SUBCOMMANDS and args_list[0] not in ("-h", "--help")):
        args_list = ["run", *args_list]
    parser = _parser()
    args = parser.parse_args(args_list)
    if getattr(args, "stop_gate_acc_y", None) is not None and args.stop_gate_lean_deg is None:
        parser.error("--stop-gate-acc-y needs --stop-gate-lean-deg")
    if getattr(args, "behavior", None) == "sprint-stop" and args.target is None:
        parser.error("--behavior sprint-stop needs --target X Y (the team-frame point to stop at)")
    if getattr(args, "target", None) is not None and not _on_field(*args.target):
        parser.error(f"--target {args.target[0]:g} {args.target[1]:g} is off the field "
                     f"(|x| <= {_FIELD_HALF_M[0]:g} m, |y| <= {_FIELD_HALF_M[1]:g} m)")
    models = getattr(args, "models_dir", None)
    if models is not None and not models.is_dir():
        what = "a file, not a folder" if models.exists() else "no such folder"
        parser.error(f"--models-dir {models}: {what} (it names the folder of sprint_type<T>.onnx, stop_type<T>.onnx, ...)")
    logging.basicConfig(level=getattr(logging, str(args.log_level).upper(), logging.WARNING),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from agent.connection import ConnectionLost, InitFailed
    from agent.policy.metadata import ModelError
    from agent.trace_file import TraceError
    from behaviors.registry import UnknownBehavior

    old = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        if args.command == "inspect":
            return _inspect(args)
        if args.command == "team":
            from agent.team import run_team

            return run_team(args)
        summary = run_player(args)
        _print_summary(summary, args.json)
        return 0
    except ConnectionLost as e:
        print(f"agent: connection lost: {e}", file=sys.stderr)
        return 3
    except InitFailed as e:
        print(f"agent: init failed: {e}", file=sys.stderr)
        return 4
    except (ModelError, UnknownBehavior, TraceError, FileNotFoundError) as e:
        print(f"agent: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("agent: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old)


if __name__ == "__main__":
    raise SystemExit(main())
