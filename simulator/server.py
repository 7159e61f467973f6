"""The SimSpark-compatible TCP server: sockets, the cycle loop, sync and real-time pacing.

One cycle (0.02 s of simulated time) follows the real server (§3.2):

1. StartCycle  read every complete frame of every agent and monitor and apply it now
               (joint speeds at once; scene/init/beam kept for the pre-physics pass). In
               sync mode repeat until every agent sent ``(syn)`` (select timeout 1 s per
               attempt; agents count as synced for their first cycles). An agent that
               stays silent for ``sync_timeout_s`` is logged and not waited for again
               until it answers. Then arm the training placements requested so far.
2. SenseAgent  send each agent the message generated at the end of the previous cycle.
3. Physics     pre-physics (scene/init/beam), one World step, referee update.
4. EndCycle    generate every agent's next message (vision every 3rd cycle per agent).

So the message an agent gets in cycle n describes the state after step n-1 and its
reply first acts in step n+1: the real one-step action delay.

The game rules, the World and the message text live in :mod:`simulator.game`; this
module only moves bytes and keeps time. ``start_server`` runs the loop in a thread,
``SimServer.serve_forever`` in the caller's.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from agent.constants import CYCLE_S
from agent.protocol import encode_frame
from agent.protocol.framing import MAX_CLIENT_FRAME_BYTES
from simulator.session import AgentSession, Connection, MonitorSession, SessionClosed

if TYPE_CHECKING:
    from simulator.game import Game

log = logging.getLogger(__name__)

#: select timeout of one sync attempt (NetControl::BlockOnReadMessages).
SYNC_ATTEMPT_S = 1.0
#: Frames over this from a client are rejected, as the real server does.
MAX_FRAME_BYTES = MAX_CLIENT_FRAME_BYTES


@dataclass
class ServerConfig:
    """Everything ``agent-sim serve`` can set."""

    host: str = "127.0.0.1"
    agent_port: int = 3100
    monitor_port: int = 3200
    sync: bool = True
    real_time: bool = False
    vision_cheats: bool = False
    seed: int = 0
    play_mode: str = "BeforeKickOff"
    sync_timeout_s: float = SYNC_ATTEMPT_S
    cycle_s: float = CYCLE_S
    max_frame_bytes: int = MAX_FRAME_BYTES
    monitor_interval_cycles: int = 2  # 0.04 s


class SimServer:
    """Agent and monitor ports plus the cycle loop around a :class:`simulator.game.Game`."""

    def __init__(self, config: ServerConfig) -> None:
        self.config = config
        self._sel: selectors.BaseSelector | None = None
        self._agent_listener: socket.socket | None = None
        self._monitor_listener: socket.socket | None = None
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._stop = threading.Event()
        self._agents: dict[int, AgentSession] = {}  # by agent id, connection order
        self._monitors: dict[int, MonitorSession] = {}
        self._next_id = 1
        self._stalled: set[int] = set()  # sync agents not waited for until they answer
        self.cycle = 0
        self._game = None  # created in bind(): needs the World (heavy import)

    # --- setup ----------------------------------------------------------------
    def bind(self) -> None:
        """Open both listening sockets (port 0 = any free port) and build the world."""
        from simulator.game import Game

        cfg = self.config
        self._game = Game(seed=cfg.seed, vision_cheats=cfg.vision_cheats, play_mode=cfg.play_mode,
                          cycle_s=cfg.cycle_s)
        self._sel = selectors.DefaultSelector()
        self._agent_listener = self._listen(cfg.host, cfg.agent_port)
        self._monitor_listener = self._listen(cfg.host, cfg.monitor_port)
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._sel.register(self._agent_listener, selectors.EVENT_READ, "agent-listener")
        self._sel.register(self._monitor_listener, selectors.EVENT_READ, "monitor-listener")
        self._sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        log.info("listening on %s: agents %d, monitor %d (%s%s)", cfg.host, self.agent_port, self.monitor_port,
                 "sync" if cfg.sync else "no sync", ", real time" if cfg.real_time else "")

    @staticmethod
    def _listen(host: str, port: int) -> socket.socket:
        s = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
            s.listen(64)
        except OSError:
            s.close()
            raise
        s.setblocking(False)
        return s

    @property
    def agent_port(self) -> int:
        assert self._agent_listener is not None, "bind() first"
        return int(self._agent_listener.getsockname()[1])

    @property
    def monitor_port(self) -> int:
        assert self._monitor_listener is not None, "bind() first"
        return int(self._monitor_listener.getsockname()[1])

    @property
    def game(self) -> Game | None:
        """The game (rules, World, messages); None until ``bind()``."""
        return self._game

    # --- control --------------------------------------------------------------
    def request_stop(self) -> None:
        """Ask the loop to end after the current step (thread- and signal-safe)."""
        self._stop.set()
        if self._wake_w is not None:
            try:
                self._wake_w.send(b"x")
            except OSError:
                pass

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def serve_forever(self) -> None:
        """Run cycles until ``request_stop`` or a trainer ``(killsim)``; then close everything."""
        if self._sel is None:
            self.bind()
        cfg = self.config
        next_t = time.monotonic()
        try:
            while not self._stop.is_set():
                self.run_cycle()
                if self._game.quit_requested:
                    log.info("killsim: stopping")
                    break
                if cfg.real_time or (cfg.sync and self._nobody_to_wait_for()):
                    # 50 Hz pacing; a sync server without live agents idles at 50 Hz too
                    next_t += cfg.cycle_s
                    now = time.monotonic()
                    if now > next_t + cfg.cycle_s:  # behind: drop the backlog (adjust speed)
                        log.debug("behind real time by %.3f s: dropping backlog", now - next_t)
                        next_t = now
                    self._wait_until(next_t)
                else:
                    next_t = time.monotonic()
        except Exception:
            log.exception("server loop failed")
            raise
        finally:
            self.close()

    def close(self) -> None:
        """Close every socket (idempotent)."""
        for sess in list(self._agents.values()) + list(self._monitors.values()):
            sess.close()
        self._agents.clear()
        self._monitors.clear()
        for s in (self._agent_listener, self._monitor_listener, self._wake_r, self._wake_w):
            if s is not None:
                try:
                    s.close()
                except OSError:  # pragma: no cover
                    pass
        if self._sel is not None:
            try:
                self._sel.close()
            except (OSError, ValueError):  # pragma: no cover
                pass
        self._sel = None

    # --- one cycle ------------------------------------------------------------
    def run_cycle(self) -> None:
        """One server cycle (StartCycle, SenseAgent, physics, EndCycle)."""
        game = self._game
        self._poll(0.0)
        self._process_inputs()
        if self.config.sync:
            self._wait_for_syn()
        game.arm_training_placements()  # not before: see Game.arm_training_placements
        # SenseAgent
        for sess in list(self._agents.values()):
            msg = sess.state.message
            if msg is not None:
                sess.state.message = None
                self._guard(sess, sess.queue, msg)
        self._flush_all()
        # physics: pre-physics requests, one step, referee
        states = [s.state for s in self._agents.values()]
        game.pre_physics(states)
        game.step()
        for agent_id in game.take_kicked_agents():
            sess = self._agents.get(agent_id)
            if sess is not None:
                self._drop(sess, "killed by the trainer")
        # EndCycle
        states = [s.state for s in self._agents.values()]
        for st, framed in game.end_cycle(states):
            st.message = framed
        for st in states:
            st.synced = False
        if self._monitors and self.cycle % self.config.monitor_interval_cycles == 0:
            scene, full = game.monitor_scene(), game.take_monitor_full_state_request()
            for mon in list(self._monitors.values()):
                self._guard(mon, self._send_monitor, mon, mon.stream.update, scene, full)
        self.cycle += 1

    def _nobody_to_wait_for(self) -> bool:
        """No agent, or every agent stalled (sync mode would otherwise spin freely)."""
        return all(a in self._stalled for a in self._agents)

    def _wait_for_syn(self) -> None:
        cfg = self.config
        started = time.monotonic()
        while not self._stop.is_set():
            late = [s for s in self._agents.values()
                    if not s.state.counts_as_synced and s.state.agent_id not in self._stalled]
            if not late:
                return
            waited = time.monotonic() - started
            if waited >= cfg.sync_timeout_s:
                for s in late:
                    log.warning("%s sent no (syn) within %.1f s: stepping without it (not waiting for it "
                                "again until it answers)", s.label, cfg.sync_timeout_s)
                    self._stalled.add(s.state.agent_id)
                return
            self._poll(min(SYNC_ATTEMPT_S, cfg.sync_timeout_s - waited))
            self._process_inputs()

    def _wait_until(self, t: float) -> None:
        """Sleep until monotonic time ``t``, buffering socket input meanwhile."""
        while not self._stop.is_set():
            remaining = t - time.monotonic()
            if remaining <= 0:
                return
            self._poll(remaining)

    # --- sockets --------------------------------------------------------------
    def _poll(self, timeout_s: float) -> None:
        """One select: accept, read into inboxes, flush writable peers."""
        if self._sel is None:
            return
        for key, events in self._sel.select(timeout=max(0.0, timeout_s)):
            what = key.data
            if what == "agent-listener":
                self._accept(agent=True)
            elif what == "monitor-listener":
                self._accept(agent=False)
            elif what == "wake":
                try:
                    self._wake_r.recv(4096)
                except OSError:
                    pass
            else:
                sess: Connection = what
                if sess.closed:
                    continue
                if events & selectors.EVENT_READ:
                    self._guard(sess, sess.read_available)
                if not sess.closed and events & selectors.EVENT_WRITE:
                    self._guard(sess, sess.flush)
                    self._update_interest(sess)

    def _accept(self, agent: bool) -> None:
        listener = self._agent_listener if agent else self._monitor_listener
        while True:
            try:
                conn, _addr = listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as e:
                log.warning("accept failed: %s", e)
                return
            cid = self._next_id
            self._next_id += 1
            try:
                if agent:
                    sess: Connection = AgentSession(conn, cid, self.config.max_frame_bytes)
                    self._agents[cid] = sess  # type: ignore[assignment]
                else:
                    sess = MonitorSession(conn, cid, self.config.max_frame_bytes)
                    self._monitors[cid] = sess  # type: ignore[assignment]
                self._sel.register(sess, selectors.EVENT_READ, sess)
            except OSError as e:
                log.warning("cannot set up connection: %s", e)
                conn.close()
                continue
            log.info("%s connected", sess.label)
            if not agent:
                self._guard(sess, self._send_monitor, sess, sess.stream.header, self._game.monitor_scene())
                self._guard(sess, sess.flush)

    @staticmethod
    def _send_monitor(mon: MonitorSession, message, *args) -> None:
        """Queue ``message(*args)`` (a :class:`simulator.monitor.MonitorStream` method), framed."""
        mon.queue(encode_frame(message(*args).encode("ascii", errors="replace")))

    def _process_inputs(self) -> None:
        game = self._game
        for mon in list(self._monitors.values()):
            for frame in mon.take_inbox():
                self._guard(mon, game.handle_trainer_frame, frame, mon.label)
        for sess in list(self._agents.values()):
            frames = sess.take_inbox()
            for frame in frames:
                self._guard(sess, game.handle_agent_frame, sess.state, frame, sess.label)
            if frames and sess.state.agent_id in self._stalled and sess.state.synced:
                self._stalled.discard(sess.state.agent_id)
                log.info("%s answers again: waiting for its (syn) again", sess.label)

    def _flush_all(self) -> None:
        for sess in list(self._agents.values()) + list(self._monitors.values()):
            if sess.wants_write and not sess.closed:
                self._guard(sess, sess.flush)
                self._update_interest(sess)

    def _update_interest(self, sess: Connection) -> None:
        if sess.closed or self._sel is None:
            return
        ev = selectors.EVENT_READ | (selectors.EVENT_WRITE if sess.wants_write else 0)
        try:
            if self._sel.get_key(sess).events != ev:
                self._sel.modify(sess, ev, sess)
        except (KeyError, ValueError, OSError):
            pass

    def _guard(self, sess: Connection, fn, *args) -> None:
        """Run ``fn``; a failure drops only this peer."""
        if sess.closed:
            return
        try:
            fn(*args)
        except SessionClosed as e:
            self._drop(sess, str(e))
        except Exception as e:  # a bad peer must never stop the server
            log.exception("%s: unexpected error, dropping it", sess.label)
            self._drop(sess, f"internal error: {e}")

    def _drop(self, sess: Connection, why: str) -> None:
        if sess.closed:
            return
        log.info("%s disconnected: %s", sess.label, why)
        if self._sel is not None:
            try:
                self._sel.unregister(sess)
            except (KeyError, ValueError, OSError):
                pass
        sess.close()
        if isinstance(sess, AgentSession):
            self._agents.pop(sess.state.agent_id, None)
            self._stalled.discard(sess.state.agent_id)
            try:
                self._game.remove_agent(sess.state)
            except Exception:  # pragma: no cover - must not stop the server
                log.exception("removing %s from the world failed", sess.label)
        else:
            self._monitors.pop(sess.monitor_id, None)  # type: ignore[attr-defined]


class ServerHandle:
    """A server running in a background thread."""

    def __init__(self, server: SimServer) -> None:
        self.server = server
        self.agent_port = server.agent_port
        self.monitor_port = server.monitor_port
        self._thread = threading.Thread(target=self._run, name="agent-sim-server", daemon=True)
        self.error: BaseException | None = None
        self._thread.start()

    def _run(self) -> None:
        try:
            self.server.serve_forever()
        except BaseException as e:  # recorded for the owner; logged by the loop
            self.error = e

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the loop and wait for the thread (idempotent)."""
        self.server.request_stop()
        self._thread.join(timeout_s)
        if self._thread.is_alive():  # pragma: no cover
            log.warning("server thread did not stop within %.1f s", timeout_s)

    def __enter__(self) -> "ServerHandle":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def start_server(host: str = "127.0.0.1", agent_port: int = 0, monitor_port: int = 0, sync: bool = True,
                 real_time: bool = False, vision_cheats: bool = False, seed: int = 0,
                 play_mode: str = "BeforeKickOff", sync_timeout_s: float = SYNC_ATTEMPT_S) -> ServerHandle:
    """Bind both ports (0 = any free port) and run the server in a background thread."""
    server = SimServer(ServerConfig(host=host, agent_port=agent_port, monitor_port=monitor_port, sync=sync,
                                    real_time=real_time, vision_cheats=vision_cheats, seed=seed,
                                    play_mode=play_mode, sync_timeout_s=sync_timeout_s))
    server.bind()
    return ServerHandle(server)
