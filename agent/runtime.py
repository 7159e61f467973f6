"""The per-cycle control loop of one agent.

receive -> parse -> world model update -> scheduler/behaviour -> command string -> send.

``ControlLoop.step(messages)`` does one cycle given the messages received since the last
one (normally one; possibly several queued ones: the agent acts on the newest, and a
vision message among the skipped ones is still fed to the world model so it stays in step
with vision). Messages queue in real-time mode while the agent is late, and in sync mode
after the server's sync warm-up (§3.3: it counts a new agent as synced for its first
cycles and so runs ahead of it); acting on the newest puts a sync agent in lock-step. ``run(conn, loop, ...)`` drives it over a connection and returns
a ``RunSummary`` computed from the world model's own estimates (never server cheats).
"""

from __future__ import annotations

import dataclasses
import gc
import logging
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from pathlib import Path

from agent.connection import AgentConnection, CycleClock, InitResult, message_time_s
from agent.perception import Perception, PerceptionBatch
from agent.protocol.errors import ProtocolError
from agent.robot import RobotSpec
from agent.scheduler import Scheduler
from agent.worldmodel import WorldModel, WorldState, ZPredictor, aim_at_point
from agent.scheduler import Plan
from behaviors.base import BehaviorContext, BuildOptions, MotorCommand
from behaviors.registry import BehaviorRegistry, create_registry

log = logging.getLogger(__name__)

#: Positions for the travelled distance are sampled this often (vision noise would
#: inflate a per-cycle path length).
DISTANCE_SAMPLE_S = 0.5


def freeze_startup_heap() -> int:
    """Collect once and move every object alive after start-up (modules, models, the world
    model's constants) into the collector's permanent generation (``gc.freeze``), so the
    cyclic collections that the per-cycle allocations trigger no longer traverse them: a
    full collection then scans only what the control loop itself created. Behaviour is
    unchanged (automatic collection stays on); returns the number of frozen objects."""
    gc.collect()
    gc.freeze()
    frozen = gc.get_freeze_count()
    log.debug("gc: %d start-up objects frozen", frozen)
    return frozen


def _protocol():
    """The codec: ``agent.protocol`` (parser and command builders)."""
    import agent.protocol as p

    return p


def format_commands(effectors: tuple[str, ...], speed_rad_s: np.ndarray, beam: tuple[float, float, float] | None = None,
                    say: str | None = None) -> str:
    """The reply text for one cycle (joint speeds, then beam/say; ``(syn)`` is the connection's job)."""
    p = _protocol()
    text = p.joint_speed_command(effectors, speed_rad_s)
    if beam is not None:
        text += p.beam_command(*beam)
    if say is not None:
        text += p.say_command(say)
    return text


@dataclass
class Odometer:
    """Travelled distance (m) from the world model's position estimate, sampled every 0.5 s.

    A teleport (trainer move, beam, referee clearing) is not travel: the path up to the cycle
    before it is kept and the path restarts at the new position. The open segment since the
    last sample counts too, so a straight run reads its net displacement.
    """

    _closed_m: float = 0.0
    start_time_s: float | None = None
    last_time_s: float = 0.0
    _last_xy: np.ndarray | None = None  # the last sample (m)
    _last_sample_s: float = -1e9
    start_xy: tuple[float, float] | None = None
    end_xy: tuple[float, float] | None = None

    def update(self, time_s: float, xy: np.ndarray | None, teleported: bool) -> None:
        if xy is None:
            return
        if self.start_time_s is None:
            self.start_time_s = time_s
            self.start_xy = (float(xy[0]), float(xy[1]))
        if teleported:
            self._closed_m = self.distance_m  # up to the previous cycle's position
            self._last_xy = None
        if self._last_xy is None:
            self._last_xy, self._last_sample_s = xy.copy(), time_s
        elif time_s - self._last_sample_s >= DISTANCE_SAMPLE_S:
            self._closed_m += math.hypot(*(xy - self._last_xy))
            self._last_xy, self._last_sample_s = xy.copy(), time_s
        self.last_time_s = time_s
        self.end_xy = (float(xy[0]), float(xy[1]))

    @property
    def distance_m(self) -> float:
        """Path length so far, the open segment to the latest position included."""
        if self._last_xy is None or self.end_xy is None:
            return self._closed_m
        return self._closed_m + math.hypot(self.end_xy[0] - self._last_xy[0], self.end_xy[1] - self._last_xy[1])

    @property
    def elapsed_s(self) -> float:
        return 0.0 if self.start_time_s is None else self.last_time_s - self.start_time_s


@dataclass
class RunSummary:
    """What happened, from the agent's own estimates."""

    unum: int
    side: str
    robot_type: int
    behavior: str
    cycles: int = 0
    missed_cycles: int = 0
    malformed_messages: int = 0
    falls: int = 0
    distance_m: float = 0.0
    displacement_m: float = 0.0
    moving_time_s: float = 0.0
    avg_speed_mps: float = 0.0
    start_xy_m: tuple[float, float] | None = None
    end_xy_m: tuple[float, float] | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    end_reason: str = ""
    behaviors_run: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


ObservationFn = Callable[..., np.ndarray]


class ControlLoop:
    """One agent's cycle: messages in, command text out. Holds the world-model state."""

    def __init__(self, robot: RobotSpec, scheduler: Scheduler, *, side: str = "left", unum: int = 1,
                 target_m: tuple[float, float] | None = None, formation_m: tuple[float, float, float] = (-14.0, 0.0, 0.0),
                 observation_builder: Callable[[WorldState, RobotSpec], ObservationFn] | None = None,
                 world_model: WorldModel | None = None) -> None:
        self.robot = robot
        self.scheduler = scheduler
        self.side, self.unum = side, unum
        self.target_m = target_m
        self.formation_m = formation_m
        self.world_model = world_model or WorldModel(robot, team_side=side)
        self.state = self.world_model.initial_state(1)
        self.observation_builder = observation_builder
        self.clock = CycleClock()
        self.odometer = Odometer()
        self.play_mode = "BeforeKickOff"
        self.malformed = 0
        self.cycles = 0
        self.time_s = math.nan
        self._last_command = ""
        self._parse = _protocol().parse_perception
        self._effectors = robot.effector_names

    # --- one cycle -----------------------------------------------------------
    def _parse_or_none(self, text: str) -> Perception | None:
        try:
            return self._parse(text)
        except ProtocolError as e:
            self.malformed += 1
            log.warning("skipping malformed message (%s): %.80r", e, text)
            return None

    def _update(self, p: Perception) -> None:
        if p.game_state is not None:
            self.play_mode = p.game_state.play_mode
        batch = PerceptionBatch.from_perceptions([p], self.robot)
        self.state = self.world_model.update(self.state, batch)
        self.time_s = p.time_s

    def step(self, messages: list[str], time_left_s: float | None = None) -> str:
        """Process the messages received since the last cycle; returns the reply to send."""
        newest = self._parse_or_none(messages[-1]) if messages else None
        if newest is None:  # keep the cycle: repeat the last command
            return self._last_command
        skipped = messages[:-1]
        if skipped and newest.vision is None:  # stay in step with vision
            for text in reversed(skipped):
                if "(See" in text:
                    older = self._parse_or_none(text)
                    if older is not None:
                        self._update(older)
                    break
        self.clock.update(newest.time_s)
        self._update(newest)
        self.cycles += 1
        ctx = self._context(newest.vision is not None, time_left_s)
        cmd = self.scheduler.step(ctx)
        s = self.state
        if self.scheduler.current in ("sprint", "stop"):
            self.odometer.update(self.time_s, s.pos_xy_m[0] if s.pos_valid[0] else None, bool(s.teleported[0]))
        self._last_command = self._format(cmd)
        return self._last_command

    def _format(self, cmd: MotorCommand) -> str:
        return format_commands(self._effectors, cmd.speed_rad_s, cmd.beam, cmd.say)

    def _context(self, vision: bool, time_left_s: float | None) -> BehaviorContext:
        s = self.state
        if self.target_m is not None and s.pos_valid[0]:  # the stop keeps the aim of its hand-over
            s = aim_at_point(s, np.asarray(self.target_m), hold=self.scheduler.current == "stop")
            self.state = s
        obs_fn = self._observation_fn()
        return BehaviorContext(
            robot=self.robot, cycle=self.clock.cycle, time_s=self.time_s, play_mode=self.play_mode,
            joint_deg=s.joint_deg[0], acc_mps2=s.acc_mps2[0], gyro_dps=s.gyro_dps[0], vision=vision,
            side=self.side, unum=self.unum,
            position_m=s.pos_xy_m[0].copy() if s.pos_valid[0] else None,
            heading_deg=float(s.heading_deg[0]) if s.heading_valid[0] else None,
            torso_z_m=float(s.z_m[0]), target_m=self.target_m, formation_m=self.formation_m,
            up_torso=s.torso_rot[0, 2, :].copy(), time_left_s=time_left_s, observation=obs_fn,
        )

    def _observation_fn(self) -> ObservationFn | None:
        if self.observation_builder is None:
            return None
        return self.observation_builder(self.state, self.robot)

    # --- report ------------------------------------------------------------------
    def summary(self, behavior: str, **extra: object) -> RunSummary:
        o = self.odometer
        disp = 0.0 if o.start_xy is None or o.end_xy is None else math.hypot(o.end_xy[0] - o.start_xy[0], o.end_xy[1] - o.start_xy[1])
        out = RunSummary(
            unum=self.unum, side=self.side, robot_type=self.robot.robot_type, behavior=behavior,
            cycles=self.cycles, missed_cycles=self.clock.missed, malformed_messages=self.malformed,
            falls=self.scheduler.fall.falls, distance_m=round(o.distance_m, 3), displacement_m=round(disp, 3),
            moving_time_s=round(o.elapsed_s, 3), avg_speed_mps=round(disp / o.elapsed_s, 3) if o.elapsed_s > 0 else 0.0,
            start_xy_m=o.start_xy, end_xy_m=o.end_xy,
            behaviors_run=[name for _, name in self.scheduler.history], warnings=list(self.scheduler.warnings),
        )
        for k, v in extra.items():
            setattr(out, k, v)
        return out


def init_player(conn: AgentConnection, robot_type: int, unum: int, team: str,
                timeout_s: float = 10.0) -> tuple[RobotSpec, InitResult]:
    """§3.4 on ``conn``: scene for the type, init with unum/team; the robot and the confirmation."""
    from agent.robot import get_robot

    robot = get_robot(robot_type)
    p = _protocol()
    return robot, conn.init(p.scene_command(robot), p.init_command(unum, team), timeout_s=timeout_s)


def build_loop(robot: RobotSpec, init: InitResult, *, behavior: str, target_m: tuple[float, float] | None = None,
               formation_m: tuple[float, float, float] = (-14.0, 0.0, 0.0), models_dir: Path | None = None,
               registry: BehaviorRegistry | None = None, stop_gate_lean_deg: float | None = None,
               stop_gate_acc_y_mps2: float | None = None, stop_gate_max_steps: int | None = None) -> ControlLoop:
    """A control loop running ``behavior`` (validated against the discovered behaviours);
    ``stop_gate_lean_deg``/``stop_gate_acc_y_mps2``/``stop_gate_max_steps``: the sprint's hand-over
    to stop waits for this forward lean and forward specific force, this many policy steps at most (``Plan``)."""
    registry = registry or create_registry()
    registry.spec(behavior)  # UnknownBehavior early, with the list of names
    options = BuildOptions(robot=robot, models_dir=models_dir)
    scheduler = Scheduler(registry, options, Plan(behavior=behavior, target_m=target_m, stop_gate_lean_deg=stop_gate_lean_deg,
                                                     stop_gate_acc_y_mps2=stop_gate_acc_y_mps2,
                                                     stop_gate_max_steps=stop_gate_max_steps))
    main = scheduler.behavior(behavior)  # load the model now: a missing one is reported before the run
    others = [scheduler.behavior("stop")] if behavior == "sprint" else []
    world_model = WorldModel(robot, z_predictor=select_z_predictor(main, others), team_side=init.side)
    return ControlLoop(robot, scheduler, side=init.side, unum=init.unum, target_m=target_m, formation_m=formation_m,
                       observation_builder=default_observation_builder(), world_model=world_model)


def select_z_predictor(main: object, others: list[object] = ()) -> ZPredictor | None:
    """The torso-height predictor of the main learned behaviour (its policy metadata's
    ``zpredictor``), None (leg kinematics, logged once) when it names none or is not learned.
    A different predictor of a secondary behaviour (``stop`` after ``sprint``) is warned about:
    the world model has one predictor."""
    zp = getattr(main, "z_predictor", None)
    policy = getattr(main, "policy", None)
    if policy is not None and zp is None:
        log.info("%s names no z-predictor: torso height from leg kinematics", policy.path)
    for other in others:
        o_policy = getattr(other, "policy", None)
        if o_policy is None or policy is None:
            continue
        if o_policy.metadata.zpredictor.strip() != policy.metadata.zpredictor.strip():
            log.warning("%s was trained with z-predictor %r, the world model uses %r (of %s)", o_policy.path,
                        o_policy.metadata.zpredictor, policy.metadata.zpredictor, policy.path)
    return zp


def default_observation_builder() -> Callable[[WorldState, RobotSpec], ObservationFn] | None:
    """The policy observation from ``agent.observation`` (None until that module exists)."""
    try:
        from agent import observation  # noqa: F401
    except ImportError:
        log.info("agent.observation not available: learned behaviours cannot run")
        return None
    return _observation_adapter


def _observation_adapter(state: WorldState, robot: RobotSpec) -> ObservationFn:
    from agent import observation

    def build(counter: int = 0, orientation_bias_deg: float = 0.0) -> np.ndarray:
        s = dataclasses.replace(state, counter=np.full(state.size, counter, np.int32))
        return observation.build_observation(s, robot, orientation_bias_deg=orientation_bias_deg)[0]

    return build


def run(conn: AgentConnection, loop: ControlLoop, *, seconds: float | None, first_message: str | None = None,
        linger_s: float = 1.0, behavior: str = "", before_reply: Callable[[int], None] | None = None) -> RunSummary:
    """Drive ``loop`` over ``conn`` for ``seconds`` of simulation time (None: until the game is over).

    Ends early ``linger_s`` after the scheduler finished its plan or after GameOver.
    Raises ``ConnectionLost`` when the server goes away."""
    wall0 = time.monotonic()
    t_start: float | None = None
    done_since: float | None = None
    pending = [first_message, *conn.drain()] if first_message else []
    reason = "time"
    freeze_startup_heap()  # the loop is built and the model loaded: keep gc pauses short
    while True:
        messages = pending or conn.receive_latest()  # both modes: act on the newest (module docstring)
        pending = []
        t = message_time_s(messages[-1])
        if t is not None and t_start is None:
            t_start = t
        elapsed = 0.0 if t is None or t_start is None else t - t_start
        left = None if seconds is None else seconds - elapsed
        reply = loop.step(messages, time_left_s=left)
        if before_reply is not None:
            before_reply(loop.cycles - 1)
        conn.send(reply)
        if left is not None and left <= 0:
            break
        if loop.scheduler.finished or loop.play_mode == "GameOver":
            done_since = loop.time_s if done_since is None else done_since
            if loop.time_s - done_since >= linger_s:
                reason = "game over" if loop.play_mode == "GameOver" else "plan finished"
                break
    sim = 0.0 if t_start is None or math.isnan(loop.time_s) else loop.time_s - t_start
    return loop.summary(behavior, sim_time_s=round(sim, 2), wall_time_s=round(time.monotonic() - wall0, 3), end_reason=reason)
