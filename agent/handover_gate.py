"""The sprint -> stop hand-over gate: one rule for the runtime's scheduler and the evaluation.

Once a stop is due, the sprint goes on until the world model's forward lean is at most
``lean_deg`` (and, if set, the accelerometer's forward (torso y) value at most
``acc_y_mps2``), for at most ``max_steps`` policy steps. A stop model may record the gate
measured with it (``PolicyMetadata.handover_gate_*``); an explicit lean overrides it, an
infinite one switches the gate off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: policy steps (60 ms) a due stop waits at most for the gate
MAX_WAIT_STEPS = 4


@dataclass(frozen=True)
class HandoverGate:
    """Forward lean limit (deg), optional forward specific force limit (m/s^2), longest wait (policy steps)."""

    lean_deg: float
    acc_y_mps2: float | None = None
    max_steps: int = MAX_WAIT_STEPS

    def is_open(self, lean_deg: np.ndarray | float, acc_y_mps2: np.ndarray | float | None) -> np.ndarray:
        """Elementwise: may the stop take over at this forward lean (deg) and forward specific force
        (m/s^2; not read when the gate has no such term)?"""
        ok = np.asarray(lean_deg, float) <= self.lean_deg
        if self.acc_y_mps2 is not None:
            ok = ok & (np.asarray(acc_y_mps2, float) <= self.acc_y_mps2)
        return ok

    def record(self) -> dict[str, Any]:
        """The gate as a result's ``gate`` entry."""
        return {"lean_deg": float(self.lean_deg), "max_steps": int(self.max_steps),
                "acc_y_mps2": None if self.acc_y_mps2 is None else float(self.acc_y_mps2)}


def resolve_gate(lean_deg: float | None, acc_y_mps2: float | None, max_steps: int | None = None,
                 metadata: Any = None) -> HandoverGate | None:
    """The gate in force: an explicit ``lean_deg`` (with ``acc_y_mps2``; inf = none), else the one
    the stop model's ``metadata`` records (``handover_gate_lean_deg``/``_acc_y_mps2``), else None.
    The wait: an explicit ``max_steps``, else the model's ``handover_gate_max_steps``, else
    ``MAX_WAIT_STEPS``. A negative explicit ``max_steps`` is refused (ValueError)."""
    if max_steps is not None and max_steps < 0:
        raise ValueError(f"gate_max_steps must be >= 0, got {max_steps}")
    if lean_deg is None:
        lean_deg = getattr(metadata, "handover_gate_lean_deg", None)
        acc_y_mps2 = getattr(metadata, "handover_gate_acc_y_mps2", None)
    if lean_deg is None or not math.isfinite(lean_deg):
        return None
    if max_steps is None:
        max_steps = getattr(metadata, "handover_gate_max_steps", None)
    return HandoverGate(float(lean_deg), acc_y_mps2, MAX_WAIT_STEPS if max_steps is None else int(max_steps))
