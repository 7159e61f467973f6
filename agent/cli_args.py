"""Argument types shared by the console scripts (``agent``, ``agent-sim``, ``agent-eval``,
``agent-train``, ``agent-export``): a bad value is a usage error naming the flag's rule,
not a traceback, a failed connect or a run that silently does nothing."""

from __future__ import annotations

import argparse
import math

from agent.robot import ROBOT_TYPES


def _int_in(text: str, lo: int, hi: int | None, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a {what}") from None
    if value < lo or (hi is not None and value > hi):
        rule = f"{lo}-{hi}" if hi is not None else f">= {lo}"
        raise argparse.ArgumentTypeError(f"{value} is not a {what} ({rule})")
    return value


def port(text: str) -> int:
    """A TCP port, 0-65535 (0: where a server may pick a free one)."""
    return _int_in(text, 0, 65535, "TCP port")


def unum(text: str) -> int:
    """A uniform number, 1-11, or 0 for the server to pick."""
    return _int_in(text, 0, 11, "uniform number")


def robot_type(text: str) -> int:
    """A heterogeneous NAO type (``agent.robot.ROBOT_TYPES``: 0-4)."""
    return _int_in(text, min(ROBOT_TYPES), max(ROBOT_TYPES), "NAO robot type")


def robot_types(text: str) -> list[int]:
    """Comma-separated NAO types, one per player (e.g. ``0,1,1,2``)."""
    return [robot_type(t.strip()) for t in text.split(",")]


def positive_int(text: str) -> int:
    """A count of at least 1 (robots, environments, episodes, steps)."""
    return _int_in(text, 1, None, "positive integer")


def count(text: str) -> int:
    """A count of at least 0 (workers: 0 = in this process)."""
    return _int_in(text, 0, None, "non-negative integer")


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (seconds, minutes, a standard deviation)."""
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value:g} is not a positive number (> 0)")
    return value


def seconds_or_zero(text: str) -> float:
    """A run length in seconds, >= 0 (0: no limit, e.g. until GameOver)."""
    value = _finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value:g} is not a duration in seconds (>= 0; 0 = no limit)")
    return value
