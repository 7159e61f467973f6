"""Number and name atoms: the exact text formats of the SimSpark protocol."""

from __future__ import annotations

import math


def fixed2(x: float) -> str:
    """A float as the server prints it: 2 decimals, ``-0.00`` kept, ``nan``/``-nan``/``inf``."""
    s = f"{x:.2f}"
    if s[-1] == "n" and math.copysign(1.0, x) < 0.0:  # Python drops the sign of nan; glibc does not
        return "-nan"
    return s


def num(x: float) -> str:
    """A finite float for a command: up to 4 decimals, trailing zeros trimmed (``-14``, ``0.4``)."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"non-finite number {x!r} in a command")
    s = f"{x:.4f}".rstrip("0").rstrip(".")
    return "0" if s == "-0" else s


def is_atom(text: str) -> bool:
    """True for a non-empty token without whitespace or parentheses."""
    return "(" not in text and ")" not in text and text.split() == [text]
