"""Argument types shared by the console scripts (``agent``, ``agent-sim``, ``agent-eval``):
a bad value is a usage error naming the flag's rule, not a traceback or a failed connect."""

from __future__ import annotations

import argparse


def _int_in(text: str, lo: int, hi: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a {what}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"{value} is not a {what} ({lo}-{hi})")
    return value


def port(text: str) -> int:
    """A TCP port, 0-65535 (0: where a server may pick a free one)."""
    return _int_in(text, 0, 65535, "TCP port")


def unum(text: str) -> int:
    """A uniform number, 1-11, or 0 for the server to pick."""
    return _int_in(text, 0, 11, "uniform number")
