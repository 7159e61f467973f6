"""The agent's TCP client against real local socket servers replaying recorded messages."""

from __future__ import annotations

import json
import logging
import random
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from agent.connection import AgentConnection, ConnectionLost, CycleClock, message_time_s
from agent.paths import traces_dir

REPO = Path(__file__).resolve().parent.parent


def _trace(name: str) -> list[dict]:
    lines = (traces_dir() / name).read_text().splitlines()
    return [json.loads(l) for l in lines[1:]]


def _frame(text: str) -> bytes:
    b = text.encode()
    return struct.pack(">I", len(b)) + b


def _read_frame(conn: socket.socket) -> str:
    def exact(n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = conn.recv(n - len(buf))
            if not chunk:
                raise EOFError
            buf += chunk
        return buf

    (n,) = struct.unpack(">I", exact(4))
    return exact(n).decode()


class ScriptServer:
    """A one-connection TCP server running ``script(conn)`` in a thread."""

    def __init__(self, script) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(1)
        self.port = self.sock.getsockname()[1]
        self.received: list[str] = []
        self.error: BaseException | None = None
        self._t = threading.Thread(target=self._run, args=(script,), daemon=True)
        self._t.start()

    def _run(self, script) -> None:
        conn, _ = self.sock.accept()
        try:
            script(self, conn)
        except BaseException as e:  # reported by join()
            self.error = e
        finally:
            conn.close()
            self.sock.close()

    def read(self, conn) -> str:
        text = _read_frame(conn)
        self.received.append(text)
        return text

    def join(self) -> None:
        self._t.join(10)
        if self.error and not isinstance(self.error, EOFError):
            raise self.error


def test_frames_split_and_coalesced_arrive_intact():
    msgs = [d["recv"] for d in _trace("nao0_crouch_s1.jsonl")[:40]]
    stream = b"".join(_frame(m) for m in msgs)

    def script(srv, conn):
        rng = random.Random(1)
        i = 0
        while i < len(stream):  # 1-byte to several-message chunks
            n = rng.choice([1, 3, 4, 5, 700, 5000, 20000])
            conn.sendall(stream[i:i + n])
            i += n
        srv.read(conn)

    srv = ScriptServer(script)
    with AgentConnection("127.0.0.1", srv.port, sync=True) as c:
        got = [c.receive(timeout_s=5) for _ in msgs]
        c.send("(he1 0.0100)")
    srv.join()
    assert got == msgs
    assert srv.received == ["(he1 0.0100)(syn)"]


def test_init_sequence_sync_mode():
    first = _trace("nao0_crouch_s1.jsonl")[0]["recv"]
    assigned = first.replace("(GS (sl 0)", "(GS (unum 7) (team right) (sl 0)")

    def script(srv, conn):
        assert srv.read(conn) == "(scene rsg/agent/nao/nao_hetero.rsg 2)(syn)"
        conn.sendall(_frame(first))
        assert srv.read(conn) == "(init (unum 7) (teamname Blue))(syn)"
        conn.sendall(_frame(first))  # init not processed yet: the agent answers (syn)
        assert srv.read(conn) == "(syn)"
        conn.sendall(_frame(assigned))
        srv.read(conn)

    srv = ScriptServer(script)
    with AgentConnection("127.0.0.1", srv.port, sync=True) as c:
        res = c.init("(scene rsg/agent/nao/nao_hetero.rsg 2)", "(init (unum 7) (teamname Blue))", timeout_s=5)
        c.send("(he1 0.01)")
    srv.join()
    assert (res.unum, res.side) == (7, "right") and res.first_message == assigned


def test_realtime_drains_queued_messages_and_counts_missed_cycles():
    trace = _trace("nao0_crouch_realtime_late.jsonl")
    msgs = [d["recv"] for d in trace[:12]]
    go = threading.Event()

    def script(srv, conn):
        conn.sendall(_frame(msgs[0]))
        go.wait(5)
        conn.sendall(b"".join(_frame(m) for m in msgs[1:]))  # 11 queued while the agent was late
        srv.read(conn)

    srv = ScriptServer(script)
    clock = CycleClock()
    with AgentConnection("127.0.0.1", srv.port, sync=False) as c:
        batch1 = c.receive_latest(timeout_s=5)
        clock.update(message_time_s(batch1[-1]))
        go.set()
        import time

        time.sleep(0.2)
        batch2 = c.receive_latest(timeout_s=5)
        skipped = clock.update(message_time_s(batch2[-1]))
        c.send("(he1 0.01)")
    srv.join()
    assert batch1 == msgs[:1] and batch2 == msgs[1:]
    assert skipped == 10 and clock.missed == 10 and clock.cycle == 11
    assert srv.received == ["(he1 0.01)"]  # no (syn) in real-time mode


def test_cycle_clock_ignores_two_decimal_rounding():
    clock = CycleClock()
    t = 8012.805
    for _ in range(300):  # true times step 0.02; printed with 2 decimals they step 0.01 or 0.03
        assert clock.update(float(f"{t:.2f}")) == 0
        t += 0.02
    assert clock.missed == 0 and clock.cycle == 299


def test_dropped_connection_raises_connection_lost():
    def script(srv, conn):
        conn.sendall(_frame(_trace("nao0_settle_s1.jsonl")[0]["recv"])[:50])  # half a frame, then gone

    srv = ScriptServer(script)
    with AgentConnection("127.0.0.1", srv.port) as c:
        with pytest.raises(ConnectionLost, match="closed the connection"):
            c.receive(timeout_s=5)
    srv.join()


def test_connection_refused_is_connection_lost():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(ConnectionLost, match="cannot connect"):
        AgentConnection("127.0.0.1", port, connect_timeout_s=1)


def test_oversized_frame_is_connection_lost():
    def script(srv, conn):
        conn.sendall(struct.pack(">I", 50_000_000))
        srv.read(conn)

    srv = ScriptServer(script)
    with AgentConnection("127.0.0.1", srv.port, max_frame_bytes=1 << 16) as c:
        with pytest.raises(ConnectionLost, match="exceeds"):
            c.receive(timeout_s=5)
    srv.join()


def test_cli_exits_nonzero_without_traceback_when_server_drops():
    trace = _trace("nao0_crouch_s1.jsonl")
    first = trace[0]["recv"].replace("(GS (sl 0)", "(GS (unum 1) (team left) (sl 0)")

    def script(srv, conn):
        srv.read(conn)  # scene
        conn.sendall(_frame(first))
        for d in trace[1:20]:  # play a few cycles, then drop
            srv.read(conn)
            conn.sendall(_frame(d["recv"]))
        srv.read(conn)

    srv = ScriptServer(script)
    proc = subprocess.run([sys.executable, "-m", "agent.cli", "--host", "127.0.0.1", "--port", str(srv.port),
                           "--sync", "--behavior", "stand", "--seconds", "30"],
                          capture_output=True, text=True, timeout=60, cwd=REPO)
    srv.join()
    assert proc.returncode == 3, proc.stderr
    assert "connection lost" in proc.stderr and "Traceback" not in proc.stderr
    assert len(srv.received) >= 20 and all(r.endswith("(syn)") for r in srv.received)


def test_malformed_message_is_skipped_and_the_cycle_kept(caplog):
    from agent.robot import nao
    from agent.runtime import ControlLoop
    from agent.scheduler import Plan, Scheduler
    from behaviors.base import BuildOptions
    from behaviors.registry import create_registry

    robot = nao(0)
    sched = Scheduler(create_registry(entry_points=False), BuildOptions(robot=robot), Plan(behavior="stand"))
    loop = ControlLoop(robot, sched)
    msgs = [d["recv"] for d in _trace("nao0_crouch_s1.jsonl")[:3]]
    r1 = loop.step([msgs[0]])
    with caplog.at_level(logging.WARNING):
        r2 = loop.step(["(time (now 3.00))(GS (sl 0) (sr 0"])  # truncated
    r3 = loop.step([msgs[1]])
    assert r2 == r1 and r3 and loop.malformed == 1 and loop.cycles == 2
    assert sum("malformed" in r.message for r in caplog.records) == 1
