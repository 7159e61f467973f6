"""The embedded server's monitor stream against the real one (monitor_stream_realtime.jsonl).

Over TCP on the monitor port: the header's static part token for token, the NAO subtree's real
structure and the simulated poses in it, RDS diffs (real syntax, same tree shape as the RSG, every
0.04 s of simulated time), game-state predicates only when changed, a new header when a robot
joins, gets its team or leaves.
"""

from __future__ import annotations

import json
import socket

import numpy as np

from agent.perception import PLAY_MODES
from agent.protocol.sexp import parse as sexp_parse
from test_sim_server import TRACES, Client, join, keepalive, step

REAL = [json.loads(line)["recv"] for line in (TRACES / "monitor_stream_realtime.jsonl").read_text().splitlines()[1:]]
REAL_EMPTY = REAL[0]  # header of a field without robots
REAL_ROBOT = REAL[14]  # header with one type-0 NAO of team "Rec" (left, unum 1)
N_STATIC = 35  # top-level nodes before the ball: lights, field, skybox, goals, walls, flags, 21 empty


# --------------------------------------------------------------------------- helpers
def split(msg: str) -> tuple[list, str, list]:
    """(game-state predicates, "RSG"/"RDS", top-level scene nodes)."""
    top = sexp_parse(msg)
    assert len(top) == 3 and top[1][1:] == ["0", "1"], msg[:200]
    return top[0], top[1][0], top[2]


def kids(nd: list) -> list[list]:
    return [c for c in nd if isinstance(c, list) and c and c[0] == "nd"]


def shape(nd: list) -> tuple:
    return tuple(shape(c) for c in kids(nd))


def strip_slt(x):
    """The tree with every (SLT ...) reduced to its tag."""
    if isinstance(x, list):
        return ["SLT"] if x and x[0] == "SLT" else [strip_slt(c) for c in x]
    return x


def slt(nd: list) -> np.ndarray | None:
    """(4, 4) matrix of a transform node (the SLT is column-major), None when the node has none."""
    s = next((c for c in nd if isinstance(c, list) and c and c[0] == "SLT"), None)
    return None if s is None else np.array([float(v) for v in s[1:]]).reshape(4, 4).T


def recv_all(mon: Client, n: int, timeout_s: float = 2.0) -> list[str]:
    out = []
    for _ in range(n):
        try:
            out.append(mon.recv(timeout_s=timeout_s))
        except socket.timeout:
            break
    return out


def until(mon: Client, pred, limit: int = 200) -> str:
    for _ in range(limit):
        m = mon.recv(timeout_s=5.0)
        if pred(m):
            return m
    raise AssertionError("message not seen")


# --------------------------------------------------------------------------- tests
def test_header_static_part_is_the_real_one(server):
    h = server(sync_timeout_s=30.0)
    mon = Client(h.monitor_port)
    ours = mon.recv()
    mon.close()
    gs, tag, nodes = split(ours)
    rgs, rtag, rnodes = split(REAL_EMPTY)
    assert tag == rtag == "RSG"
    assert gs == rgs  # environment, play modes, (time 0)(half 1)(score_left 0)(score_right 0)(play_mode 0)
    assert [p[0] for p in gs if p[0] == "play_modes"] and gs[15][1:] == list(PLAY_MODES)
    assert nodes[:N_STATIC] == rnodes[:N_STATIC]  # lights, field, goals, walls, flags ... token for token
    assert len(nodes) == len(rnodes) == N_STATIC + 1
    assert strip_slt(nodes[-1]) == strip_slt(rnodes[-1])  # the ball
    assert abs(slt(nodes[-1])[2, 3] - 0.042) < 1e-3
    # text identical up to the ball's transform
    cut = REAL_EMPTY.index("(nd TRF (SLT 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0.04")
    assert ours[:cut] == REAL_EMPTY[:cut]


def test_robot_subtree_structure_and_poses(server):
    h = server(sync_timeout_s=30.0, play_mode="PlayOn")
    mon = Client(h.monitor_port)
    first = mon.recv()
    c, _ = join(h.agent_port, team="Rec")
    msgs = step(c, n=40)  # stands and settles
    assert msgs
    # joining sent new headers: the body, then its team materials
    header = until(mon, lambda m: "(RSG 0 1)" in m and "matLeft" in m)
    assert header.startswith("((FieldLength 30)")
    gs, _, nodes = split(header)
    rgs, _, rnodes = split(REAL_ROBOT)
    assert ["team_left", "Rec"] in gs and ["team_left", "Rec"] in rgs
    assert len(nodes) == len(rnodes) == N_STATIC + 2
    ours, real = nodes[-1], rnodes[-1]
    assert shape(ours) == shape(real) and len(kids(ours)) == 23
    assert strip_slt(ours) == strip_slt(real)  # every mesh name, scale, material, flag and the nesting
    # fixed transforms (robot root, mesh rotations, selection ring) as in the recording
    for a, b in [(ours, real), (kids(ours)[0], kids(real)[0]), (kids(ours)[2], kids(real)[2])]:
        for ka, kb in zip(kids(a), kids(b)):
            if slt(kb) is not None and a is not ours:
                assert np.allclose(slt(ka), slt(kb), atol=1e-6)
    assert np.allclose(slt(ours), np.eye(4))
    meshes = [tok for tok in json.dumps(ours).split('"') if tok.startswith("models/")]
    assert meshes == ["models/naobody0.obj", "models/naohead.obj", "models/rupperarm0.obj", "models/rlowerarm.obj",
                      "models/lupperarm0.obj", "models/llowerarm.obj", "models/rthigh.obj", "models/rshank0.obj",
                      "models/rfoot.obj", "models/lthigh.obj", "models/lshank0.obj", "models/lfoot.obj"]
    # the latest torso transform (header or diff) against the World's torso
    latest = slt(kids(ours)[0])
    for m in recv_all(mon, 100, timeout_s=0.3):
        if "(RDS 0 1)" in m:
            t = slt(kids(split(m)[2][-1])[0])
            latest = t if t is not None else latest
    w = h.server.game.world
    assert np.linalg.norm(latest[:3, 3] - w.torso_pos_m()[0]) < 1e-2
    assert np.abs(latest[:3, :3] - w.torso_rotation()[0]).max() < 2e-2
    assert abs(latest[2, 3] - 0.38) < 0.05  # standing
    c.close()
    # leaving: a new header without the robot
    gone = until(mon, lambda m: "(RSG 0 1)" in m)
    assert len(split(gone)[2]) == N_STATIC + 1
    assert "(RSG 0 1)" in first
    mon.close()


def test_diffs_real_syntax_shape_and_rate(server):
    h = server(sync_timeout_s=30.0, play_mode="PlayOn")
    mon = Client(h.monitor_port)
    c, _ = join(h.agent_port)
    header = until(mon, lambda m: "(RSG 0 1)" in m and "matLeft" in m)
    n_cycles = 40
    for i in range(n_cycles):
        cmd = "(rae1 -3)(lae1 -3)" if i < 20 else "(rae1 3)(lae1 3)"  # swing the arms: transforms change
        step(c, cmd=cmd + keepalive(i), n=1)
    diffs = recv_all(mon, n_cycles, timeout_s=0.5)
    assert all(d.startswith("((time ") and "(RDS 0 1)(" in d for d in diffs), diffs[0][:100]
    _, _, full = split(header)
    times = []
    moved = 0
    for d in diffs:
        gs, tag, nodes = split(d)
        assert tag == "RDS"
        assert [p[0] for p in gs] == ["time"]  # nothing else changed: only the time
        times.append(float(gs[0][1]))
        assert [shape(n) for n in nodes] == [shape(n) for n in full]
        # real diff syntax: no type on transforms/lights, mesh kind only, never a load/material
        assert "TRF" not in d and "Light" not in d and "(load" not in d and "resetMaterials" not in d
        assert d[d.index("(RDS 0 1)"):].startswith("(RDS 0 1)((nd(nd))(nd(nd))(nd(nd StaticMesh")
        moved += sum(slt(p) is not None for p in kids(nodes[-1]))
    assert moved > 10  # the arms' transforms were re-sent
    # every 0.04 s of simulated time, i.e. every 2nd cycle
    assert len(diffs) >= n_cycles // 2 - 2
    assert np.allclose(np.diff(times), 0.04, atol=1e-4), times
    # only the first diff after a mesh appears carries (setVisible ...)
    assert "(setVisible" not in diffs[-1]
    c.close()
    mon.close()


def test_game_state_predicates_only_when_changed(server):
    h = server(sync_timeout_s=30.0)
    mon = Client(h.monitor_port)
    gs, _, _ = split(mon.recv())
    assert ["play_mode", "0"] in gs
    c, _ = join(h.agent_port)
    until(mon, lambda m: "(RSG 0 1)" in m and "matLeft" in m)
    mon.send("(playMode PlayOn)(score (left 2) (right 1))")
    seen = []
    for i in range(12):
        step(c, n=1)
    for m in recv_all(mon, 20, timeout_s=0.3):
        seen.append(split(m)[0])
    changed = [p for g in seen for p in g if p[0] != "time"]
    assert changed == [["score_left", "2"], ["score_right", "1"], ["play_mode", str(PLAY_MODES.index("PlayOn"))]]
    mon.send("(reqfullstate)")
    step(c, n=4)
    again = until(mon, lambda m: "(RSG 0 1)" in m, limit=10)
    gs = split(again)[0]
    assert ["team_left", "Rec"] in gs and ["score_left", "2"] in gs and ["half", "1"] in gs
    c.close()
    mon.close()
