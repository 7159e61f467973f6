"""Every domain-randomisation field changes what the robots do or perceive (same seed, vs none)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from training.config import RandomizationConfig, SprintConfig  # noqa: E402
from training.envs import SprintEnv  # noqa: E402

CASES = {
    "mass_scale": 0.1,
    "com_offset_m": 0.02,
    "joint_offset_deg": 2.0,
    "friction_scale": 0.5,
    "motor_torque_scale": 0.5,
    "motor_speed_scale": 0.5,
    "sensor_noise": 3.0,
    "extra_latency_cycles": 2,
    "vision_drop_prob": 0.5,
    "beam_noise": True,
    "heading_deg": 20.0,
}


def _rollout(rand: RandomizationConfig, steps: int = 12) -> tuple[np.ndarray, np.ndarray]:
    env = SprintEnv(0, 4, 0, SprintConfig(), rand)
    obs = [env.reset(seed=0)]
    act = np.random.default_rng(1).uniform(-1, 1, (steps, 4, env.action_space.shape[0])).astype(np.float32)
    for a in act:
        obs.append(env.step(a)[0])
    return np.array(obs), env.sim.world.torso_pos_m().copy()


@pytest.fixture(scope="module")
def baseline():
    return _rollout(RandomizationConfig())


@pytest.mark.parametrize("field", sorted(CASES))
def test_field_has_an_effect(field, baseline):
    obs, pos = _rollout(RandomizationConfig(**{field: CASES[field]}))
    obs0, pos0 = baseline
    assert np.isfinite(obs).all()
    assert not np.array_equal(obs, obs0), f"{field} changed no observation"
    physical = field not in ("joint_offset_deg", "sensor_noise", "vision_drop_prob")
    if physical:  # it moves the robots, not only their readings
        assert np.abs(pos - pos0).max() > 1e-4, f"{field} did not change the motion"


def test_com_offset_moves_the_inertial_frame():
    env = SprintEnv(0, 2, 0, SprintConfig(), RandomizationConfig(com_offset_m=0.02))
    env.reset(seed=0)
    w = env.sim.world
    b = np.array(env.sim._bodies[0])
    assert np.abs(w.data.xipos[b] - w.data.xpos[b]).max() > 1e-3
