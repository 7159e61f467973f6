"""The one physics configuration of the embedded simulator.

Every consumer (trace replay, benchmark, TCP server, training) builds its MuJoCo model
from the same :data:`DEFAULT_PHYSICS`; :func:`config_hash` is written into every
generated model (``<custom><text name="physics_config_hash" .../>``) so that results
can be traced back to the exact configuration.

The real server (rcssserver3d 0.7.1, ODE ``dWorldStep``) does one 0.02 s step per cycle
with stiff soft contacts (ERP 0.4 / CFM 1e-4 -> k = 2e5 N/m), mu = infinity plus
force-dependent slip 5e-3 m/s/N, and hinge velocity motors limited to 10 N*m. MuJoCo
needs two substeps for the contacts; the numbers below were tuned against the
recordings in ``shared/traces`` (see ``benchmarks/replay_results.md`` and the log in
``benchmarks/physics_tuning.md``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

from agent.constants import CYCLE_S, GRAVITY_MPS2

#: ``CYCLE_S`` is re-exported from ``agent.constants`` (many simulator and training modules import it from here).
__all__ = ["CYCLE_S", "DEFAULT_PHYSICS", "PhysicsConfig", "config_hash"]


@dataclass(frozen=True)
class PhysicsConfig:
    """All tunable physics numbers. Lengths m, masses kg, forces N, torques N*m."""

    # --- stepping -------------------------------------------------------
    substeps: int = 2  # MuJoCo steps per 0.02 s server cycle
    integrator: str = "Euler"  # no damping left in the model (drag is xfrc_applied): Euler is exact
    solver: str = "Newton"  # PGS | CG | Newton
    iterations: int = 30
    ls_iterations: int = 10
    tolerance: float = 1e-8
    cone: str = "elliptic"  # elliptic cones give contact forces directly in the contact frame
    # friction rows R = R_normal / impratio: 0.25 reproduces the server's FDS slip
    # (5e-3 m/s/N per contact) for a standing robot; 0.5 fits the traces better (log)
    impratio: float = 0.5
    gravity_mps2: float = -GRAVITY_MPS2  # the server's gravity (agent.constants)
    # --- contacts (robot parts and ball against the floor / each other) --
    # (time constant s, damping ratio); MuJoCo clamps the time constant to >= 2 timesteps
    contact_solref: tuple[float, float] = (0.02, 1.0)
    contact_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)  # slide, torsion, roll
    # solreffriction of the robot-floor pairs (None: MuJoCo default = contact_solref)
    friction_solref: tuple[float, float] | None = None
    margin_m: float = 0.0
    # --- joint motors (ODE velocity motor, FMax 10 N*m) -----------------
    # The motor is a joint equality constraint solved together with the contacts:
    # reference q + v*h each substep, solref (-1/(tau*h), -1/tau) with tau = motor_tau_s
    # (tau = h reaches the target speed within one substep, like ODE's motor row).
    # Its force is limited to +-torque_limit_nm by switching the row off and applying
    # the limit torque through qfrc_applied while it saturates.
    motor_tau_s: float = 0.01
    motor_impedance: float = 0.9999
    # MuJoCo's soft row only reaches aref - R*f: shift each reference by the previous
    # substep's R*f/k so that a loaded motor does not creep (ODE's motor CFM is 1e-8)
    motor_compensate: bool = True
    torque_limit_nm: float = 10.0
    # "cycle": a motor may spend torque_limit * 0.02 s of impulse per cycle, front-loaded as
    # needed (ODE reaches the target within its single step); "substep": +-torque_limit in
    # every substep; "carry": +-torque_limit per substep plus what earlier substeps of the
    # cycle left unused (never spent ahead). "cycle" fits the traces best (log).
    motor_budget: str = "cycle"
    joint_armature: float = 0.0
    # joint stops (server: ERP 0.8, CFM 1e-8, bounce 1): None = MuJoCo defaults
    limit_solref: tuple[float, float] | None = None
    limit_solimp: tuple[float, float, float, float, float] | None = (0.99, 0.9999, 0.001, 0.5, 2.0)
    joint_damping: float = 0.0
    # --- drag (-0.01 v, -0.01 w on every body in the real server) -------
    drag_linear: float = 0.01  # N per m/s, per body
    drag_angular: float = 0.01  # N*m per rad/s, per body
    # drag is applied like the server's DragController: force/torque on every body, computed
    # once per cycle (pre-physics pass) from the body's world velocity, held over the substeps
    ball_drag_linear: float = 0.01
    ball_drag_angular: float = 0.00005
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


def engine_version() -> str:
    """The MuJoCo version the physics runs on; results differ between engine versions, so
    evaluations and training runs record it beside :func:`config_hash`."""
    import mujoco

    return str(mujoco.__version__)
