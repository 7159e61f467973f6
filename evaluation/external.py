"""The sprint protocols on a SimSpark server over TCP (``--host/--port/--monitor-port``).

The agent is the real runtime (``agent.runtime``: world model, scheduler, learned
behaviour, head keep-alive so the robot never freezes). Episodes are reset with trainer
commands on the monitor port::

    (agent (unum 1) (team Left) (move X 0 0.4 -90))   (playMode PlayOn)   (ball (pos 14.5 0 0.042))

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
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaluation import metrics as M
from evaluation import summary as S
from evaluation.embedded import MAGMA_BALL_M, PAPER_FINISH_X_M, PAPER_START_X_M, Episode
from evaluation.policy import load_batch_policy

log = logging.getLogger(__name__)

#: Cycles at the start of an episode during which the trainer repeats the move.
MOVE_CYCLES = 5
UNUM, TEAM = 1, "Left"


class EpisodeOver(Exception):
    """Raised from the per-cycle hook to end an episode early (finish or fall)."""


@dataclass
class MessageRecorder:
    """Wraps an ``AgentConnection``; parses every received message for the measurement."""

    conn: Any
    robot: Any
    loop: Any = None
    samples: list[tuple[float, tuple | None, float | None, float, tuple[bool, ...], np.ndarray, float, float]] = field(default_factory=list)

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
        hj1 = float(p.joints_deg.get("hj1", 0.0))
        contact = tuple(s in p.forces for s in self.robot.force_sensors)
        s = self.loop.state if self.loop is not None else None
        est = np.array([*s.pos_xy_m[0], s.z_m[0]]) if s is not None else np.full(3, np.nan)
        up_z = float(s.torso_rot[0, 2, 2]) if s is not None else 1.0
        est_yaw = float(s.heading_deg[0]) if s is not None else np.nan
        self.samples.append((p.time_s, None if v is None else v.mypos_m, None if v is None else v.myorien_deg, hj1,
                             contact, est, up_z, est_yaw))


def torso_from_mypos(mypos_m: np.ndarray, heading_deg: np.ndarray, head_offset_m: np.ndarray) -> np.ndarray:
    """Torso centres (T, 3) from head centres (T, 3), torso headings (T,) deg and the head offset in the torso frame."""
    a = np.radians(np.asarray(heading_deg, float) - 90.0)
    c, s = np.cos(a), np.sin(a)
    ox, oy, oz = head_offset_m
    off = np.stack([c * ox - s * oy, s * ox + c * oy, np.full_like(a, oz)], axis=1)
    return np.asarray(mypos_m, float) - off


def _episode_from_samples(samples: list, robot: Any, skip_before_s: float) -> tuple[Episode | None, str]:
    """Measurement trajectory of one episode (from the first sample after the moves)."""
    rows = [r for r in samples if r[0] >= skip_before_s]
    cheat = [r for r in rows if r[1] is not None and r[2] is not None]
    if cheat:
        t = np.array([r[0] for r in cheat])
        head = np.array([r[1] for r in cheat], float)
        yaw = np.array([M.wrap_deg(r[2] - r[3]) for r in cheat], float)
        xyz = torso_from_mypos(head, yaw, np.asarray(robot.body_pos_in_torso_m("head"), float))
        up = np.array([r[6] for r in cheat])
        contact = np.array([r[4] for r in cheat], bool)
        source = "server_mypos"
    elif rows:
        t = np.array([r[0] for r in rows])
        xyz = np.array([r[5] for r in rows], float)
        yaw = np.array([r[7] for r in rows], float)
        up = np.array([r[6] for r in rows])
        contact = np.array([r[4] for r in rows], bool)
        source = "agent_world_model"
    else:
        return None, "none"
    t = t - t[0]
    fall = M.first_fall_index(xyz[:, 2], up)
    end = fall if fall >= 0 else t.size - 1
    sl = slice(0, end + 1)
    return Episode(t[sl], xyz[sl], up[sl], yaw[sl], contact[sl], fall >= 0, "fall" if fall >= 0 else "end"), source


def _models_dir(tmp: Path, **models: str) -> Path:
    """A folder with the models under the runtime's names (``<behavior>_type<T>.onnx``)."""
    for behavior, path in models.items():
        meta = load_batch_policy(path, behavior).metadata
        shutil.copyfile(path, tmp / f"{behavior}_type{meta.robot_type}.onnx")
    return tmp


def run_external_episode(conn: Any, trainer: Any, robot: Any, init: Any, models_dir: Path, start_x_m: float,
                         seconds: float, finish_x_m: float, first_message: str | None, ball: bool) -> tuple[Episode | None, str]:
    """One sprint episode on the server; ends at ``finish_x_m`` (measured), a fall or ``seconds``."""
    from agent.runtime import build_loop, run

    loop = build_loop(robot, init, behavior="sprint", models_dir=models_dir)
    rec = MessageRecorder(conn, robot, loop)
    t_move: list[float] = []

    def hook(cycle: int) -> None:
        if cycle < MOVE_CYCLES:
            trainer.place_agent(UNUM, TEAM, start_x_m, 0.0, 0.0)
            if cycle == 0:
                trainer.play_mode("PlayOn")
                if ball:
                    trainer.move_ball(*MAGMA_BALL_M)
            return
        if not t_move:
            t_move.append(rec.samples[-1][0] + 0.02 if rec.samples else 0.0)
        last = rec.samples[-1] if rec.samples else None
        if last is not None and last[1] is not None and last[0] > t_move[0] + 0.1:
            x = last[1][0]
            if x >= finish_x_m or last[1][2] < M.FALL_TORSO_Z_M:
                raise EpisodeOver

    try:
        run(rec, loop, seconds=seconds + MOVE_CYCLES * 0.02 + 0.1, first_message=first_message, behavior="sprint",
            before_reply=hook)
    except EpisodeOver:
        conn.send("")  # the reply of the cycle the hook cut short (keeps sync mode in step)
    return _episode_from_samples(rec.samples, robot, t_move[0] if t_move else 0.0)


def evaluate_sprint_external(model: str, host: str, port: int, monitor_port: int, episodes: int = 2,
                             magma_episodes: int | None = None, max_time_s: float = 20.0, progress: bool = True) -> dict[str, Any]:
    """Sprint protocols on a server, one episode after the other (slow: real server time)."""
    from tqdm import tqdm

    from agent.connection import AgentConnection, TrainerConnection
    from agent.runtime import init_player

    meta = load_batch_policy(model, "sprint").metadata
    magma_n = episodes if magma_episodes is None else magma_episodes
    paper, magma, sources, trace = [], [], set(), None
    lines = S.start_lines_m()
    with tempfile.TemporaryDirectory() as tmp:
        mdir = _models_dir(Path(tmp), sprint=model)
        conn = AgentConnection(host, port, sync=True, retries=5)
        trainer = TrainerConnection(host, monitor_port, retries=5)
        try:
            robot, init = init_player(conn, meta.robot_type, UNUM, "AgentEval")
            first: str | None = init.first_message
            plan = [("paper", PAPER_START_X_M, max_time_s, PAPER_FINISH_X_M)] * episodes
            plan += [("magma", M.MAGMA_BEAM_X_M, M.MAGMA_WAIT_S + M.MAGMA_RUN_S + 0.3, M.MAGMA_FINISH_X_M)] * magma_n
            for kind, x0, secs, fin in tqdm(plan, unit="episode", disable=not progress):
                ep, src = run_external_episode(conn, trainer, robot, init, mdir, x0, secs, fin, first, kind == "magma")
                first = None
                sources.add(src)
                if ep is None:
                    continue
                if kind == "paper":
                    ep.end_reason = "finish" if ep.xyz_m[-1, 0] > fin else ep.end_reason
                    paper.append(S.paper_episode_metrics(ep, lines))
                    trace = trace or S.episode_trace(ep)
                else:
                    magma.append(S.magma_episode_metrics(ep))
        finally:
            trainer.close()
            conn.close()
    result = S.sprint_summary(paper, magma, lines)
    src = "server_mypos" if sources == {"server_mypos"} else ",".join(sorted(sources))
    if src != "server_mypos":
        log.warning("the server sent no mypos/myorien on some episodes: positions are the agent's own estimates "
                    "(start the server with vision cheats for ground truth)")
    result.update({"model": model, "robot_type": meta.robot_type, "simulator": f"server {host}:{port}",
                   "position_source": src, "up_z_source": "agent_world_model", "sample_period_s": 0.06, "trace": trace})
    return result


def evaluate_stop_external(*args: Any, **kwargs: Any) -> dict[str, Any]:
    """Not implemented: the stop sweep needs a timed sprint -> stop hand-over in the runtime's scheduler."""
    raise ValueError("agent-eval stop on an external server is not implemented yet (embedded simulator only)")
