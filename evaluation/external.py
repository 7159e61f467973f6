"""The paper's protocols on a SimSpark server over TCP (``--host/--port/--monitor-port``).

The agent is the real runtime (``agent.runtime``: world model, scheduler, learned
behaviours, head keep-alive so the robot never freezes). Every episode is reset with
trainer commands on the monitor port (``_drive_episode``, shared by both protocols)::

    (agent (unum 1) (team Left) (move X 0 0.4 -90))   (playMode PlayOn)   (ball (pos 14.5 0 0.042))

the move repeated every cycle until the scheduler's start-pose keyframe has the body joints
in the sprint start pose (the server cannot set joints: after a fall the robot would be
placed with its fallen joints); then it drops, settles, and the scheduler starts the
learned sprint on a vision cycle, as in a match.

Sprint: episodes end at the finish line, a fall or the time limit (measured).

Stop (Fig. 5): the scheduler's own hand-over is used: ``sprint`` hands over to ``stop``
on the first vision cycle with ``time_left_s <= Plan.stop_time_s``; ``TimedHandover``
feeds it the time left so that this happens ``extent_s`` after the sprint began (the
first ``extent_s / 0.06`` policy steps are the sprint's, as in ``StopEnv``). The stop
behaviour's own end test (which in a match hands over to ``stand``) is switched off; like
the embedded sweep, the stop phase ends at the env's success test (``StopConfig``: body
joints within ``stable_joint_err_deg`` of the stop pose and every gyro component
<= ``stable_gyro_dps``, on ``stable_for_s / 0.06`` consecutive vision cycles; the server's
joint and gyro perceptors), a fall, or ``StopConfig.time_limit_s`` after the hand-over.
The episode's samples start at the sprint's first cycle; ``handover`` is the hand-over's.

The MEASUREMENT (never the policy) reads the server's ``mypos``/``myorien`` (sent on
vision cycles when the server runs with vision cheats): ``mypos`` is the head centre, so
the torso centre is ``mypos - RotZ(heading - 90) @ head_offset_in_torso`` with heading =
``myorien - hj1`` (the upright approximation; the robot's tilt is not in the cheats). The
fall rule's up-vector z comes from the agent's own IMU-based orientation estimate (the
server sends no torso tilt). Without ``mypos`` the agent's own position estimate is used
and the result says ``position_source: "agent_world_model"`` with a warning.
"""

from __future__ import annotations

import logging
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np

from agent.handover_gate import HandoverGate, resolve_gate
from evaluation import metrics as M
from evaluation import summary as S
from evaluation.embedded import MAGMA_BALL_M, PAPER_FINISH_X_M, PAPER_START_X_M, Episode
from evaluation.policy import load_batch_policy

log = logging.getLogger(__name__)

#: Cycles at the start of an episode during which the trainer repeats the move (at least) ...
MOVE_CYCLES = 5
#: ... and until every body joint is this close to the sprint start pose (the server cannot set
#: joints: after a fall the robot would be placed with its fallen joints), at most this many cycles.
HOLD_TOL_DEG = 2.0
HOLD_MAX_CYCLES = 150
UNUM, TEAM = 1, "Left"
#: Vision (and policy) period of the server, s.
VISION_PERIOD_S = 0.06
#: Longest the scheduler may take to prepare the start pose before the sprint starts, s.
PREPARE_MAX_S = 5.0
NO_MYPOS_WARNING = ("the server sent no mypos/myorien{where}: positions are the agent's own estimates "
                    "(position_source agent_world_model); start the server with vision cheats for ground truth")


class EpisodeOver(Exception):
    """Raised from the per-cycle hook to end an episode early (finish or fall)."""


class Sample(NamedTuple):
    """One received message, as the measurement needs it (``mypos``/``myorien`` None off vision or without cheats)."""

    time_s: float
    mypos_m: tuple | None
    myorien_deg: float | None
    hj1_deg: float
    contact: tuple[bool, ...]
    est_xyz_m: np.ndarray  # the agent's own torso estimate (fallback only)
    up_z: float  # the agent's IMU-based up-vector z (the server sends no tilt)
    est_yaw_deg: float
    vision: bool
    joint_deg: np.ndarray  # server joint perceptors, robot joint order
    gyro_dps: np.ndarray


@dataclass
class MessageRecorder:
    """Wraps an ``AgentConnection``; parses every received message for the measurement."""

    conn: Any
    robot: Any
    loop: Any = None
    samples: list[Sample] = field(default_factory=list)

    @property
    def sync(self) -> bool:
        return self.conn.sync

    def send(self, text: str) -> None:
        self.conn.send(text)

    def receive(self, timeout_s: float | None = None) -> str:
        text = self.conn.receive(timeout_s)
        self._record(text)
        return text

    def drain(self) -> list[str]:
        texts = self.conn.drain()
        for t in texts:
            self._record(t)
        return texts

    def receive_latest(self, timeout_s: float | None = None) -> list[str]:
        texts = self.conn.receive_latest(timeout_s)
        for t in texts:
            self._record(t)
        return texts

    def _record(self, text: str) -> None:
        from agent.protocol import ProtocolError, parse_perception

        try:
            p = parse_perception(text)
        except ProtocolError:
            return
        v = p.vision
        contact = tuple(s in p.forces for s in self.robot.force_sensors)
        s = self.loop.state if self.loop is not None else None
        est = np.array([*s.pos_xy_m[0], s.z_m[0]]) if s is not None else np.full(3, np.nan)
        up_z = float(s.torso_rot[0, 2, 2]) if s is not None else 1.0
        est_yaw = float(s.heading_deg[0]) if s is not None else np.nan
        joints = np.array([p.joints_deg.get(n, np.nan) for n in self.robot.joint_names], float)
        gyro = np.asarray(p.gyro_dps if p.gyro_dps is not None else (np.nan,) * 3, float)
        self.samples.append(Sample(p.time_s, None if v is None else v.mypos_m, None if v is None else v.myorien_deg,
                                   float(p.joints_deg.get("hj1", 0.0)), contact, est, up_z, est_yaw, v is not None,
                                   joints, gyro))


def torso_from_mypos(mypos_m: np.ndarray, heading_deg: np.ndarray, head_offset_m: np.ndarray) -> np.ndarray:
    """Torso centres (T, 3) from head centres (T, 3), torso headings (T,) deg and the head offset in the torso frame."""
    a = np.radians(np.asarray(heading_deg, float) - 90.0)
    c, s = np.cos(a), np.sin(a)
    ox, oy, oz = head_offset_m
    off = np.stack([c * ox - s * oy, s * ox + c * oy, np.full_like(a, oz)], axis=1)
    return np.asarray(mypos_m, float) - off


def _has_cheats(r: Sample) -> bool:
    return r.mypos_m is not None and r.myorien_deg is not None


@dataclass
class Trajectory:
    """The measured samples of one episode: absolute times, torso centre, heading, up z, feet."""

    t_s: np.ndarray
    xyz_m: np.ndarray
    yaw_deg: np.ndarray
    up_z: np.ndarray
    contact: np.ndarray
    source: str  # "server_mypos" | "agent_world_model" | "none"


def measure(samples: list[Sample], robot: Any, skip_before_s: float = -math.inf) -> Trajectory:
    """Torso trajectory from the samples at or after ``skip_before_s``: ``mypos``/``myorien`` where the
    server sent them (vision cycles), else every cycle's agent estimate."""
    rows = [r for r in samples if r.time_s >= skip_before_s - 1e-9]
    cheat = [r for r in rows if _has_cheats(r)]
    if cheat:
        yaw = np.array([M.wrap_deg(r.myorien_deg - r.hj1_deg) for r in cheat], float)
        head = np.array([r.mypos_m for r in cheat], float)
        xyz = torso_from_mypos(head, yaw, np.asarray(robot.body_pos_in_torso_m("head"), float))
        rows, source = cheat, "server_mypos"
    elif rows:
        xyz = np.array([r.est_xyz_m for r in rows], float)
        yaw = np.array([r.est_yaw_deg for r in rows], float)
        source = "agent_world_model"
    else:
        return Trajectory(np.zeros(0), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 0), bool), "none")
    return Trajectory(np.array([r.time_s for r in rows]), xyz, yaw, np.array([r.up_z for r in rows]),
                      np.array([r.contact for r in rows], bool), source)


def _latest_torso(rec: MessageRecorder, robot: Any, cheats: bool) -> tuple[np.ndarray, float] | None:
    """(torso xyz, up z) of the newest sample the measurement uses (a vision sample with cheats), or None."""
    if not rec.samples:
        return None
    r = rec.samples[-1]
    if cheats:
        if not _has_cheats(r):
            return None
        xyz = torso_from_mypos(np.array([r.mypos_m], float), np.array([M.wrap_deg(r.myorien_deg - r.hj1_deg)]),
                               np.asarray(robot.body_pos_in_torso_m("head"), float))[0]
        return xyz, r.up_z
    return r.est_xyz_m, r.up_z


def _episode_from_samples(samples: list[Sample], robot: Any, skip_before_s: float) -> tuple[Episode | None, str]:
    """Measurement trajectory of one sprint episode (from the first sample after the moves), cut at its first fall."""
    tr = measure(samples, robot, skip_before_s)
    if tr.t_s.size == 0:
        return None, tr.source
    fall = M.first_fall_index(tr.xyz_m[:, 2], tr.up_z)
    end = fall if fall >= 0 else tr.t_s.size - 1
    sl = slice(0, end + 1)
    return Episode(tr.t_s[sl] - tr.t_s[0], tr.xyz_m[sl], tr.up_z[sl], tr.yaw_deg[sl], tr.contact[sl], fall >= 0,
                   "fall" if fall >= 0 else "end"), tr.source


def _models_dir(tmp: Path, **models: str) -> Path:
    """A folder with the models under the runtime's names (``<behavior>_type<T>.onnx``)."""
    for behavior, path in models.items():
        meta = load_batch_policy(path, behavior).metadata
        shutil.copyfile(path, tmp / f"{behavior}_type{meta.robot_type}.onnx")
    return tmp


@dataclass
class EpisodeRun:
    """What ``_drive_episode`` hands to the per-cycle check: the recorder and when the moves ended."""

    rec: MessageRecorder
    t_move_s: float | None = None
    cheats: bool | None = None  # whether the server sends mypos/myorien (known at the first vision cycle)
    unposed: bool = False  # the moves ended before the joints reached the start pose (logged)

    def latest_torso(self, robot: Any) -> tuple[np.ndarray, float] | None:
        """(torso xyz, up z) of the newest sample the measurement uses, or None (cheats, not a vision cycle)."""
        return _latest_torso(self.rec, robot, bool(self.cheats))


def _drive_episode(conn: Any, trainer: Any, robot: Any, loop: Any, start_x_m: float, seconds: float,
                   first_message: str | None, ball: bool, check: Callable[[EpisodeRun], bool],
                   driver: Any = None) -> EpisodeRun:
    """One episode: reset through the trainer, then ``loop`` runs until ``check`` says so or ``seconds`` have passed.

    Reset: PlayOn (and the ball for magma runs) and the robot placed upright at (``start_x_m``, 0)
    facing +x (velocities zeroed), repeated every cycle for ``MOVE_CYCLES`` cycles and until the
    scheduler's start-pose keyframe has brought the body joints within ``HOLD_TOL_DEG`` of the
    sprint start pose; then it drops, settles, and the scheduler starts the sprint. ``check`` is
    called every cycle after the moves; ``driver`` (default ``loop``) is what ``agent.runtime.run`` steps.
    """
    from agent.runtime import run
    from behaviors.keyframe import SPRINT_START_POSE, pose_vector

    ep = EpisodeRun(MessageRecorder(conn, robot, loop))
    rec = ep.rec
    body = np.array([robot.joint_names.index(j) for j in robot.body_joint_names])
    start_pose_deg = pose_vector(robot, SPRINT_START_POSE)[body]

    def posed() -> bool:
        return bool(rec.samples) and float(np.max(np.abs(rec.samples[-1].joint_deg[body] - start_pose_deg))) <= HOLD_TOL_DEG

    def hook(cycle: int) -> None:
        if ep.t_move_s is None:
            if cycle < MOVE_CYCLES or (cycle < HOLD_MAX_CYCLES and not posed()):
                trainer.place_agent(UNUM, TEAM, start_x_m, 0.0, 0.0)
                if cycle == 0:
                    trainer.play_mode("PlayOn")
                    if ball:
                        trainer.move_ball(*MAGMA_BALL_M)
                return
            ep.t_move_s = rec.samples[-1].time_s + 0.02 if rec.samples else 0.0  # the first free cycle
            if not posed():
                ep.unposed = True
                log.warning("episode starts unposed: the joints did not reach the sprint start pose within %.1f s "
                            "of trainer moves (tolerance %.1f deg)", HOLD_MAX_CYCLES * 0.02, HOLD_TOL_DEG)
        if ep.cheats is None and rec.samples and rec.samples[-1].vision:
            ep.cheats = _has_cheats(rec.samples[-1])
        if check(ep):
            raise EpisodeOver

    hold_s = HOLD_MAX_CYCLES * 0.02
    try:
        run(rec, driver or loop, seconds=seconds + hold_s + 0.1, first_message=first_message, behavior="sprint",
            before_reply=hook)
    except EpisodeOver:
        conn.send("")  # the reply of the cycle the hook cut short (keeps sync mode in step)
    return ep


def run_external_episode(conn: Any, trainer: Any, robot: Any, init: Any, models_dir: Path, start_x_m: float,
                         seconds: float, finish_x_m: float, first_message: str | None, ball: bool) -> tuple[Episode | None, str]:
    """One sprint episode on the server; ends at ``finish_x_m`` (measured), a fall or ``seconds``."""
    from agent.runtime import build_loop

    loop = build_loop(robot, init, behavior="sprint", models_dir=models_dir)

    def check(ep: EpisodeRun) -> bool:
        last = ep.rec.samples[-1] if ep.rec.samples else None
        if last is None or last.time_s - ep.t_move_s >= seconds - 1e-9:
            return True
        now = ep.latest_torso(robot)
        if now is not None and last.time_s > ep.t_move_s + 0.1:
            return bool(now[0][0] >= finish_x_m or M.is_fallen(now[0][2], now[1]))
        return False

    # never the scheduler's hand-over to stop (it would fire when the run's time is nearly spent)
    driver = TimedHandover(loop, math.inf)
    ep = _drive_episode(conn, trainer, robot, loop, start_x_m, seconds, first_message, ball, check, driver)
    return _episode_from_samples(ep.rec.samples, robot, ep.t_move_s if ep.t_move_s is not None else 0.0)


def evaluate_sprint_external(model: str, host: str, port: int, monitor_port: int, episodes: int = 2,
                             magma_episodes: int | None = None, max_time_s: float = 20.0, progress: bool = True) -> dict[str, Any]:
    """Sprint protocols on a server, one episode after the other (slow: real server time)."""
    from tqdm import tqdm

    meta = load_batch_policy(model, "sprint").metadata
    magma_n = episodes if magma_episodes is None else magma_episodes
    paper, magma, sources, trace = [], [], set(), None
    lines = S.start_lines_m()
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp, _Session(host, port, monitor_port, meta.robot_type) as ses:
        mdir = _models_dir(Path(tmp), sprint=model)
        plan = [("paper", PAPER_START_X_M, max_time_s, PAPER_FINISH_X_M)] * episodes
        plan += [("magma", M.MAGMA_BEAM_X_M, M.MAGMA_WAIT_S + M.MAGMA_RUN_S + 0.3, M.MAGMA_FINISH_X_M)] * magma_n
        for kind, x0, secs, fin in tqdm(plan, unit="episode", disable=not progress):
            ep, src = run_external_episode(ses.conn, ses.trainer, ses.robot, ses.init, mdir, x0, secs, fin,
                                           ses.take_first_message(), kind == "magma")
            sources.add(src)
            if ep is None:
                continue
            if kind == "paper":
                ep.end_reason = "finish" if ep.xyz_m[-1, 0] > fin else ep.end_reason
                paper.append(S.paper_episode_metrics(ep, lines))
                trace = trace or S.episode_trace(ep)
            else:
                magma.append(S.magma_episode_metrics(ep))
    result = S.sprint_summary(paper, magma, lines)
    result.update({"model": model, "robot_type": meta.robot_type, "simulator": f"server {host}:{port}",
                   "trace": trace, "wall_time_s": round(time.time() - t0, 1), **_source_keys(sources)})
    return result


class _Session:
    """The agent connection (initialised as unum 1 of the left team) and the trainer connection of one evaluation."""

    def __init__(self, host: str, port: int, monitor_port: int, robot_type: int) -> None:
        self.args = (host, port, monitor_port, robot_type)

    def __enter__(self) -> "_Session":
        from agent.connection import AgentConnection, TrainerConnection
        from agent.runtime import init_player

        host, port, monitor_port, robot_type = self.args
        self.conn = AgentConnection(host, port, sync=True, retries=5)
        try:
            self.trainer = TrainerConnection(host, monitor_port, retries=5)
        except BaseException:
            self.conn.close()
            raise
        try:
            self.robot, self.init = init_player(self.conn, robot_type, UNUM, "AgentEval")
        except BaseException:
            self.close()
            raise
        self._first: str | None = self.init.first_message
        return self

    def take_first_message(self) -> str | None:
        """The init's first perception for the first episode, None afterwards."""
        first, self._first = self._first, None
        return first

    def close(self) -> None:
        self.trainer.close()
        self.conn.close()

    def __exit__(self, *exc: object) -> None:
        self.close()


def _source_keys(sources: set[str]) -> dict[str, Any]:
    """``position_source`` etc. of a result; warns when some episode had no ``mypos``."""
    src = "server_mypos" if sources == {"server_mypos"} else ",".join(sorted(sources))
    if src != "server_mypos":
        log.warning(NO_MYPOS_WARNING.format(where=" on some episodes" if "server_mypos" in sources else ""))
    return {"position_source": src, "up_z_source": "agent_world_model",
            "sample_period_s": VISION_PERIOD_S if src == "server_mypos" else 0.02}


# --------------------------------------------------------------------------- stop sweep
class TimedHandover:
    """A ``ControlLoop`` whose scheduler hands ``sprint`` over to ``stop`` ``extent_s`` after the sprint began.

    It passes the scheduler the run's time left such that the scheduler's own time rule
    (``time_left_s <= Plan.stop_time_s``, then the next vision cycle) fires at that moment;
    everything else is the wrapped loop's (attribute access is forwarded).
    """

    def __init__(self, loop: Any, extent_s: float) -> None:
        self.loop = loop
        self.extent_s = float(extent_s)
        self.sprint_start_s: float | None = None
        self.handover_s: float | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.loop, name)

    def step(self, messages: list[str], time_left_s: float | None = None) -> str:
        from agent.connection import message_time_s

        t = message_time_s(messages[-1]) if messages else None
        ran_s = 0.0 if self.sprint_start_s is None or t is None else t - self.sprint_start_s
        left_s = self.loop.scheduler.plan.stop_time_s + self.extent_s - ran_s - 1e-6
        reply = self.loop.step(messages, time_left_s=left_s)
        current = self.loop.scheduler.current
        if current == "sprint" and self.sprint_start_s is None:
            self.sprint_start_s = self.loop.time_s
        if current == "stop" and self.handover_s is None:
            self.handover_s = self.loop.time_s
        return reply


def _stop_loop(robot: Any, init: Any, models_dir: Path, extent_s: float,
               gate: HandoverGate | None = None) -> TimedHandover:
    """The runtime's sprint -> stop loop, handing over after ``extent_s`` through ``gate`` (resolved
    by the caller, ``agent.handover_gate.resolve_gate``; None: at once); the stop behaviour never
    ends itself."""
    from agent.runtime import build_loop

    lean, acc, wait = (math.inf, None, None) if gate is None else (gate.lean_deg, gate.acc_y_mps2, gate.max_steps)
    loop = build_loop(robot, init, behavior="sprint", models_dir=models_dir, stop_gate_lean_deg=lean,
                      stop_gate_acc_y_mps2=acc, stop_gate_max_steps=wait)
    stop = loop.scheduler.behavior("stop")
    if stop.name != "stop":
        raise ValueError(f"the stop model did not load: {'; '.join(loop.scheduler.warnings)}")
    stop.timeout_cycles = math.inf  # the evaluation ends the stop phase, as the embedded sweep does
    stop.tolerance_deg = -math.inf
    return TimedHandover(loop, extent_s)


def run_external_stop_episode(conn: Any, trainer: Any, robot: Any, init: Any, models_dir: Path, extent_s: float,
                              first_message: str | None, cfg: Any = None,
                              gate: HandoverGate | None = None) -> tuple[Episode | None, str]:
    """One stop episode: sprint from (-14, 0) for ``extent_s``, then (through ``gate``, as ``_stop_loop``)
    stop until the success test, a fall or the time limit (``cfg``: ``training.config.StopConfig``)."""
    from training.config import StopConfig
    from training.envs import stop_pose_stable, stop_target_body_deg

    cfg = cfg or StopConfig()
    driver = _stop_loop(robot, init, models_dir, extent_s, gate)
    body = np.array([robot.joint_names.index(j) for j in robot.body_joint_names])
    pose_deg = stop_target_body_deg(robot.robot_type)
    needed = int(round(cfg.stable_for_s / VISION_PERIOD_S))
    state = {"stable": 0, "success": False}

    def check(ep: EpisodeRun) -> bool:
        last = ep.rec.samples[-1] if ep.rec.samples else None
        if last is None or last.time_s <= ep.t_move_s + 0.1:
            return False
        now = ep.latest_torso(robot)
        if now is not None and driver.sprint_start_s is not None and M.is_fallen(now[0][2], now[1]):
            return True
        h = driver.handover_s
        if h is None:
            return driver.sprint_start_s is None and last.time_s - ep.t_move_s > PREPARE_MAX_S
        if last.vision and last.time_s > h + 1e-9:
            stable = bool(stop_pose_stable(last.joint_deg[body], pose_deg, last.gyro_dps, cfg))
            state["stable"] = state["stable"] + 1 if stable else 0
            if state["stable"] >= needed:
                state["success"] = True
                return True
        return last.time_s - h >= cfg.time_limit_s - 1e-9

    secs = PREPARE_MAX_S + extent_s + cfg.time_limit_s + 0.5
    ep = _drive_episode(conn, trainer, robot, driver.loop, PAPER_START_X_M, secs, first_message, False, check, driver)
    if driver.sprint_start_s is None:
        log.warning("extent %.2f s: the sprint never started (start pose not settled in %.0f s)", extent_s, PREPARE_MAX_S)
        return None, "none"
    tr = measure(ep.rec.samples, robot, driver.sprint_start_s)
    if tr.t_s.size == 0:
        return None, tr.source
    fall = M.first_fall_index(tr.xyz_m[:, 2], tr.up_z)
    end = fall if fall >= 0 else tr.t_s.size - 1
    h_s = driver.handover_s if driver.handover_s is not None else math.inf
    handover = min(int(np.searchsorted(tr.t_s, h_s - 1e-6)), end)
    sl = slice(0, end + 1)
    reason = "fall" if fall >= 0 else ("success" if state["success"] else "time")
    return Episode(tr.t_s[sl] - tr.t_s[0], tr.xyz_m[sl], tr.up_z[sl], tr.yaw_deg[sl], tr.contact[sl], fall >= 0, reason,
                   handover=handover, success=bool(state["success"]) and fall < 0), tr.source


def evaluate_stop_external(sprint_model: str, stop_model: str, host: str, port: int, monitor_port: int,
                           extents_s: list[float], episodes_per_extent: int = 100, progress: bool = True,
                           gate_lean_deg: float | None = None, gate_max_steps: int | None = None,
                           gate_acc_y_mps2: float | None = None, model_gate: bool = True) -> dict[str, Any]:
    """The Fig. 5 sweep on a server, one episode after the other: same keys as ``evaluation.evaluate.evaluate_stop``.
    The runtime's scheduler hands over through the gate (``gate_*`` as there: explicit, else the stop
    model's unless ``model_gate`` is False); each robot waits for it in its own run, so one run an episode."""
    from tqdm import tqdm

    load_batch_policy(sprint_model, "sprint")
    meta = load_batch_policy(stop_model, "stop").metadata
    gate = resolve_gate(gate_lean_deg, gate_acc_y_mps2, gate_max_steps, meta if model_gate else None)
    per: dict[float, list[dict[str, Any]]] = {float(e): [] for e in extents_s}
    sources: set[str] = set()
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp, _Session(host, port, monitor_port, meta.robot_type) as ses:
        mdir = _models_dir(Path(tmp), sprint=sprint_model, stop=stop_model)
        plan = [float(e) for e in extents_s for _ in range(episodes_per_extent)]
        for extent in tqdm(plan, unit="episode", disable=not progress):
            ep, src = run_external_stop_episode(ses.conn, ses.trainer, ses.robot, ses.init, mdir, extent,
                                                ses.take_first_message(), gate=gate)
            sources.add(src)
            if ep is not None:
                per[extent].append(S.stop_episode_metrics(ep))
    result = S.stop_summary([S.stop_extent_summary(e, per[float(e)]) for e in extents_s])
    result.update({"sprint_model": str(sprint_model), "stop_model": str(stop_model), "robot_type": meta.robot_type,
                   "simulator": f"server {host}:{port}", "wall_time_s": round(time.time() - t0, 1),
                   **_source_keys(sources)})
    if gate is not None:
        result["gate"] = gate.record()
    return result
