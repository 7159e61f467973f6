"""Behaviours and the control loop against the real embedded simulator (TCP, sync mode)."""

from __future__ import annotations

import numpy as np
import pytest

from agent.cli import start_embedded_server
from agent.connection import AgentConnection, TrainerConnection
from agent.runtime import build_loop, init_player, run
from behaviors.keyframe import SPRINT_START_POSE, pose_vector


@pytest.fixture(scope="module")
def server():
    pytest.importorskip("mujoco")
    handle = start_embedded_server(sync=True)
    yield handle
    handle.stop()


def test_sprint_pose_is_reached_in_the_simulator(server):
    conn = AgentConnection("127.0.0.1", server.agent_port, sync=True, retries=5)
    trainer = TrainerConnection("127.0.0.1", server.monitor_port, retries=5)
    try:
        robot, init = init_player(conn, 0, 1, "KeyframeTest")
        loop = build_loop(robot, init, behavior="sprint_pose")

        def hook(cycle):
            if cycle < 5:
                trainer.place_agent(init.unum, init.side, -14.0, 0.0, 0.0)
            if cycle == 0:
                trainer.play_mode("PlayOn")

        summary = run(conn, loop, seconds=3.0, first_message=init.first_message, behavior="sprint_pose",
                      before_reply=hook)
    finally:
        trainer.close()
        conn.close()
    target = pose_vector(robot, SPRINT_START_POSE)
    body = ~np.isnan(target)
    err = np.abs(loop.state.joint_deg[0][body] - target[body])
    assert err.max() < 3.0, dict(zip(np.array(robot.joint_names)[body], err.round(1)))
    assert summary.falls == 0 and summary.missed_cycles == 0 and summary.cycles >= 100
    assert "sprint_pose" in summary.behaviors_run


def test_sync_agent_answering_the_newest_message_is_in_lock_step_after_the_warm_up(server):
    """The server counts a new agent as synced for its first cycles (§3.3) and runs ahead of a
    late one; answering only the newest queued message (``receive_latest``, as ``run`` does
    in sync mode too) leaves nothing queued afterwards: one message per reply, 0.02 s apart."""
    import time

    from agent.connection import message_time_s

    conn = AgentConnection("127.0.0.1", server.agent_port, sync=True, retries=5)
    try:
        init_player(conn, 0, 2, "LockStep")
        time.sleep(0.3)  # late during the warm-up: the server sends on without waiting
        conn.drain()
        conn.send("")
        times = []
        for _ in range(10):
            batch = conn.receive_latest(timeout_s=10.0)
            assert len(batch) == 1, f"{len(batch)} messages queued: not in lock-step"
            times.append(message_time_s(batch[0]))
            conn.send("")
    finally:
        conn.close()
    assert np.allclose(np.diff(times), 0.02, atol=0.011)  # times are printed with 2 decimals
