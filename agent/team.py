"""Launch a team: up to 11 players, a legal mix of robot types, each with its type's models.

Composition rules (reference §1.6, checked by the server at ``init``): at most 7 robots of
one type, at least 3 different types, at most 9 robots in the two most used types, at most
11 players. A team of fewer than 11 must still be completable legally.

``agent team --host H --port P`` runs the players as child processes and waits;
``--detach`` starts them in the background and writes their PIDs to ``--pid-file``
(what ``start.sh`` does; ``kill.sh`` kills exactly those PIDs).
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from agent.cli_args import port, robot_types, seconds_or_zero

log = logging.getLogger(__name__)

#: Team composition limits (reference §1.6; the server's referee uses these too).
MAX_PLAYERS = 11
MAX_PER_TYPE = 7
MIN_TYPES = 3
MAX_TWO_MOST_USED = 9
#: Default robot type per uniform number 1..11 (legal: 3/3/2/2/1).
DEFAULT_TYPES: tuple[int, ...] = (0, 1, 1, 2, 0, 1, 2, 3, 3, 4, 0)
#: Beam positions per uniform number, team frame (x, y m, heading deg).
FORMATION: tuple[tuple[float, float, float], ...] = (
    (-14.0, 0.0, 0.0), (-10.0, 4.0, 0.0), (-10.0, -4.0, 0.0), (-10.0, 0.0, 0.0), (-7.0, 6.0, 0.0),
    (-7.0, -6.0, 0.0), (-6.0, 2.0, 0.0), (-6.0, -2.0, 0.0), (-3.0, 7.0, 0.0), (-3.0, -7.0, 0.0), (-2.5, 0.0, 0.0),
)


def composition_problems(types: Sequence[int], *, complete: bool | None = None) -> list[str]:
    """Why ``types`` (one robot type per player) is not a legal team; empty when legal.

    ``complete``: check as a full team (default: only when 11 players); otherwise check
    that the remaining slots can still make it legal."""
    n = len(types)
    complete = n == MAX_PLAYERS if complete is None else complete
    out = []
    if n > MAX_PLAYERS:
        out.append(f"{n} players > {MAX_PLAYERS}")
    bad = sorted({t for t in types if t not in range(5)})
    if bad:
        out.append(f"unknown robot types {bad}")
    counts = Counter(types)
    for t, c in sorted(counts.items()):
        if c > MAX_PER_TYPE:
            out.append(f"{c} robots of type {t} > {MAX_PER_TYPE}")
    top2 = sum(c for _, c in counts.most_common(2))
    if top2 > MAX_TWO_MOST_USED:
        out.append(f"{top2} robots in the two most used types > {MAX_TWO_MOST_USED}")
    missing = max(0, MIN_TYPES - len(counts))
    if complete and missing:
        out.append(f"{len(counts)} robot types < {MIN_TYPES}")
    elif not complete and missing > MAX_PLAYERS - n:
        out.append(f"{len(counts)} robot types and only {MAX_PLAYERS - n} free slots: cannot reach {MIN_TYPES} types")
    return out


def check_composition(types: Sequence[int], *, complete: bool | None = None) -> None:
    """Raise ValueError naming every violated rule."""
    problems = composition_problems(types, complete=complete)
    if problems:
        raise ValueError(f"illegal team {list(types)}: " + "; ".join(problems))


@dataclass(frozen=True)
class PlayerPlan:
    """One player of a team: uniform number, robot type, behaviour and beam spot (x m, y m, deg)."""

    unum: int
    robot_type: int
    behavior: str
    formation: tuple[float, float, float]
    warning: str = ""


def plan_team(n_players: int, types: Sequence[int] | None = None, *, behavior: str = "sprint",
              fallback: str = "stand", models_dir: Path | None = None) -> list[PlayerPlan]:
    """Uniform numbers 1..n with a legal type mix; a type without a model gets ``fallback``."""
    from agent.policy.onnx_policy import model_path
    from behaviors.registry import create_registry

    if not 1 <= n_players <= MAX_PLAYERS:
        raise ValueError(f"players must be 1..{MAX_PLAYERS}, got {n_players}")
    types = list(types) if types is not None else list(DEFAULT_TYPES[:n_players])
    if len(types) != n_players:
        raise ValueError(f"{len(types)} robot types given for {n_players} players")
    check_composition(types)
    registry = create_registry()
    learned = registry.spec(behavior).learned
    needs = [behavior, "stop"] if behavior == "sprint" else [behavior]
    plans = []
    for i, t in enumerate(types):
        b, warn = behavior, ""
        if learned:
            missing = [str(model_path(x, t, models_dir)) for x in needs if not model_path(x, t, models_dir).is_file()]
            if missing:
                b, warn = fallback, f"type {t} has no model ({', '.join(missing)}): player {i + 1} runs {fallback!r}"
                log.warning(warn)
        plans.append(PlayerPlan(i + 1, t, b, FORMATION[i], warn))
    return plans


def player_command(plan: PlayerPlan, args: argparse.Namespace) -> list[str]:
    """The ``agent run`` command line of one player's child process."""
    cmd = [sys.executable, "-m", "agent.cli", "run", "--host", args.host, "--port", str(args.port),
           "--team", args.team, "--unum", str(plan.unum), "--robot-type", str(plan.robot_type),
           "--behavior", plan.behavior, "--formation", *map(str, plan.formation),
           "--seconds", str(args.seconds), "--log-level", args.log_level]
    cmd.append("--sync" if args.sync else "--realtime")
    if args.models_dir is not None:
        cmd += ["--models-dir", str(args.models_dir)]
    return cmd


def add_team_options(p: argparse.ArgumentParser) -> None:
    """Add the ``agent team`` options to ``p``."""
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=port, default=3100)
    p.add_argument("--team", default="Sprinters")
    p.add_argument("--players", type=int, default=MAX_PLAYERS)
    p.add_argument("--types", type=robot_types, default=None, help="robot type per player, comma separated (e.g. 0,1,1,2,...)")
    p.add_argument("--behavior", default="sprint")
    p.add_argument("--seconds", type=seconds_or_zero, default=0.0, help="run length per player (0: until GameOver)")
    p.add_argument("--sync", action="store_true", help="players use sync mode (default real-time)")
    p.add_argument("--models-dir", type=Path, default=None)
    p.add_argument("--detach", action="store_true", help="start in the background and exit")
    p.add_argument("--pid-file", type=Path, default=Path("team.pids"))
    p.add_argument("--log-level", default="WARNING")
    p.add_argument("--dry-run", action="store_true", help="print the plan only")


def run_team(args: argparse.Namespace) -> int:
    """Launch the players; returns 0 when all of them (or, detached, their launch) succeeded."""
    try:
        plans = plan_team(args.players, args.types, behavior=args.behavior, models_dir=args.models_dir)
    except ValueError as e:
        print(f"agent team: {e}", file=sys.stderr)
        return 2
    for pl in plans:
        print(f"player {pl.unum}: type {pl.robot_type}, {pl.behavior}, beam {pl.formation}"
              + (f"  (warning: {pl.warning})" if pl.warning else ""))
    if args.dry_run:
        return 0
    procs = []
    for pl in plans:
        procs.append(subprocess.Popen(player_command(pl, args), start_new_session=args.detach,
                                      stdin=subprocess.DEVNULL))
        time.sleep(0.2)  # the server assigns teams in connection order
    if args.detach:
        args.pid_file.write_text("".join(f"{p.pid}\n" for p in procs))
        print(f"started {len(procs)} players, PIDs in {args.pid_file}")
        return 0
    rcs = [p.wait() for p in procs]
    bad = [(pl.unum, rc) for pl, rc in zip(plans, rcs) if rc != 0]
    for unum, rc in bad:
        print(f"player {unum} exited with {rc}", file=sys.stderr)
    return 1 if bad else 0


def main(argv: Sequence[str] | None = None) -> int:
    """``agent team``: start the players; returns the exit status."""
    p = argparse.ArgumentParser(prog="agent team")
    add_team_options(p)
    args = p.parse_args(argv)
    logging.basicConfig(level=getattr(logging, args.log_level.upper(), logging.WARNING))
    return run_team(args)


if __name__ == "__main__":
    raise SystemExit(main())
