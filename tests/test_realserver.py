"""Against the real rcssserver3d, when its binary is on PATH (skipped otherwise).

The real server ends on SIGINT, not SIGTERM (shared/traces/README.md).
"""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import time

import pytest

from agent.connection import AgentConnection
from agent.protocol import init_command, joint_speed_command, parse_perception, scene_command
from agent.robot import nao

pytestmark = [
    pytest.mark.realserver,
    pytest.mark.skipif(shutil.which("rcssserver3d") is None, reason="rcssserver3d binary not on PATH"),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def real_server():
    agent_port, monitor_port = _free_port(), _free_port()
    proc = subprocess.Popen(
        ["rcssserver3d", "--agent-port", str(agent_port), "--server-port", str(monitor_port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", agent_port), timeout=0.5).close()
            break
        except OSError:
            time.sleep(0.2)
    else:
        proc.send_signal(signal.SIGINT)
        pytest.fail("rcssserver3d did not open its agent port")
    yield agent_port, monitor_port
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.mark.parametrize("robot_type", [0, 4])
def test_real_server_init_and_parse(real_server, robot_type):
    agent_port, _ = real_server
    robot = nao(robot_type)
    with AgentConnection("127.0.0.1", agent_port, sync=False) as conn:
        result = conn.init(scene_command(robot), init_command(0, "RealTest"))
        assert result.side == "left" and 1 <= result.unum <= 11
        speeds = [0.0] * len(robot.effector_names)
        for k in range(30):
            msg = parse_perception(conn.receive(timeout_s=5.0))
            assert list(msg.joints_deg) == list(robot.joint_names)
            speeds[0] = 0.01 if k % 2 else -0.01  # keep-alive: a motionless robot freezes
            conn.send(joint_speed_command(robot.effector_names, speeds))
