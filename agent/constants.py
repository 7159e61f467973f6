"""Facts of the protocol and of the physical world shared by the agent, the behaviours,
the simulator and training: one definition each, imported everywhere else.

This module lives on the agent side (the match runtime depends only on ``agent/`` and
``behaviors/``); ``simulator`` and ``training`` import from here, never the reverse.
"""

from __future__ import annotations

import math

#: One server cycle, s: physics step, perception and reply period (reference §3.2).
CYCLE_S = 0.02
#: Magnitude of the server's gravity, m/s^2: an accelerometer at rest reads (0, 0, +9.81).
GRAVITY_MPS2 = 9.81
#: Radians per degree (multiply degrees by it).
DEG = math.pi / 180.0

__all__ = ["CYCLE_S", "DEG", "GRAVITY_MPS2"]
