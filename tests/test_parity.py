"""Observation parity: the batched training env vs an agent over TCP against agent-sim.

Same seed, same placement (PlayOn, (-14, 0) facing +x, sprint start pose, at rest), same
action sequence: the agent's observations must equal the env's to float32 precision for
every policy step. Both paths run the same code: ``simulator.placement.place_standing``
(the env's reset and the server's training placement, which also clears the motors'
compliance compensation), the World's per-robot noise stream restarted from the seed, a
vision cycle at the placement, the one-cycle action delay, joint speeds rounded as the
command text rounds them, and the World's drag taken from fresh body poses at every step
(``World.step``), whoever read poses in between.

The agent side reads as ``agent.runtime.run`` does in sync mode: the newest of the queued
messages (the server runs ahead during its sync warm-up, §3.3), so after the warm-up it is
in lock-step and the placement requested between two messages lands on a known cycle
(``simulator.game.Game.arm_training_placements``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np
import pytest

from agent.action import TargetHold
from agent.observation import build_observation, observation_layout
from agent.perception import PerceptionBatch
from agent.robot import nao
from agent.worldmodel import WorldModel
from behaviors.keyframe import SPRINT_START_POSE

log = logging.getLogger(__name__)

SEED = 3
POLICY_STEPS = 60
#: float32 precision (the paths are bit-identical today; quantised fields would differ by >= 0.01)
RTOL, ATOL = 1e-6, 1e-5
START = (-14.0, 0.0, 0.0)  # x m, y m, facing deg
BALL_M = (0.0, 8.0, 0.042)  # training.envs.BALL_OUT_OF_THE_WAY_M


def _actions(robot_type: int, steps: int) -> np.ndarray:
    """A fixed action sequence (steps, B) float32: the start pose plus slow joint waves (no fall)."""
    from training.envs import _pose

    robot = nao(robot_type)
    body = np.array([robot.joint_names.index(j) for j in robot.body_joint_names])
    lo = np.array([robot.joint(n).min_deg for n in robot.body_joint_names])
    hi = np.array([robot.joint(n).max_deg for n in robot.body_joint_names])
    pose = _pose(robot_type, SPRINT_START_POSE)[body]
    t = np.arange(steps)[:, None]
    phase = np.arange(body.size)[None, :]
    target = pose + 2.0 * np.sin(2 * np.pi * t / 17.0 + phase)
    # float32 like a policy's output (the env's action space); both paths get these values
    return np.clip(2.0 * (target - lo) / (hi - lo) - 1.0, -1.0, 1.0).astype(np.float32)


def batched_observations(actions: np.ndarray) -> np.ndarray:
    from training.config import RandomizationConfig, SprintConfig
    from training.envs import SprintEnv

    env = SprintEnv(0, 1, seed=SEED, cfg=SprintConfig(), rand=RandomizationConfig())
    out = [env.reset()[0]]
    for x in actions:
        obs, _, term, trunc, _ = env.step(x[None])
        assert not (term[0] or trunc[0]), "the fixed action sequence must not end the episode"
        out.append(obs[0])
    return np.array(out)


#: Time for the server to run out its sync warm-up and block on the agent's ``(syn)``.
SETTLE_S = 0.3


def _settle_into_lock_step(conn, zeros: str) -> str:
    """After init (which leaves its last message unanswered): let the server run its sync
    warm-up cycles (§3.3: it does not wait for a new agent then) until it blocks on our
    ``(syn)``, take every queued message and answer only the newest, as ``agent.runtime.run`` does in sync mode. From then on the server sends
    M_{n+1} only after our reply to M_n: lock-step. Returns the next message."""
    time.sleep(SETTLE_S)
    conn.drain()  # possibly none: the server may wait for the reply to init's last message
    conn.send(zeros)
    return conn.receive(timeout_s=30.0)


def _receive_one(conn) -> str:
    """The next message the way ``agent.runtime.run`` reads it (newest of the queued ones);
    in lock-step that is exactly one."""
    messages = conn.receive_latest(timeout_s=30.0)
    assert len(messages) == 1, f"not in lock-step: {len(messages)} messages queued"
    return messages[0]


def tcp_observations(actions: np.ndarray) -> np.ndarray:
    from agent.connection import AgentConnection
    from agent.protocol import parse_perception
    from agent.runtime import format_commands, init_player
    from simulator.game import TrainingPlacement
    from simulator.server import start_server
    from training.envs import _pose

    robot = nao(0)
    zeros = format_commands(robot.effector_names, np.zeros(len(robot.joint_names)))
    wm = WorldModel(robot)
    hold = TargetHold(robot, 1, hold_cycles=3)
    pose = _pose(0, SPRINT_START_POSE)
    body = np.array([robot.joint_names.index(j) for j in robot.body_joint_names])
    with start_server(seed=SEED, play_mode="PlayOn", sync=True, sync_timeout_s=30.0) as server:
        conn = AgentConnection("127.0.0.1", server.agent_port, sync=True, retries=5)
        try:
            robot, init = init_player(conn, 0, 1, "Parity")
            _settle_into_lock_step(conn, zeros)  # M_j
            # requested before the reply to M_j: armed in the cycle that reply releases and
            # applied after its step, so M_{j+2} is the placement message (Game docstring)
            server.server.game.request_training_placement(TrainingPlacement(
                unum=init.unum, side=init.side, x_m=START[0], y_m=START[1], facing_deg=START[2],
                pose_deg=tuple(pose), ball_pos_m=BALL_M))
            conn.send(zeros)
            _receive_one(conn)  # M_{j+1}: its reply drives the first step after the placement
            conn.send(zeros)  # (the env's zeroed reply history)
            text = _receive_one(conn)
            assert "(See" in text, "the placement message must be a vision cycle"
            state = wm.update(wm.initial_state(1), PerceptionBatch.from_perceptions([parse_perception(text)], robot))
            hold.targets_deg[0] = pose[body]
            hold.has_targets[0] = True

            def obs(counter: int) -> np.ndarray:
                s = replace(state, counter=np.array([counter], np.int32), target_heading_deg=np.zeros(1))
                return build_observation(s, robot)[0]

            out = [obs(0)]
            for k, x in enumerate(actions):
                hold.set_action(x[None].astype(np.float64))  # as SimBatch.step_policy takes it
                for _ in range(3):
                    conn.send(format_commands(robot.effector_names, hold.command(state.joint_deg)[0]))
                    text = _receive_one(conn)
                    state = wm.update(state, PerceptionBatch.from_perceptions([parse_perception(text)], robot))
                out.append(obs(k + 1))
        finally:
            conn.close()
    return np.array(out)


def field_differences(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Max |a - b| per observation field over all steps."""
    names = [n for n, _ in observation_layout(nao(0))]
    d = np.abs(a.astype(np.float64) - b.astype(np.float64)).max(axis=0)
    return dict(zip(names, d.tolist()))


def test_batched_env_and_tcp_agent_see_the_same_observations():
    pytest.importorskip("mujoco")
    actions = _actions(0, POLICY_STEPS)
    batched = batched_observations(actions)
    tcp = tcp_observations(actions)
    assert batched.shape == tcp.shape == (POLICY_STEPS + 1, len(observation_layout(nao(0))))
    diff = field_differences(batched, tcp)
    worst = sorted(diff.items(), key=lambda kv: -kv[1])[:10]
    log.info("max |batched - tcp| per field (worst 10): %s", worst)
    close = np.isclose(tcp, batched, rtol=RTOL, atol=ATOL)
    first_bad = int(np.argmin(close.all(axis=1))) if not close.all() else -1
    np.testing.assert_allclose(tcp, batched, rtol=RTOL, atol=ATOL,
                               err_msg=f"observations differ from policy step {first_bad} on; worst fields {worst}")
