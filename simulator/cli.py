"""``agent-sim``: the embedded SimSpark-compatible server and its tools.

Subcommands::

    agent-sim [serve] [--host H] [--agent-port 3100] [--monitor-port 3200]
                      [--sync | --realtime] [--vision-cheats] [--seed N]
    agent-sim replay TRACE.jsonl [--json]
    agent-sim bench [--robots N] [--seconds S] [--json]

``main`` returns an exit status; the console script (``[project.scripts]``) and
``python -m simulator.cli`` turn it into the process's.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import signal
import sys
from collections.abc import Sequence
from typing import Any, Callable

from agent.cli_args import port, positive_float, positive_int
from agent.perception import PLAY_MODES
from agent.trace_file import TraceError

log = logging.getLogger(__name__)

SUBCOMMANDS = ("serve", "replay", "bench")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="agent-sim", description="SimSpark-compatible NAO soccer simulator on MuJoCo")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS, help="more log output")
    sub = p.add_subparsers(dest="command")

    s = sub.add_parser("serve", parents=[common], help="run the server (default)")
    s.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    s.add_argument("--agent-port", type=port, default=3100, help="agent port (0 = any free port)")
    s.add_argument("--monitor-port", type=port, default=3200, help="monitor/trainer port (0 = any free port)")
    mode = s.add_mutually_exclusive_group()
    mode.add_argument("--sync", dest="sync", action="store_true", default=True,
                      help="sync mode: step when every agent sent (syn) (default)")
    mode.add_argument("--realtime", dest="sync", action="store_false", help="real-time mode: 50 Hz, no (syn) wait")
    s.add_argument("--vision-cheats", action="store_true", help="add mypos/myorien/ballpos to See")
    s.add_argument("--seed", type=int, default=0, help="seed of every random draw (noise, beam, referee)")
    s.add_argument("--play-mode", default="BeforeKickOff", choices=PLAY_MODES, help="initial play mode")
    s.add_argument("--sync-timeout", type=positive_float, default=1.0, metavar="S",
                   help="seconds to wait for a late (syn) before stepping without it (default 1.0)")

    r = sub.add_parser("replay", parents=[common], help="replay a real-server trace and compare")
    r.add_argument("trace", help="trace file (JSON lines, see shared/traces/README.md)")
    r.add_argument("--json", action="store_true", help="print one JSON object")

    b = sub.add_parser("bench", parents=[common], help="physics throughput")
    b.add_argument("--robots", type=positive_int, default=1)
    b.add_argument("--seconds", type=positive_float, default=5.0)
    b.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def _lazy(module: str, name: str) -> Callable[..., Any]:
    """``module.name`` or a RuntimeError that says it is not available yet."""
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise RuntimeError(f"{module}.{name} is not available in this installation ({e})") from e
    return fn


def _print_result(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(result, default=_json_default, sort_keys=True))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")


def _json_default(o: Any) -> Any:
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:  # pragma: no cover
        pass
    return str(o)


def _serve(args: argparse.Namespace) -> int:
    from simulator.server import ServerConfig, SimServer

    cfg = ServerConfig(
        host=args.host, agent_port=args.agent_port, monitor_port=args.monitor_port, sync=args.sync,
        real_time=not args.sync, vision_cheats=args.vision_cheats, seed=args.seed,
        play_mode=args.play_mode, sync_timeout_s=args.sync_timeout,
    )
    server = SimServer(cfg)
    try:
        server.bind()
    except OSError as e:
        log.error("cannot bind %s: %s", args.host, e)
        return 2

    def _stop(signum: int, _frame: Any) -> None:
        log.info("signal %s: stopping", signal.Signals(signum).name)
        server.request_stop()

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f"agent-sim: agent port {server.agent_port}, monitor port {server.monitor_port}, "
              f"{'sync' if args.sync else 'real-time'} mode", flush=True)
        server.serve_forever()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agent-sim``; returns the exit status."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if not any(a in SUBCOMMANDS for a in args_list) and not any(a in ("-h", "--help") for a in args_list):
        # default subcommand: serve (global -v flags may come first)
        lead = [a for a in args_list if a.startswith("-v") and set(a[1:]) <= {"v"} or a == "--verbose"]
        rest = [a for a in args_list if a not in lead]
        args_list = lead + ["serve"] + rest
    args = _parser().parse_args(args_list)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    if args.command == "serve":
        level = min(level, logging.INFO)
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "serve":
            return _serve(args)
        if args.command == "replay":
            result = _lazy("simulator.replay", "run_replay")(args.trace)
            _print_result(result, args.json)
            return 0
        if args.command == "bench":
            result = _lazy("simulator.bench", "run_bench")(args.robots, args.seconds)
            _print_result(result, args.json)
            return 0
    except RuntimeError as e:
        print(f"agent-sim: {e}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, TraceError) as e:  # missing file, not a trace
        print(f"agent-sim: {e}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
