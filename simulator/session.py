"""Per-connection state of the server: one agent or one monitor socket.

A session owns its socket (non-blocking), the incoming frame decoder, the outgoing
byte queue and, for agents, the protocol state the real server keeps per agent:
the cycle counter since connection (vision phase and sync warm-up), the sync flag,
body/team registration, pending scene/init/beam requests and the hear budget.
"""

from __future__ import annotations

import logging
import socket
from dataclasses import dataclass, field

from agent.perception import Hear
from agent.protocol import FrameDecoder, FrameTooLarge, encode_frame
from simulator.monitor import MonitorStream

__all__ = ["AgentSession", "AgentState", "Connection", "HearBudget", "MonitorSession", "PendingInit",
           "SessionClosed", "encode_frame"]

log = logging.getLogger(__name__)

#: Agents count as synced during their first this many cycles after connecting (§3.3: the
#: server's counter, 1 at the first check, must be < 5; ours starts at 0).
SYNC_WARMUP_CYCLES = 4
#: Vision is sensed when (per-agent cycle counter mod this) == 0 (§3.8).
VISION_INTERVAL_CYCLES = 3
#: A peer that lets this much unread output pile up is dropped.
MAX_OUTPUT_BACKLOG_BYTES = 16 * 1024 * 1024
_RECV_CHUNK_BYTES = 64 * 1024
_MAX_CHUNKS_PER_READ = 16


class SessionClosed(Exception):
    """The peer went away or must be dropped; ``str(e)`` says why."""


class _FrameReader:
    """4-byte big-endian length-prefixed frames (``agent.protocol`` framing)."""

    def __init__(self, max_frame_bytes: int) -> None:
        self._dec = FrameDecoder(max_frame_bytes=max_frame_bytes)

    def feed(self, data: bytes) -> list[bytes]:
        """Complete frame payloads in ``data`` (plus what was buffered); raises FrameTooLarge."""
        return self._dec.feed(data)


@dataclass
class HearBudget:
    """Hear capacity of one listener for one kind of speaker (§3.9: max 2, +1/cycle, cost 2)."""

    cap: int = 2
    cap_max: int = 2
    inc: int = 1
    cost: int = 2

    def try_spend(self) -> bool:
        if self.cap < self.cost:
            return False
        self.cap -= self.cost
        return True

    def tick(self) -> None:
        self.cap = min(self.cap_max, self.cap + self.inc)


class Connection:
    """A framed, non-blocking TCP peer with an output queue."""

    def __init__(self, sock: socket.socket, max_frame_bytes: int) -> None:
        sock.setblocking(False)
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:  # pragma: no cover - not TCP
            pass
        self.sock = sock
        try:
            host, port = sock.getpeername()[:2]
            self.peer = f"{host}:{port}"
        except OSError:  # pragma: no cover
            self.peer = "?"
        self._reader = _FrameReader(max_frame_bytes)
        self._out = bytearray()
        self.closed = False
        self.inbox: list[bytes] = []  # complete frames not processed yet

    def fileno(self) -> int:
        return self.sock.fileno()

    def read_available(self) -> None:
        """Drain the socket into ``inbox``; raises SessionClosed on EOF/errors/oversized frames."""
        for _ in range(_MAX_CHUNKS_PER_READ):  # a flooding peer must not starve the others
            try:
                data = self.sock.recv(_RECV_CHUNK_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as e:
                raise SessionClosed(f"receive error: {e}") from e
            if not data:
                raise SessionClosed("peer closed the connection")
            try:
                self.inbox.extend(self._reader.feed(data))
            except FrameTooLarge as e:
                raise SessionClosed(f"frame too large: {e}") from e
            if len(data) < _RECV_CHUNK_BYTES:
                return

    def take_inbox(self) -> list[bytes]:
        frames, self.inbox = self.inbox, []
        return frames

    def queue(self, framed: bytes) -> None:
        self._out += framed
        if len(self._out) > MAX_OUTPUT_BACKLOG_BYTES:
            raise SessionClosed(f"peer does not read ({len(self._out)} bytes queued)")

    def flush(self) -> None:
        """Send as much queued output as the socket takes now."""
        while self._out:
            try:
                n = self.sock.send(self._out)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as e:
                raise SessionClosed(f"send error: {e}") from e
            del self._out[:n]

    @property
    def wants_write(self) -> bool:
        return bool(self._out)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self.sock.close()
            except OSError:  # pragma: no cover
                pass


@dataclass
class PendingInit:
    """An agent's ``(init ...)`` waiting to be applied: requested uniform number and team."""

    unum: int
    team_name: str


@dataclass
class AgentState:
    """What the server remembers about one agent between cycles."""

    agent_id: int  # server-wide connection number (log label)
    cycles: int = 0  # per-agent cycle counter since connection
    synced: bool = False  # (syn) received since the last perception was generated
    robot_type: int | None = None  # set once a scene was accepted
    robot_slot: int | None = None  # index of the body in the World
    unum: int | None = None
    side: str | None = None  # "left" | "right" once init succeeded
    team_name: str | None = None
    pending_scene: int | None = None
    pending_init: PendingInit | None = None
    pending_beam: tuple[float, float, float] | None = None
    announce_team: bool = False  # next GS carries (unum n) (team side)
    message: bytes | None = None  # framed perception generated at the end of the last cycle
    hear_mate: HearBudget = field(default_factory=HearBudget)
    hear_opp: HearBudget = field(default_factory=HearBudget)
    heard_self: Hear | None = None
    heard_mate: Hear | None = None
    heard_opp: Hear | None = None
    late_logged: bool = False

    @property
    def counts_as_synced(self) -> bool:
        return self.synced or self.cycles < SYNC_WARMUP_CYCLES

    @property
    def vision_now(self) -> bool:
        return self.cycles % VISION_INTERVAL_CYCLES == 0

    def take_hear(self) -> list[Hear]:
        """Messages for this cycle's perception (self, teammate, opponent) and budget tick."""
        out = [h for h in (self.heard_self, self.heard_mate, self.heard_opp) if h is not None]
        self.heard_self = self.heard_mate = self.heard_opp = None
        self.hear_mate.tick()
        self.hear_opp.tick()
        return out


class AgentSession(Connection):
    """An agent connection plus its protocol state."""

    def __init__(self, sock: socket.socket, agent_id: int, max_frame_bytes: int) -> None:
        super().__init__(sock, max_frame_bytes)
        self.state = AgentState(agent_id=agent_id)

    @property
    def label(self) -> str:
        s = self.state
        who = f"{s.team_name} #{s.unum}" if s.side else "no team"
        return f"agent {s.agent_id} ({self.peer}, {who})"


class MonitorSession(Connection):
    """A monitor/trainer connection."""

    def __init__(self, sock: socket.socket, monitor_id: int, max_frame_bytes: int) -> None:
        super().__init__(sock, max_frame_bytes)
        self.monitor_id = monitor_id
        self.stream = MonitorStream()  # what this monitor has been sent (its diff baseline)

    @property
    def label(self) -> str:
        return f"monitor {self.monitor_id} ({self.peer})"
