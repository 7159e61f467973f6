"""The one physics configuration of the embedded simulator.

Every consumer (trace replay, benchmark, TCP server, training) builds its MuJoCo model
from the same :data:`DEFAULT_PHYSICS`; :func:`config_hash` is written into every
generated model (``<custom><text name="physics_config_hash" .../>``) so that results
can be traced back to the exact configuration.

The real server (rcssserver3d 0.7.1, ODE ``dWorldStep``) does one 0.02 s step per cycle
with stiff soft contacts (ERP 0.4 / CFM 1e-4 -> k = 2e5 N/m), mu = infinity plus
force-dependent slip 5e-3 m/s/N, and hinge velocity motors limited to 10 N*m. MuJoCo
needs a few substeps for stiff contacts; the numbers below were tuned against the
recordings in ``shared/traces`` (see ``benchmarks/replay_results.md``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

#: Server cycle length, s (fixed by the protocol).
CYCLE_S = 0.02


@dataclass(frozen=True)
class PhysicsConfig:
    """All tunable physics numbers. Lengths m, masses kg, forces N, torques N*m."""

    # --- stepping -------------------------------------------------------
    substeps: int = 4  # MuJoCo steps per 0.02 s server cycle
    integrator: str = "implicitfast"  # Euler | implicit | implicitfast | RK4
    solver: str = "Newton"  # PGS | CG | Newton
    iterations: int = 30
    ls_iterations: int = 10
    tolerance: float = 1e-8
    cone: str = "elliptic"  # elliptic cones give contact forces directly in the contact frame
    impratio: float = 1.0
    gravity_mps2: float = -9.81
    # --- contacts (robot parts and ball against the floor / each other) --
    contact_solref: tuple[float, float] = (0.01, 1.0)  # (time constant s, damping ratio)
    contact_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)  # slide, torsion, roll
    margin_m: float = 0.0
    # --- joint motors (ODE velocity motor, FMax 10 N*m) -----------------
    # The motor is a joint equality constraint solved together with the contacts:
    # reference q + v*h each substep, solref (-1/(tau*h), -1/tau) with tau = motor_tau_s
    # (tau = h reaches the target speed within one substep, like ODE's motor row).
    # Its force is limited to +-torque_limit_nm by switching the row off and applying
    # the limit torque through a <motor> actuator while it saturates.
    motor_tau_s: float = 0.005
    motor_impedance: float = 0.9999
    torque_limit_nm: float = 10.0
    joint_armature: float = 0.0
    joint_damping: float = 0.0
    # --- drag (-0.01 v, -0.01 w on every body in the real server) -------
    drag_linear: float = 0.01  # N per m/s, per body
    drag_angular: float = 0.01  # N*m per rad/s, per body (approximated as joint damping)
    # --- ODE auto-disable emulation ----------------------------------------
    autodisable: bool = True
    autodisable_linear_mps: float = 0.01
    autodisable_angular_rad_s: float = 0.01
    autodisable_steps: int = 10

    @property
    def timestep_s(self) -> float:
        """MuJoCo timestep = one cycle divided by ``substeps``."""
        return CYCLE_S / self.substeps


DEFAULT_PHYSICS = PhysicsConfig()


def config_hash(cfg: PhysicsConfig) -> str:
    """Short stable hash (12 hex digits) of every field of ``cfg``."""
    text = json.dumps(asdict(cfg), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]
