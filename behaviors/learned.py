"""The learned behaviours ``sprint`` and ``stop`` (paper §3): an ONNX policy per robot type.

Control (paper §3.3): the policy acts when vision arrives (every 3rd cycle), its output
x in [-1, 1] maps to target angles ``(x + 1)(b - a)/2 + a`` over each body joint's range
[a, b]; the targets are held and each cycle the speed is ``(target - angle)/k`` deg per
cycle, clipped to +-7.03 deg per cycle, sent as rad/s. The observation comes from
``ctx.observation(counter=..., orientation_bias_deg=...)`` built by the runtime;
``counter`` is the number of policy steps since the behaviour started.

Models: ``models/<name>_type<T>.onnx``; building the behaviour raises ``ModelError``
when the model is missing or made for something else, or when the z-predictor its
metadata names (``zpredictor``, a file in the model's folder) is missing or corrupt.
``z_predictor`` is then the predictor the world model must use (None: leg kinematics).
"""

from __future__ import annotations

import numpy as np

from agent.action import speeds_from_targets, targets_from_action
from agent.policy.onnx_policy import OnnxPolicy, load_policy, model_path
from agent.policy.zpredictor import load_policy_zpredictor
from agent.worldmodel.zpredictor import ZPredictor
from behaviors.base import (MAX_STEP_DEG, Behavior, BehaviorContext, BuildOptions,
                            MotorCommand, p_control_rad_s)
from behaviors.keyframe import SPRINT_START_POSE, pose_vector
from behaviors.registry import BehaviorSpec

#: Stop's final pose (paper §3.5): the sprint start pose with the arms lowered (hanging straight).
STOP_POSE: dict[str, float] = {**SPRINT_START_POSE, "raj3": 0.0, "laj3": 0.0}

class LearnedBehavior(Behavior):
    """Run an ONNX policy on the body joints; the head is left to the head layer."""

    acts_on_vision = True  # the scheduler starts it on a vision cycle (agent.scheduler)

    def __init__(self, options: BuildOptions, policy: OnnxPolicy | None = None) -> None:
        self.robot = options.robot
        if policy is None:
            path = model_path(self.name, self.robot.robot_type, options.models_dir)
            policy = load_policy(path, self.robot, behavior=self.name)
        self.policy = policy
        meta = policy.metadata
        self.z_predictor: ZPredictor | None = load_policy_zpredictor(meta, policy.path, self.robot)
        self.k = meta.k
        self.period = max(1, meta.action_period_cycles)
        self._body_idx = np.array([self.robot.joint_index(n) for n in meta.joint_order])
        self.reset()

    def reset(self) -> None:
        self.counter = 0  # policy steps since the start
        self._last_act_cycle = -(10**9)
        self._target_deg: np.ndarray | None = None

    def _act_now(self, ctx: BehaviorContext) -> bool:
        """On vision cycles; after a missed vision, once ``period`` server cycles have passed."""
        since = ctx.cycle - self._last_act_cycle
        return self._target_deg is None or (ctx.vision and since >= 1) or since >= self.period

    def policy_targets_deg(self, ctx: BehaviorContext) -> np.ndarray:
        """The held body-joint targets, refreshed from the policy on a control cycle."""
        if self._act_now(ctx):
            if ctx.observation is None:
                raise RuntimeError(f"{self.name}: no observation builder in the context")
            obs = ctx.observation(counter=self.counter, orientation_bias_deg=self.policy.metadata.orientation_bias_deg)
            x = self.policy.act(obs)
            self._target_deg = targets_from_action(x[None], self.robot)[0]
            self.counter += 1
            self._last_act_cycle = ctx.cycle
        assert self._target_deg is not None
        return self._target_deg

    def step(self, ctx: BehaviorContext) -> MotorCommand:
        target = self.policy_targets_deg(ctx)
        out = MotorCommand.idle(len(self.robot.joint_names))
        out.speed_rad_s[self._body_idx] = speeds_from_targets(target[None], ctx.joint_deg[self._body_idx][None], self.robot, self.k)[0]
        return out

class Sprint(LearnedBehavior):
    """Learned sprint from the crouched start pose (continuous: the scheduler hands over to stop)."""

    name = "sprint"

class Stop(LearnedBehavior):
    """Learned stop; after 1 s a weighted average pulls the joints into the stop pose (paper §3.5)."""

    name = "stop"
    blend_start_cycles = 50
    blend_cycles = 50
    tolerance_deg = 5.0
    still_dps = 30.0
    timeout_cycles = 250

    def __init__(self, options: BuildOptions, policy: OnnxPolicy | None = None) -> None:
        super().__init__(options, policy)
        self._pose_deg = pose_vector(self.robot, STOP_POSE)

    def reset(self) -> None:
        super().reset()
        self._cycles = 0

    def step(self, ctx: BehaviorContext) -> MotorCommand:
        out = super().step(ctx)
        w = min(1.0, max(0.0, (self._cycles - self.blend_start_cycles) / self.blend_cycles))
        self._cycles += 1
        if w > 0.0:
            body = self._body_idx
            pose_speed = p_control_rad_s(self._pose_deg[body], ctx.joint_deg[body], self.k, MAX_STEP_DEG)
            out.speed_rad_s[body] = (1.0 - w) * out.speed_rad_s[body] + w * pose_speed
        return out

    def is_finished(self, ctx: BehaviorContext) -> bool:
        if self._cycles >= self.timeout_cycles:
            return True
        if self._cycles < self.blend_start_cycles + self.blend_cycles:
            return False
        body = self._body_idx
        err = float(np.max(np.abs(self._pose_deg[body] - ctx.joint_deg[body])))
        return err <= self.tolerance_deg and float(np.max(np.abs(ctx.gyro_dps))) <= self.still_dps

def provide_behaviors() -> list[BehaviorSpec]:
    """This module's behaviours for ``behaviors.registry``: the learned sprint and stop."""
    return [
        BehaviorSpec("sprint", Sprint, Sprint.__doc__ or "", __name__, learned=True),
        BehaviorSpec("stop", Stop, Stop.__doc__ or "", __name__, learned=True),
    ]
