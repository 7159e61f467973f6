"""Which behaviour runs this cycle, following the game (FC Portugal-style scheduling).

- BeforeKickOff / Goal_*: beam once to the formation position, then hold the prepare pose.
- After a fall (any mode): get up from the front or the back, then prepare again.
- PlayOn (and the other running modes): prepare (the chosen behaviour's start pose, held
  until the robot has settled in it: ``behaviors.keyframe.SprintStartPose``), then run
  it; a learned behaviour is started on a vision cycle (``_can_start``). ``sprint`` hands over to ``stop`` near the target (or when the run's time is
  nearly spent, or once the target is behind), then the robot stands.
- GameOver: stand still.

The head layer runs every cycle over the body behaviour; it guarantees that some joint
speed is non-zero every cycle (the real server freezes a robot whose speeds are all 0).
A learned behaviour whose model is missing or mismatched falls back to ``fallback`` with
one warning.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from agent.policy.metadata import ModelError
from agent.handover_gate import HandoverGate, resolve_gate
from agent.worldmodel.rotation import lean_from_up_deg
from behaviors.base import Behavior, BehaviorContext, BuildOptions, MotorCommand
from behaviors.beam import BEAM_MODES
from behaviors.fall import BACK, FRONT, FallDetector
from behaviors.head import KEEPALIVE_RAD_S
from behaviors.registry import BehaviorRegistry

log = logging.getLogger(__name__)

#: Start pose a main behaviour is prepared with (others start as they are).
PREPARE = {"sprint": "sprint_pose"}


@dataclass
class Plan:
    """What the user asked for: the PlayOn behaviour and where to go."""

    behavior: str = "sprint"
    target_m: tuple[float, float] | None = None  # team frame
    stop_distance_m: float = 0.8  # sprint hands over to stop this far from the target
    stop_time_s: float = 2.5  # ... or when this little of the run is left
    # gated hand-over: once a stop is due, sprint on until the world model's forward lean is at
    # most this (deg), for at most ``stop_gate_max_steps`` policy steps; None = the gate the stop
    # model's metadata records (``handover_gate_*``), if any, else hand over at once; inf = no gate
    stop_gate_lean_deg: float | None = None
    stop_gate_max_steps: int | None = None  # None: the stop model's, else MAX_WAIT_STEPS
    # ... and (if set) until the accelerometer's forward (torso y) value is at most this (m/s^2)
    stop_gate_acc_y_mps2: float | None = None
    fallback: str = "stand"


class Scheduler:
    """Picks and steps the behaviour of each cycle; ``current`` names the body behaviour."""

    def __init__(self, registry: BehaviorRegistry, options: BuildOptions, plan: Plan) -> None:
        self.registry = registry
        self.options = options
        self.plan = plan
        self.robot = options.robot
        self.fall = FallDetector()
        self.head = registry.create("head", options)
        self._cache: dict[str, Behavior] = {}
        self.warnings: list[str] = []
        self.current: str | None = None
        self._stage = "prepare"  # prepare -> main -> (stop) -> done
        self._beamed_mode: str | None = None
        self._ka_sign = 1.0
        self._gate_waited = 0  # vision cycles (policy steps) the due stop has waited for the lean gate
        self.history: list[tuple[int, str]] = []  # (cycle, behaviour) at each switch

    # --- behaviours ---------------------------------------------------------
    def behavior(self, name: str) -> Behavior:
        """The instance of ``name`` (built once); a learned one without usable model falls back."""
        if name not in self._cache:
            try:
                self._cache[name] = self.registry.create(name, self.options)
            except ModelError as e:
                msg = f"behaviour {name!r} unavailable ({e}); using {self.plan.fallback!r} instead"
                log.warning(msg)
                self.warnings.append(msg)
                self._cache[name] = self.registry.create(self.plan.fallback, self.options)
        return self._cache[name]

    def available(self, name: str) -> bool:
        """Whether ``name`` runs itself (not a fallback)."""
        return self.behavior(name).name == name

    def _switch(self, name: str, ctx: BehaviorContext) -> Behavior:
        b = self.behavior(name)
        if self.current != name:
            b.reset()
            self.current = name
            self.history.append((ctx.cycle, name))
            log.info("cycle %d (%s): behaviour %s", ctx.cycle, ctx.play_mode, name)
        return b

    # --- decisions ------------------------------------------------------------
    def _prepare_name(self) -> str:
        """What to hold before the game starts: the main behaviour's start pose, else stand."""
        return PREPARE.get(self.plan.behavior, "stand")

    def _can_start(self, name: str, ctx: BehaviorContext) -> bool:
        """A learned behaviour starts on a vision cycle, as in training: the env's episodes
        start on a vision perception and every policy step ends on one, so the policy's
        first two observations are 3 cycles apart. Started on another cycle, it would act
        at once and again at the next vision, 1-2 cycles later (counter 1 too early)."""
        return ctx.vision or not getattr(self.behavior(name), "acts_on_vision", False)

    def _handover_gate(self) -> HandoverGate | None:
        """The plan's gate if it sets a lean, else the one the stop model's metadata records."""
        meta = getattr(getattr(self.behavior("stop"), "policy", None), "metadata", None)
        return resolve_gate(self.plan.stop_gate_lean_deg, self.plan.stop_gate_acc_y_mps2, self.plan.stop_gate_max_steps, meta)

    def stop_gate(self) -> tuple[float | None, float | None]:
        """(lean deg, forward specific force m/s^2) of the hand-over gate; (None, None): no gate."""
        gate = self._handover_gate()
        return (None, None) if gate is None else (gate.lean_deg, gate.acc_y_mps2)

    def _gate_open(self, ctx: BehaviorContext) -> bool:
        """The gate of a due stop (checked on the vision cycles it may start on): open when leaning
        forward at most ``stop_gate_lean_deg`` (with the forward specific force at most
        ``stop_gate_acc_y_mps2``, if set) or after ``stop_gate_max_steps`` of waiting."""
        gate = self._handover_gate()
        if gate is None or self._gate_waited >= gate.max_steps or bool(gate.is_open(lean_from_up_deg(ctx.up_vector()), ctx.acc_mps2[1])):
            self._gate_waited = 0  # the next hand-over (after a fall, a new kick-off) waits afresh
            return True
        if ctx.vision:  # one policy step more
            self._gate_waited += 1
        return False

    def _should_stop(self, ctx: BehaviorContext) -> bool:
        if ctx.time_left_s is not None and ctx.time_left_s <= self.plan.stop_time_s:
            return True
        d = ctx.distance_to_target_m()
        if d is None:
            return False
        if d <= self.plan.stop_distance_m:
            return True
        if ctx.heading_deg is not None and ctx.position_m is not None and ctx.target_m is not None:
            dx, dy = ctx.target_m[0] - ctx.position_m[0], ctx.target_m[1] - ctx.position_m[1]
            h = math.radians(ctx.heading_deg)
            return dx * math.cos(h) + dy * math.sin(h) < 0 and d < 3.0  # passed it
        return False

    def _choose(self, ctx: BehaviorContext) -> str:
        mode = ctx.play_mode
        state = self.fall.update(ctx)
        if self.current in ("getup_front", "getup_back") and not self.behavior(self.current).is_finished(ctx):
            return self.current
        if state in (FRONT, BACK) and mode != "GameOver":
            self._stage = "prepare"
            self._gate_waited = 0
            name = "getup_front" if state == FRONT else "getup_back"
            if self.current == name:  # it finished (or timed out) and the robot is still down: try again
                self.behavior(name).reset()
                self.history.append((ctx.cycle, name))
            return name
        if mode == "GameOver":
            return "stand"
        if mode in BEAM_MODES:
            if self._beamed_mode != mode:
                self._beamed_mode = mode
                self._stage = "prepare"
                self._gate_waited = 0
                return "beam"
            return self._prepare_name()
        self._beamed_mode = None
        return self._play(ctx)

    def _play(self, ctx: BehaviorContext) -> str:
        main = self.plan.behavior
        if self._stage == "prepare":
            prep = PREPARE.get(main)
            if prep is None or (self.current == prep and self.behavior(prep).is_finished(ctx) and self._can_start(main, ctx)):
                self._stage = "main"
            else:
                return prep
        if self._stage == "main":
            if main == "sprint" and self._should_stop(ctx) and self._can_start("stop", ctx) and self._gate_open(ctx):
                self._stage = "stop"
            elif self.current == main and self.behavior(main).is_finished(ctx):
                self._stage = "done"
            else:
                return main
        if self._stage == "stop":
            if self.current == "stop" and self.behavior("stop").is_finished(ctx):
                self._stage = "done"
            else:
                return "stop"
        # done: a sprint ends standing; any other behaviour keeps going (a pose holds itself)
        return "stand" if main == "sprint" else main

    # --- one cycle --------------------------------------------------------------
    def step(self, ctx: BehaviorContext) -> MotorCommand:
        """The merged command of this cycle (no NaN; never all zero)."""
        body = self._switch(self._choose(ctx), ctx).step(ctx)
        cmd = self.head.step(ctx).merged_over(body)
        speed = np.nan_to_num(cmd.speed_rad_s, nan=0.0)
        cmd.speed_rad_s = self.keep_alive(speed)
        return cmd

    def keep_alive(self, speed_rad_s: np.ndarray) -> np.ndarray:
        """Give the head yaw +-0.01 rad/s (alternating) when every speed would print as 0."""
        if not np.any(np.abs(speed_rad_s) >= 5e-5):
            speed_rad_s = speed_rad_s.copy()
            speed_rad_s[self.robot.joint_index("hj1")] = self._ka_sign * KEEPALIVE_RAD_S
            self._ka_sign = -self._ka_sign
        return speed_rad_s

    @property
    def finished(self) -> bool:
        return self._stage == "done"
