"""TCP client of a SimSpark server: framing, the init sequence, sync and real-time modes.

``AgentConnection`` speaks to the agent port (§3.1: 4-byte big-endian length + payload,
both ways). ``init()`` runs §3.4: ``scene`` for the robot type, then ``init`` with unum
and team, then waits for the GS that assigns the uniform number and side. In sync mode
(§3.3) every reply ends with ``(syn)``; in real-time mode nothing is added.
``receive_latest()`` drains queued messages so the agent acts on the newest one, in both
modes: in real-time mode messages queue while the agent is late; in sync mode the server
counts a new agent as synced during its first cycles (§3.3) and so runs one or more
messages ahead of it; an agent that answers every message keeps that lag for good (its
replies act cycles late), one that answers only the newest is in lock-step after the
warm-up.
``CycleClock`` counts server cycles from the accumulated ``(time (now T))`` (printed
with 2 decimals, so single differences are 0.01..0.03 s) and reports missed cycles.

``TrainerConnection`` sends trainer commands on the monitor port (§3.10) and discards
the monitor stream. A closed or reset socket raises ``ConnectionLost``.
"""

from __future__ import annotations

import logging
import re
import select
import socket
import time
from dataclasses import dataclass

from agent.constants import CYCLE_S
from agent.protocol import SYN, FrameDecoder, agent_move_command, ball_command, encode_frame, play_mode_command
from agent.protocol.errors import FrameTooLarge

#: Largest server perception the agent accepts on the agent port. Not the server's
#: 64 KiB limit (``agent.protocol.framing.MAX_CLIENT_FRAME_BYTES``): that one bounds
#: what the server *reads from* its clients (our replies); the server's own messages are
#: not bound by it. 1 MiB is far above any perception and only guards against a corrupt
#: length header.
MAX_PERCEPTION_FRAME_BYTES = 1 << 20
#: Largest monitor-port frame the trainer connection accepts: the monitor stream (scene
#: graph updates, full states) is much larger than a perception and is read only to be
#: dropped.
MAX_MONITOR_FRAME_BYTES = 16 << 20

log = logging.getLogger(__name__)
_RECV_BYTES = 1 << 16
_GS_ASSIGN = re.compile(r"\(GS[^()]*\(unum (\d+)\) \(team (left|right)\)")
_NOW = re.compile(r"\(time \(now ([-+0-9.eE]+)\)\)")


class ConnectionLost(ConnectionError):
    """The server closed or reset the connection, or sent a frame we cannot take."""


class InitFailed(RuntimeError):
    """The server did not confirm ``init`` (no GS with unum/team in time)."""


def message_time_s(text: str) -> float | None:
    """``(time (now T))`` of a perception, without a full parse."""
    m = _NOW.search(text, 0, 64)
    return float(m.group(1)) if m else None


@dataclass
class InitResult:
    """What the server's answer to ``init`` assigned: uniform number and side."""

    unum: int
    side: str  # "left" | "right"
    first_message: str  # the message that confirmed the init


class _FramedSocket:
    """A connected TCP socket with length-prefixed frames in and out."""

    def __init__(self, host: str, port: int, *, what: str, connect_timeout_s: float,
                 max_frame_bytes: int, retries: int = 0, retry_delay_s: float = 0.2) -> None:
        self.peer = f"{what} {host}:{port}"
        last: OSError | None = None
        for attempt in range(retries + 1):
            try:
                self._sock = socket.create_connection((host, port), timeout=connect_timeout_s)
                break
            except OSError as e:
                last = e
                if attempt < retries:
                    time.sleep(retry_delay_s)
        else:
            raise ConnectionLost(f"cannot connect to {self.peer}: {last}") from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._decoder = FrameDecoder(max_frame_bytes=max_frame_bytes)
        self._frames: list[bytes] = []
        self._closed = False

    def fileno(self) -> int:
        return self._sock.fileno()

    def send_text(self, text: str) -> None:
        try:
            self._sock.sendall(encode_frame(text.encode("ascii", "replace")))
        except OSError as e:
            raise ConnectionLost(f"{self.peer}: connection lost while sending ({e})") from None

    def _read_once(self, timeout_s: float | None) -> bool:
        """One recv (waiting up to ``timeout_s``; None blocks). False on timeout."""
        if timeout_s is not None:
            ready, _, _ = select.select([self._sock], [], [], max(0.0, timeout_s))
            if not ready:
                return False
        try:
            self._sock.settimeout(None)
            data = self._sock.recv(_RECV_BYTES)
        except OSError as e:
            raise ConnectionLost(f"{self.peer}: connection lost ({e})") from None
        if not data:
            raise ConnectionLost(f"{self.peer}: server closed the connection")
        try:
            self._frames.extend(self._decoder.feed(data))
        except FrameTooLarge as e:
            raise ConnectionLost(f"{self.peer}: {e}") from None
        return True

    def next_frame(self, timeout_s: float | None) -> bytes | None:
        """The oldest complete frame, waiting up to ``timeout_s`` (None: forever)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self._frames:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return None
            self._read_once(left)
        return self._frames.pop(0)

    def drain(self) -> list[bytes]:
        """Every complete frame available now, without waiting."""
        while self._read_once(0.0):
            pass
        out, self._frames = self._frames, []
        return out

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._sock.close()
            except OSError:  # pragma: no cover
                pass


class AgentConnection:
    """One agent's connection to the agent port (default 3100)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 3100, *, sync: bool = True,
                 connect_timeout_s: float = 5.0, recv_timeout_s: float = 30.0,
                 max_frame_bytes: int = MAX_PERCEPTION_FRAME_BYTES, retries: int = 0) -> None:
        self.sync = sync
        self.recv_timeout_s = recv_timeout_s
        self._io = _FramedSocket(host, port, what="server", connect_timeout_s=connect_timeout_s,
                                 max_frame_bytes=max_frame_bytes, retries=retries)
        self.peer = self._io.peer

    # --- bytes ------------------------------------------------------------
    def send(self, commands: str) -> None:
        """Send one reply; ``(syn)`` is appended in sync mode."""
        self._io.send_text(commands + SYN if self.sync and not commands.endswith(SYN) else commands)

    def receive(self, timeout_s: float | None = None) -> str:
        """The next message (oldest first)."""
        frame = self._io.next_frame(self.recv_timeout_s if timeout_s is None else timeout_s)
        if frame is None:
            raise ConnectionLost(f"{self.peer}: no message for {self.recv_timeout_s if timeout_s is None else timeout_s:.1f} s")
        return frame.decode("ascii", "replace")

    def drain(self) -> list[str]:
        """Every message queued now (oldest first), without waiting."""
        return [f.decode("ascii", "replace") for f in self._io.drain()]

    def receive_latest(self, timeout_s: float | None = None) -> list[str]:
        """Wait for a message, then drain the socket: every queued message, oldest first.

        The caller acts on the last one (real-time mode: messages queue while the agent is
        late; sync mode: the server ran ahead during its sync warm-up, see the module
        docstring)."""
        first = self.receive(timeout_s)
        return [first, *self.drain()]

    # --- §3.4 init ----------------------------------------------------------
    def init(self, scene: str, init: str, *, timeout_s: float = 10.0) -> InitResult:
        """Send ``scene``, then ``init`` after the first perception; wait for the assigning GS.

        ``scene``/``init`` are command strings (``agent.protocol.scene_command``/``init_command``).
        While waiting, sync mode answers each message with ``(syn)``."""
        deadline = time.monotonic() + timeout_s
        self.send(scene)
        sent_init = False
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise InitFailed(f"{self.peer}: no GS assigning unum/team within {timeout_s:.1f} s "
                                 "(team full, duplicate unum or robot-type limit?)")
            text = self.receive(left)
            m = _GS_ASSIGN.search(text)
            if m:
                return InitResult(int(m.group(1)), m.group(2), text)
            if not sent_init:
                self.send(init)
                sent_init = True
            elif self.sync:
                self.send("")

    def close(self) -> None:
        self._io.close()

    def __enter__(self) -> "AgentConnection":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TrainerConnection:
    """Trainer commands on the monitor port (§3.10); the monitor stream is read and dropped."""

    def __init__(self, host: str = "127.0.0.1", port: int = 3200, *, connect_timeout_s: float = 5.0,
                 max_frame_bytes: int = MAX_MONITOR_FRAME_BYTES, retries: int = 0) -> None:
        self._io = _FramedSocket(host, port, what="monitor", connect_timeout_s=connect_timeout_s,
                                 max_frame_bytes=max_frame_bytes, retries=retries)

    def send(self, commands: str) -> None:
        self._io.drain()
        self._io.send_text(commands)

    def place_agent(self, unum: int, team: str, x_m: float, y_m: float, heading_deg: float, z_m: float = 0.4) -> None:
        """Put the robot upright at (x, y) facing ``heading_deg`` (world frame, 0 = +x)."""
        self.send(agent_move_command(unum, team, x_m, y_m, z_m, heading_deg - 90.0))

    def play_mode(self, mode: str) -> None:
        """Set the play mode (one of ``agent.perception.PLAY_MODES``)."""
        self.send(play_mode_command(mode))

    def move_ball(self, x_m: float, y_m: float, z_m: float = 0.042) -> None:
        """Put the ball at rest at (x, y, z) (world frame)."""
        self.send(ball_command(pos_m=(x_m, y_m, z_m), vel_mps=(0.0, 0.0, 0.0)))

    def close(self) -> None:
        self._io.close()


class CycleClock:
    """Server cycles from the accumulated message time; counts cycles the agent did not act on."""

    def __init__(self, cycle_s: float = CYCLE_S) -> None:
        self.cycle_s = cycle_s
        self._t0: float | None = None
        self.cycle = -1
        self.missed = 0

    def update(self, time_s: float) -> int:
        """Register the message the agent acts on now; returns cycles skipped since the last one."""
        if self._t0 is None:
            self._t0 = time_s
        cycle = int(round((time_s - self._t0) / self.cycle_s))
        skipped = max(0, cycle - self.cycle - 1) if self.cycle >= 0 else 0
        if cycle > self.cycle:
            self.cycle = cycle
        self.missed += skipped
        return skipped
