"""Numpy rounding that equals the protocol's text round trip, ``float(f"{x:.{d}f}")``.

``np.round(x, d)`` computes ``rint(x * 10**d) / 10**d``; the product's own rounding can
create or break a tie, so in rare cases it picks the other neighbour than Python's
correctly rounded decimal formatting. ``round_like_text`` uses ``np.round`` and redoes
only those near-tie elements through the text format, so the batched simulator loop and
the text protocol yield bit-identical values.
"""

from __future__ import annotations

import numpy as np

#: |frac(x * 10**d) - 0.5| below this (relative) is redone through the text format.
_TIE_TOLERANCE = 1e-9


def round_like_text(x: np.ndarray, decimals: int) -> np.ndarray:
    """``float(f"{v:.{decimals}f}")`` for every element of ``x`` (a new float64 array; non-finite kept)."""
    x = np.asarray(x, np.float64)
    out = np.round(x, decimals)
    scaled = x * (10.0 ** decimals)
    frac = np.abs(scaled - np.floor(scaled) - 0.5)
    near = frac <= _TIE_TOLERANCE * np.maximum(1.0, np.abs(scaled))
    if near.any():
        fmt = f"{{:.{decimals}f}}"
        idx = np.nonzero(near)
        out[idx] = [float(fmt.format(v)) for v in x[idx]]
    return out
