"""The embedded SimSpark-compatible server over real sockets on 127.0.0.1 with the real World."""

from __future__ import annotations

import json
import logging
import re
import socket
import struct
import time
from pathlib import Path

import pytest

from agent.protocol.sexp import parse as sexp_parse

TRACES = Path(__file__).resolve().parents[1].parent / "shared" / "traces"
if not TRACES.is_dir():  # the repo may live elsewhere; shared/ is next to it
    TRACES = Path("/work/shared/traces")

JOINTS_0 = ["hj1", "hj2", "raj1", "raj2", "raj3", "raj4", "laj1", "laj2", "laj3", "laj4",
            "rlj1", "rlj2", "rlj3", "rlj4", "rlj5", "rlj6", "llj1", "llj2", "llj3", "llj4", "llj5", "llj6"]


# --------------------------------------------------------------------------- client helper
class Client:
    """A minimal blocking agent/monitor client: framing, send, receive with timeout."""

    def __init__(self, port: int, timeout_s: float = 10.0) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.buf = b""

    def send(self, text: str) -> None:
        data = text.encode()
        self.sock.sendall(struct.pack(">I", len(data)) + data)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def _fill(self, n: int) -> None:
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("server closed the connection")
            self.buf += chunk

    def recv(self, timeout_s: float | None = None) -> str:
        if timeout_s is not None:
            self.sock.settimeout(timeout_s)
        self._fill(4)
        (n,) = struct.unpack(">I", self.buf[:4])
        self._fill(4 + n)
        msg, self.buf = self.buf[4:4 + n], self.buf[4 + n:]
        return msg.decode()

    def close(self) -> None:
        self.sock.close()


def predicates(msg: str) -> list[str]:
    """Top-level predicate sequence; HJ/FRP keep their names ("HJ hj1")."""
    out = []
    for e in sexp_parse(msg):
        name = e[0]
        if name in ("HJ", "FRP"):
            name = f"{name} {e[1][1]}"
        out.append(name)
    return out


def joint_deg(msg: str, name: str) -> float:
    m = re.search(r"\(HJ \(n %s\) \(ax (-?[\d.]+)\)\)" % name, msg)
    assert m, f"{name} not in message"
    return float(m.group(1))


def now_s(msg: str) -> float:
    return float(re.match(r"\(time \(now (-?[\d.]+)\)\)", msg).group(1))


def play_mode(msg: str) -> str:
    return re.search(r"\(pm (\w+)\)", msg).group(1)


def cheat_pos(msg: str) -> tuple[float, float, float] | None:
    m = re.search(r"\(mypos (-?[\d.]+) (-?[\d.]+) (-?[\d.]+)\)", msg)
    return tuple(float(x) for x in m.groups()) if m else None


def keepalive(i: int) -> str:
    return f"(he1 {0.01 if i % 2 == 0 else -0.01:.4f})"


def drain(c: Client, quiet_s: float = 0.25) -> list[str]:
    """Read until the server is quiet for ``quiet_s`` (sync mode: it then waits for our syn)."""
    out = []
    while True:
        try:
            out.append(c.recv(timeout_s=quiet_s))
        except socket.timeout:
            c.sock.settimeout(10.0)
            return out


def join(port: int, team: str = "Rec", unum: int = 0, robot_type: int = 0) -> tuple[Client, list[str]]:
    """Connect, create the body and init; returns the client and every message read (the
    one with ``(unum`` among them). Afterwards the client is in lock step (sync mode)."""
    c = Client(port)
    c.send(f"(scene rsg/agent/nao/nao_hetero.rsg {robot_type})(syn)")
    msgs = [c.recv()]
    c.send(f"(init (unum {unum}) (teamname {team}))(syn)")
    while not any("(unum" in m for m in msgs[1:]):
        msgs.append(c.recv())
        c.send(keepalive(len(msgs)) + "(syn)")
    msgs += drain(c)
    return c, msgs


def step(c: Client, cmd: str = "", n: int = 1) -> list[str]:
    """Answer n messages with ``cmd``+(syn), returning the messages received."""
    out = []
    for i in range(n):
        c.send(cmd + keepalive(i) + "(syn)")
        out.append(c.recv())
    return out


def expected_order(robot_type: int, vision: bool, forces: set[str]) -> list[str]:
    """The real predicate order (§3.7) for a message without hear."""
    from agent.robot import nao

    spec = nao(robot_type)
    sensor_of_child = {b.name: b.touch_sensor for b in spec.bodies if b.touch_sensor}
    out = ["time", "GS", "GYR", "ACC"]
    for j in spec.joints:
        s = sensor_of_child.get(j.child)
        if s in forces:
            out.append(f"FRP {s}")
        out.append(f"HJ {j.perceptor}")
        if j.perceptor == "hj2" and vision:
            out.append("See")
    return out


def forces_of(msg: str) -> set[str]:
    return set(re.findall(r"\(FRP \(n (\w+)\)", msg))


# --------------------------------------------------------------------------- basics
@pytest.mark.parametrize("robot_type,n_joints", [(0, 22), (4, 24)])
def test_init_gs_order_and_parse(server, robot_type, n_joints):
    from agent.protocol.perception_codec import encode_perception, parse_perception
    from agent.robot import nao

    h = server()
    c, msgs = join(h.agent_port, robot_type=robot_type)
    first = [m for m in msgs if "(unum" in m]
    assert len(first) == 1 and "(GS (unum 1) (team left) (sl 0) (sr 0) (t 0.00) (pm BeforeKickOff))" in first[0]
    msgs += step(c, n=12)
    later = msgs[msgs.index(first[0]) + 1:]
    assert later and not any("(unum" in m for m in later)
    for m in msgs:
        assert predicates(m) == expected_order(robot_type, "(See" in m, forces_of(m)), m
        assert len(re.findall(r"\(HJ ", m)) == n_joints
        p = parse_perception(m)
        assert encode_perception(p, nao(robot_type)) == m  # canonical text
        assert all(re.fullmatch(r"-?\d+\.\d\d", x) for x in re.findall(r"(?<=[ (])-?\d+\.\d+(?=[ )])", m))
    times = [now_s(m) for m in msgs]
    assert all(b > a for a, b in zip(times, times[1:]))
    c.close()


def test_vision_every_third_message(server):
    h = server(vision_cheats=True)
    c, _ = join(h.agent_port)
    msgs = step(c, n=30)
    seen = [i for i, m in enumerate(msgs) if "(See" in m]
    assert len(seen) == 10
    assert all(b - a == 3 for a, b in zip(seen, seen[1:]))
    v = msgs[seen[0]]
    assert "(mypos " in v and "(myorien " in v and "(ballpos " in v
    assert re.search(r"\(See( \((G[12][LR]|F[12][LR]|B) \(pol [^)]*\)\))*( \(P .*?\)\)\))*"
                     r" \(mypos [^)]*\) \(myorien [^)]*\) \(ballpos [^)]*\)( \(L \(pol [^)]*\) \(pol [^)]*\)\))*\)", v)
    x, y, _z = cheat_pos(v)
    assert abs(x + 14.2) < 0.2 and abs(y - 9.2) < 0.2  # init position of the first left player
    c.close()


def test_no_cheats_by_default(server):
    h = server()
    c, _ = join(h.agent_port)
    msgs = step(c, n=6)
    assert any("(See" in m for m in msgs)
    assert not any("mypos" in m or "ballpos" in m for m in msgs)
    c.close()


def test_sync_mode_steps_only_on_syn(server):
    h = server()
    c, _ = join(h.agent_port)
    m0 = step(c, n=3)[-1]
    c.send("(he2 0.0000)")  # commands without (syn): no step
    with pytest.raises(socket.timeout):
        c.recv(timeout_s=0.4)
    c.send("(syn)")
    m1 = c.recv(timeout_s=2.0)
    assert now_s(m1) == pytest.approx(now_s(m0) + 0.02, abs=0.011)
    c.close()


def test_joint_command_one_step_delay(server):
    h = server()
    c, _ = join(h.agent_port)
    base = step(c, n=5)
    a0 = joint_deg(base[-1], "hj2")
    c.send("(he2 3.0000)(syn)")  # reply to message n: acts from physics step n+1
    m1 = c.recv()
    c.send("(syn)")
    m2 = c.recv()
    c.send("(syn)")
    m3 = c.recv()
    d1, d2, d3 = (joint_deg(m, "hj2") - a0 for m in (m1, m2, m3))
    step_deg = 3.0 * 0.02 * 180 / 3.141592653589793  # 3.44 deg per step
    assert abs(d1) < 0.5, (d1, d2, d3)  # message n+1 still describes step n
    assert d2 > 0.5 * step_deg
    assert d3 > d2 + 0.5 * step_deg
    c.close()


def test_beam_before_kickoff_and_ignored_in_playon(server):
    h = server(vision_cheats=True)
    c, _ = join(h.agent_port)
    msgs = step(c, "(beam -5 2 0)", n=1) + step(c, n=6)
    x, y, _ = [cheat_pos(m) for m in msgs if cheat_pos(m)][-1]
    assert abs(x + 5) < 0.2 and abs(y - 2) < 0.2
    mon = Client(h.monitor_port)
    assert mon.recv().startswith("((FieldLength 30)(FieldWidth 20)")
    mon.send("(playMode PlayOn)")
    msgs = step(c, n=4)
    assert play_mode(msgs[-1]) == "PlayOn"
    msgs = step(c, "(beam -8 -3 0)", n=1) + step(c, n=6)
    x2, y2, _ = [cheat_pos(m) for m in msgs if cheat_pos(m)][-1]
    assert abs(x2 - x) < 0.3 and abs(y2 - y) < 0.3  # beam ignored
    # trainer move works in any play mode (world frame, angle -90 faces +x)
    mon.send("(agent (unum 1) (team Left) (move -3 4 0.4 -90))")
    msgs = step(c, n=6)
    x3, y3, _ = [cheat_pos(m) for m in msgs if cheat_pos(m)][-1]
    assert abs(x3 + 3) < 0.2 and abs(y3 - 4) < 0.2
    # game clock runs in PlayOn
    assert float(re.search(r"\(t (\d+\.\d\d)\)", msgs[-1]).group(1)) > 0
    mon.close()
    c.close()


def test_before_kickoff_pushes_back_from_opponent_half(server):
    h = server(vision_cheats=True)
    c, _ = join(h.agent_port)
    mon = Client(h.monitor_port)
    mon.recv()
    mon.send("(agent (unum 1) (team Left) (move 3 0 0.4 -90))")
    msgs = step(c, n=9)
    x, _, _ = [cheat_pos(m) for m in msgs if cheat_pos(m)][-1]
    assert -4.6 < x < -2.0
    mon.close()
    c.close()


def test_two_teams_see_and_hear_each_other(server):
    h = server(vision_cheats=True)
    a, _ = join(h.agent_port, team="Alpha")
    b = Client(h.agent_port)
    b.send("(scene rsg/agent/nao/nao_hetero.rsg 0)(syn)")
    got_a, got_b = [], []
    b_init = False
    # a and b answer in turns; the server steps when both have synced
    for i in range(40):
        a.send(keepalive(i) + ("(say hello)" if i == 20 else "") + "(syn)")
        if not b_init and i == 1:
            b.send("(init (unum 0) (teamname Beta))" + keepalive(i) + "(syn)")
            b_init = True
        else:
            b.send(keepalive(i) + "(syn)")
        got_a.append(a.recv())
        got_b.append(b.recv())
    gs_b = [m for m in got_b if "(unum" in m]
    assert len(gs_b) == 1 and "(GS (unum 1) (team right)" in gs_b[0]
    # right team: mypos in its team frame (init at world (14.2, 9.2) -> (-14.2, -9.2))
    x, y, _ = [cheat_pos(m) for m in got_b if cheat_pos(m)][-1]
    assert abs(x + 14.2) < 0.3 and abs(y + 9.2) < 0.3
    assert any("(P (team Beta) (id 1)" in m for m in got_a)
    assert any("(P (team Alpha) (id 1)" in m for m in got_b)
    assert any(re.search(r"\(hear Alpha \d+\.\d\d self hello\)", m) for m in got_a)
    heard = [m for m in got_b if "(hear Alpha" in m]
    assert len(heard) == 1
    # speaker at world (-14.2, 9.2), listener at (14.2, 9.2): world direction 180 deg,
    # in the right team's frame 0 deg
    d = float(re.search(r"\(hear Alpha \d+\.\d\d (-?\d+\.\d\d) hello\)", heard[0]).group(1))
    assert abs(d) < 3.0
    assert predicates(heard[0])[2] == "hear"
    a.close()
    b.close()


# --------------------------------------------------------------------------- recordings
def _trace_messages(name: str) -> list[str]:
    path = TRACES / name
    if not path.exists():
        pytest.skip(f"{path} not available")
    lines = path.read_text().splitlines()[1:]
    return [json.loads(line)["recv"] for line in lines]


@pytest.mark.parametrize("robot_type,trace", [(0, "nao0_settle_s1.jsonl"), (4, "nao4_crouch_s1.jsonl")])
def test_format_matches_recordings(server, robot_type, trace):
    """Our messages have the predicate sequence of a real message of the same robot type
    with the same vision/contact situation, and the same See layout (cheats on in both)."""
    real = _trace_messages(trace)
    real_shapes = {(("(See" in m), frozenset(forces_of(m))): predicates(m) for m in real}
    h = server(vision_cheats=True)
    c, _ = join(h.agent_port, robot_type=robot_type)
    ours = step(c, n=45)
    matched = 0
    for m in ours:
        key = ("(See" in m, frozenset(forces_of(m)))
        if key in real_shapes:
            assert predicates(m) == real_shapes[key], m
            matched += 1
    assert matched >= 10
    # GS, GYR, ACC, HJ and See element shapes as in the recordings (numbers replaced)
    def shape(msg: str) -> str:
        s = re.sub(r"-?\d+\.\d\d", "F", msg)
        s = re.sub(r"\(hear [^)]*\)", "", s)
        return s

    real_see = next(m for m in real if "(See" in m)
    our_see = next(m for m in ours if "(See" in m)
    tags = lambda m: re.findall(r"\((mypos|myorien|ballpos|L|P|B|G\d[LR]|F\d[LR]) ", m)  # noqa: E731
    assert [t for t in tags(shape(our_see)) if t in ("mypos", "myorien", "ballpos")] == ["mypos", "myorien", "ballpos"]
    order = lambda ts: [t for i, t in enumerate(ts) if i == 0 or ts[i - 1] != t]  # noqa: E731
    rs, os_ = order(tags(shape(real_see))), order(tags(shape(our_see)))
    assert rs.index("mypos") < rs.index("L") and os_.index("mypos") < os_.index("L")
    for pat in (r"\(GYR \(n torso\) \(rt F F F\)\)", r"\(ACC \(n torso\) \(a F F F\)\)", r"\(HJ \(n hj1\) \(ax F\)\)",
                r"\(GS \(sl 0\) \(sr 0\) \(t F\) \(pm BeforeKickOff\)\)"):
        assert re.search(pat, shape(real[0])) and re.search(pat, shape(ours[-1]))
    c.close()


# --------------------------------------------------------------------------- robustness
def test_bad_clients_do_not_disturb_a_good_one(server, caplog):
    caplog.set_level(logging.INFO, logger="simulator")
    h = server()
    good, _ = join(h.agent_port)
    times = [now_s(m) for m in step(good, n=3)]

    garbage = Client(h.agent_port)
    garbage.send("((((not a message")           # unbalanced
    garbage.send("\x00\xff(he1 nan)(beam a b c)")  # nonsense inside a frame
    huge = Client(h.agent_port)
    huge.send_raw(struct.pack(">I", 1 << 30) + b"(syn)")  # 1 GB length prefix
    half = Client(h.agent_port)
    half.send_raw(struct.pack(">I", 100) + b"(scene rsg/agent/nao/nao")  # half a frame ...
    half.close()  # ... then gone
    silent, _ = join(h.agent_port, team="Rec")  # a sync agent that will go silent

    t0 = time.monotonic()
    for i in range(6):  # the silent agent holds the first cycle for up to 1 s, then is skipped
        good.send(keepalive(i) + "(syn)")
        try:
            times.append(now_s(good.recv(timeout_s=3.0)))
        except socket.timeout:
            pytest.fail("good agent stopped getting messages")
    assert time.monotonic() - t0 < 4.0
    assert all(b > a for a, b in zip(times, times[1:]))
    text = caplog.text
    assert "frame too large" in text
    assert "sent no (syn)" in text
    with pytest.raises((ConnectionError, OSError)):  # the oversized client was dropped
        huge.sock.settimeout(2.0)
        for _ in range(3):
            huge.recv()
    # the garbage client is still connected and harmless; the good one keeps stepping
    times += [now_s(m) for m in step(good, n=20)]
    assert all(b > a for a, b in zip(times, times[1:]))
    for cl in (garbage, huge, silent, good):
        cl.close()


def test_disconnect_mid_cycle_and_rejoin(server):
    h = server()
    a, _ = join(h.agent_port)
    b, _ = join(h.agent_port)  # same team: unum 2
    for i in range(3):
        a.send(keepalive(i) + "(syn)")
        b.send(keepalive(i) + "(syn)")
        a.recv()
        b.recv()
    b.send("(he2 1.0")  # half a command, then drop
    b.close()
    msgs = step(a, n=10)
    assert len(msgs) == 10
    c, got = join(h.agent_port)  # number 2 is free again
    assert any("(GS (unum 2) (team left)" in m for m in got)
    a.close()
    c.close()


def test_trainer_garbage_and_kill(server):
    h = server()
    a, _ = join(h.agent_port)
    mon = Client(h.monitor_port)
    mon.recv()
    mon.send("(((")
    mon.send("(agent (unum 9) (team Left) (pos 1 2 3))(ball (pos a b c))(playMode Nonsense)")
    mon.send("(ball (pos 1 2 0.042) (vel 0 0 0))(time 12.5)(score (left 2) (right 1))")
    m = step(a, n=3)[-1]
    assert "(sl 2) (sr 1) (t 12.50)" in m
    mon.send("(kill (unum 1) (team Left))")
    with pytest.raises((ConnectionError, OSError)):
        for i in range(5):
            step(a, n=1)
    mon.close()


def test_real_time_mode_paces_at_50hz(server):
    h = server(sync=False, real_time=True)
    c = Client(h.agent_port)
    c.send("(scene rsg/agent/nao/nao_hetero.rsg 0)(init (unum 0) (teamname RT))")
    c.recv()
    t0 = time.monotonic()
    msgs = []
    while time.monotonic() - t0 < 1.0:
        msgs.append(c.recv(timeout_s=1.0))  # no (syn) needed
    assert 30 <= len(msgs) <= 60  # 50 Hz (fewer only if this machine is too slow: backlog dropped)
    span = now_s(msgs[-1]) - now_s(msgs[0])
    assert 0.6 < span < 1.3
    c.close()


# --------------------------------------------------------------------------- CLI
def test_cli_missing_tools_fail_clearly(capsys, monkeypatch):
    import importlib

    from simulator import cli

    real_import = importlib.import_module

    def fake_import(name, *a, **kw):
        if name in ("simulator.replay", "simulator.bench"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *a, **kw)

    monkeypatch.setattr(cli.importlib, "import_module", fake_import)
    assert cli.main(["bench", "--robots", "1", "--seconds", "0.1", "--json"]) == 2
    assert "simulator.bench.run_bench is not available" in capsys.readouterr().err
    assert cli.main(["replay", "x.jsonl", "--json"]) == 2


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_cli_serve_stops_on_signal(sig):
    import os
    import signal
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from simulator.cli import main; sys.exit(main(sys.argv[1:]))",
                             "--agent-port", "0", "--monitor-port", "0"], cwd=root, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(root)})
    try:
        line = proc.stdout.readline()
        m = re.search(r"agent port (\d+), monitor port (\d+)", line)
        assert m, line + proc.stderr.read()
        c, got = join(int(m.group(1)))
        assert any("(unum 1)" in g for g in got)
        proc.send_signal(getattr(signal, sig))
        assert proc.wait(timeout=10) == 0
        c.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_monitor_header_matches_recording(server):
    real = json.loads((TRACES / "monitor_stream_realtime.jsonl").read_text().splitlines()[1])["recv"]
    h = server()
    mon = Client(h.monitor_port)
    header = mon.recv()
    cut = "(RSG 0 1)"
    assert header[:header.index(cut) + len(cut)] == real[:real.index(cut) + len(cut)]
    update = mon.recv(timeout_s=2.0)  # periodic updates follow (every 0.04 s)
    assert update.startswith("((time ") and "(RDS 0 1)" in update
    sexp_parse(header)
    sexp_parse(update)
    mon.close()


def test_trainer_game_control(server):
    h = server(vision_cheats=True)
    c, _ = join(h.agent_port)
    mon = Client(h.monitor_port)
    mon.recv()
    mon.send("(kickOff Left)")
    assert play_mode(step(c, n=2)[-1]) == "KickOff_Left"
    mon.send("(dropBall)")
    assert play_mode(step(c, n=2)[-1]) == "PlayOn"
    mon.send("(repos (unum 1) (team Left))")
    msgs = step(c, n=4)
    x, y, _ = [cheat_pos(m) for m in msgs if cheat_pos(m)][-1]
    assert abs(x + 3.6) < 0.3 and abs(abs(y) - 10.5) < 0.3  # (-0.6 * (7 - unum), +-10.5)
    mon.send("(select (unum 1) (team Left))(agent (pos -7 1 0.6))")  # no unum/team: clears the selected
    msgs = step(c, n=4)
    x2, _, _ = [cheat_pos(m) for m in msgs if cheat_pos(m)][-1]
    assert x2 < x - 2.0
    mon.send("(playMode BeforeKickOff)(agent (unum 1) (team Left) (pos -6 -2 0.5))(ball (pos 5 5 0.042))")
    msgs = step(c, n=4)
    x3, y3, _ = [cheat_pos(m) for m in msgs if cheat_pos(m)][-1]
    assert abs(x3 + 6) < 0.2 and abs(y3 + 2) < 0.2
    ball = re.findall(r"\(ballpos (-?[\d.]+) (-?[\d.]+)", "".join(msgs))[-1]
    assert ball == ("0.00", "0.00")  # BeforeKickOff holds the ball at the centre
    mon.send("(killsim)")
    with pytest.raises((ConnectionError, OSError)):
        for _ in range(10):
            step(c, n=1)
    t0 = time.monotonic()
    while h.running and time.monotonic() - t0 < 5:
        time.sleep(0.05)
    assert not h.running
    mon.close()


def test_mixed_robot_types_in_one_field(server):
    h = server()
    a, _ = join(h.agent_port, team="Mix", robot_type=0)
    b = Client(h.agent_port)
    b.send("(scene rsg/agent/nao/nao_hetero.rsg 4)(init (unum 0) (teamname Mix))(syn)")
    got_a, got_b = [], []
    for i in range(12):
        a.send(keepalive(i) + "(syn)")
        b.send(keepalive(i) + "(rle7 0.5)(syn)")
        got_a.append(a.recv())
        got_b.append(b.recv())
    assert any("(GS (unum 2) (team left)" in m for m in got_b)
    for m in got_a:
        assert predicates(m) == expected_order(0, "(See" in m, forces_of(m))
    for m in got_b:
        assert predicates(m) == expected_order(4, "(See" in m, forces_of(m))
    assert joint_deg(got_b[-1], "rlj7") > joint_deg(got_b[2], "rlj7") + 1.0  # toe joint driven
    a.close()
    b.close()


def test_hear_capacity_and_say_rules(server):
    h = server()
    a, _ = join(h.agent_port, team="T")
    b, _ = join(h.agent_port, team="T")  # meanwhile the server stepped without a ...
    a.send("(syn)")  # ... so a answers again and both catch up; then both are in lock step
    drain(a, 0.2)
    drain(b, 0.2)
    got_a, got_b = [], []
    for i in range(12):
        say = "(say m%d)" % i if i < 10 else "(say %s)" % ("x" * 21)  # 21 chars: dropped
        a.send(keepalive(i) + say + "(syn)")
        b.send(keepalive(i) + "(syn)")
        got_a.append(a.recv())
        got_b.append(b.recv())
    selfs = [m for m in got_a if " self m" in m]
    heard = re.findall(r"\(hear T \d+\.\d\d -?\d+\.\d\d (m\d)\)", "".join(got_b))
    assert len(selfs) == 10  # the speaker always hears itself
    assert 4 <= len(heard) <= 6  # teammate budget: one message every 2 cycles
    assert not any("xxxxx" in m for m in got_a + got_b)
    a.close()
    b.close()
