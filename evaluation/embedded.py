"""Episodes of the paper's test protocols on the embedded simulator, one batch at a time.

The policy is driven through ``training.envs`` (``SprintEnv`` / ``StopEnv``: the agent's
world model, observation and indirect control in the loop, real timing). The env's own
training terminations are switched off (fall height -inf, finish +inf, success never,
time limits beyond the protocol's) so no robot is auto-reset inside a batch: all robots
of a batch start together and every episode ends by the evaluation's rules, read from
the per-cycle ground truth (``evaluation.recorder``) with the one fall rule
(``evaluation.metrics.is_fallen``). Robots whose episode ended keep being simulated until
the batch ends; their samples after the end are cut off.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from agent.worldmodel.rotation import forward_lean_deg
from evaluation import metrics as M
from evaluation.policy import BatchPolicy
from evaluation.recorder import CycleRecorder
from simulator.physics_config import CYCLE_S

if TYPE_CHECKING:
    from training.config import RandomizationConfig

log = logging.getLogger(__name__)

#: Paper §3.5 sprint start and finish (torso x), m.
PAPER_START_X_M = -14.0
PAPER_FINISH_X_M = 14.0
MAGMA_BALL_M = (14.5, 0.0, 0.042)
#: Longest a magma run can take: 4 s waiting for the start line + 20 s + one cycle.
MAGMA_MAX_S = M.MAGMA_WAIT_S + M.MAGMA_RUN_S + 2 * CYCLE_S


@dataclass(frozen=True)
class SprintProtocol:
    """One way of running sprint episodes: where they start and when they end.

    ``kind`` "paper": start (-14, 0), end at torso x > 14 m, a fall, or ``max_time_s``.
    ``kind`` "magma": start (-13.5, 0), ball at (14.5, 0), end when the magmaChallenge
    referee would (fall, x >= 14.5, or 20 s after its clock started).
    """

    kind: str
    start_x_m: float
    max_time_s: float

    @staticmethod
    def paper(max_time_s: float = 20.0) -> "SprintProtocol":
        return SprintProtocol("paper", PAPER_START_X_M, max_time_s)

    @staticmethod
    def magma() -> "SprintProtocol":
        return SprintProtocol("magma", M.MAGMA_BEAM_X_M, MAGMA_MAX_S)


@dataclass
class Episode:
    """One robot's trajectory (samples every 20 ms from the placement) and how it ended.

    ``handover`` is the sample index where the stop policy took over (stop episodes; 0
    otherwise); ``success`` the env's stop-success test; ``early_handover`` the env handed
    over a robot that had not yet run the full extent (its preludes kept falling);
    ``handover_obs`` the stop policy's first observation and ``handover_lean_deg`` the
    world model's forward lean of the torso then (deg, + = leaning forward; stop episodes).
    """

    t_s: np.ndarray
    xyz_m: np.ndarray
    up_z: np.ndarray
    yaw_deg: np.ndarray
    feet_contact: np.ndarray
    fell: bool
    end_reason: str
    handover: int = 0
    success: bool = False
    early_handover: bool = False
    handover_obs: np.ndarray | None = None
    handover_lean_deg: float = float("nan")
    handover_acc_y_mps2: float = float("nan")  # the accelerometer's forward (torso y) specific force then (m/s^2)
    steps: "StepLog | None" = None


@dataclass
class StepLog:
    """What one robot's policy saw and did, every policy step, with the ground truth beside it.

    ``sample`` (S,) index into the episode's samples at which observation ``obs`` (S, D)
    was read and ``action`` (S, A) chosen; ``est_heading_deg`` (S,), ``est_xy_m`` (S, 2) and
    ``est_rot`` (S, 3, 3) the world model's heading, position and torso rotation then;
    ``torso_rot`` (T, 3, 3) the true torso -> world rotation of every sample;
    ``cal_offset_m`` (3,) the robot's fixed vision calibration error.
    """

    sample: np.ndarray
    obs: np.ndarray
    action: np.ndarray
    est_heading_deg: np.ndarray
    est_xy_m: np.ndarray
    est_rot: np.ndarray
    torso_rot: np.ndarray
    cal_offset_m: np.ndarray


#: The per-step columns of ``StepLog``, in its field order (the rest are per sample / per robot).
_STEP_COLS = ("sample", "obs", "action", "est_heading_deg", "est_xy_m", "est_rot")


def _sprint_end_index(t: np.ndarray, xyz: np.ndarray, up: np.ndarray, proto: SprintProtocol) -> tuple[int, str]:
    """(last sample index, reason) of one robot's episode: samples ``t`` (s from its start),
    torso ``xyz`` (m) and up-vector z ``up``."""
    x, z = xyz[:, 0], xyz[:, 2]
    fall = M.first_fall_index(z, up)
    if proto.kind == "paper":
        fin = np.flatnonzero(x > PAPER_FINISH_X_M)
        cand = [(int(fin[0]), "finish")] if fin.size else []
    else:
        fin = np.flatnonzero(x >= M.MAGMA_FINISH_X_M)
        cand = [(int(fin[0]), "finish")] if fin.size else []
    if fall >= 0:
        cand.append((fall, "fall"))
    late = np.flatnonzero(t >= proto.max_time_s - 1e-9)
    if late.size:
        cand.append((int(late[0]), "time"))
    if not cand:
        return t.size - 1, "data"
    return min(cand)


def _batch_done(xyz: np.ndarray, up: np.ndarray, t_s: float, proto: SprintProtocol, done: np.ndarray) -> np.ndarray:
    fin_x = PAPER_FINISH_X_M if proto.kind == "paper" else M.MAGMA_FINISH_X_M
    now = M.is_fallen(xyz[:, 2], up) | (xyz[:, 0] >= fin_x)
    if t_s >= proto.max_time_s - 1e-9:
        now[:] = True
    return done | now


def run_sprint_batch(policy: BatchPolicy, n: int, seed: int, proto: SprintProtocol, rand: "RandomizationConfig | None" = None,
                     start_mode: str = "placed", keep_steps: bool = False) -> list[Episode]:
    """``n`` sprint episodes of ``proto`` in one batched env, all started together
    (``rand``: domain randomisation of the robots, default none = the official setup).

    ``start_mode`` "placed" (the paper's, what training uses by default): placed at rest in
    the sprint start pose. "keyframe": as the agent starts in a match -- placed standing in
    the zero pose, crouched into the start pose by the runtime's own ``sprint_pose``
    behaviour (``SprintConfig.start_mode``); the episode (its samples, clock and start
    position) begins at the hand-over to the policy, so both modes score alike.
    ``keep_steps``: every episode also keeps its ``StepLog`` (``Episode.steps``).
    """
    from training.config import RandomizationConfig, SprintConfig
    from training.envs import SprintEnv

    meta = policy.metadata
    cfg = SprintConfig(start_x_m=proto.start_x_m, fall_z_m=-math.inf, finish_x_m=math.inf, time_limit_s=proto.max_time_s + 10.0,
                       start_mode=start_mode)
    env = SprintEnv(meta.robot_type, n, seed, cfg, rand or RandomizationConfig())
    env.sim.orientation_bias_deg = meta.orientation_bias_deg
    if proto.kind == "magma":
        env.sim.world.place_ball(MAGMA_BALL_M)
    rec = CycleRecorder(env.sim.world, {"torso_rot": lambda w: w.torso_rotation()} if keep_steps else None)
    rec.start()
    obs = env.reset(seed=seed)
    first, t_first = rec.n_samples - 1, rec.latest()[2]  # the hand-over sample and time (placed: the placement, 0, 0.0)
    keyframe = env.keyframe_start
    robots = np.asarray(env.slot_robot).copy() if keyframe else np.arange(n)  # slot i drives world robot robots[i]
    early = np.asarray(env.early).copy() if keyframe else np.zeros(n, bool)
    done = np.zeros(n, bool)
    log_cols: dict[str, list[np.ndarray]] = {k: [] for k in _STEP_COLS}
    while not done.all():
        action = policy(obs)
        if keep_steps:
            st = env.sim.state
            for k, v in (("sample", np.full(n, rec.n_samples - 1 - first)), ("obs", obs), ("action", action),
                         ("est_heading_deg", st.heading_deg[robots]), ("est_xy_m", st.pos_xy_m[robots]),
                         ("est_rot", st.torso_rot[robots])):
                log_cols[k].append(np.array(v, copy=True))
        obs = env.step(action)[0]
        xyz, up, t = rec.latest()
        done = _batch_done(xyz[robots], up[robots], t - t_first, proto, done)
    rec.detach()
    data = rec.snapshot()
    logs = {k: np.stack(v, axis=1) for k, v in log_cols.items()} if keep_steps else {}  # (n, S, ...)
    out = []
    for i, r in enumerate(robots):
        d = data.robot(int(r), first)
        t_s = d["t_s"] - d["t_s"][0]
        end, reason = _sprint_end_index(t_s, d["xyz_m"], d["up_z"], proto)
        k = slice(0, end + 1)
        steps = None
        if keep_steps:
            s = logs["sample"][i] <= end
            steps = StepLog(*(logs[c][i][s] for c in _STEP_COLS),
                            torso_rot=data.extra["torso_rot"][first:, r][k], cal_offset_m=env.sim.world.cal_offset_m[r].copy())
        out.append(Episode(t_s[k], d["xyz_m"][k], d["up_z"][k], d["yaw_deg"][k], d["feet_contact"][k], reason == "fall", reason,
                           early_handover=bool(early[i]), steps=steps))
    env.close()
    return out


def run_stop_batch(sprint: BatchPolicy, stop: BatchPolicy, n: int, seed: int, extent_s: float,
                   rand: "RandomizationConfig | None" = None, time_limit_s: float | None = None) -> list[Episode]:
    """``n`` stop episodes: sprint for ``extent_s`` (inside ``StopEnv.reset``), then the stop policy.

    A stop phase ends at the env's success test (stable ``stable_for_s``), a fall, or the
    StopConfig time limit (6 s).
    """
    from training.config import RandomizationConfig, StopConfig
    from training.envs import STEP_S, StopEnv

    base = StopConfig(sprint_model=str(sprint.path))
    limit_s = base.time_limit_s if time_limit_s is None else time_limit_s
    needed = int(round(base.stable_for_s / STEP_S))
    cfg = replace(base, run_min_s=extent_s, run_max_s=extent_s, fall_z_m=-math.inf, stable_for_s=1e9,
                  time_limit_s=limit_s + 10.0)
    env = StopEnv(stop.metadata.robot_type, n, seed, cfg, rand or RandomizationConfig(), sprint_policy=sprint)
    rec = CycleRecorder(env.sim.world)
    rec.start()
    env.sim.orientation_bias_deg = stop.metadata.orientation_bias_deg  # the preludes use the sprint's own
    obs = env.reset(seed=seed)
    handover = rec.n_samples - 1
    slot_robot = np.asarray(env.slot_robot).copy()  # the world holds n + pool robots; slot i drives this one
    early = np.asarray(getattr(env, "early", np.zeros(n, bool))).copy()
    obs0 = np.asarray(obs).copy()
    lean0 = forward_lean_deg(env.sim.state.torso_rot[slot_robot])
    acc_y0 = np.asarray(env.sim.state.acc_mps2)[slot_robot, 1].copy()
    max_steps = int(round(limit_s / STEP_S))
    done = np.zeros(n, bool)
    success = np.zeros(n, bool)
    end_sample = np.full(n, -1)
    fell_any = np.zeros(n, bool)
    handover_fell = np.zeros(n, bool)
    d0 = rec.snapshot()
    for i, r in enumerate(slot_robot):  # fell while sprinting: the stop phase is empty
        if M.first_fall_index(d0.torso_xyz_m[:, r, 2], d0.up_z[:, r]) >= 0:
            handover_fell[i] = fell_any[i] = done[i] = True
            end_sample[i] = handover
    steps = 0
    while not done.all() and steps < max_steps:
        obs = env.step(stop(obs))[0]
        steps += 1
        xyz, up, _ = rec.latest()
        fallen = M.is_fallen(xyz[slot_robot, 2], up[slot_robot]) & ~done
        ok = (np.asarray(env.stable_steps) >= needed) & ~done & ~fallen
        fell_any |= fallen
        success |= ok
        newly = fallen | ok
        end_sample[newly] = rec.n_samples - 1
        done |= newly
    end_sample[end_sample < 0] = rec.n_samples - 1
    rec.detach()
    data = rec.snapshot()
    out = []
    for i, r in enumerate(slot_robot):
        if fell_any[i] and not handover_fell[i]:  # the exact cycle (the loop looks every 3rd)
            k = M.first_fall_index(data.torso_xyz_m[handover:, r, 2], data.up_z[handover:, r])
            end_sample[i] = handover + k if k >= 0 else end_sample[i]
        d = data.robot(int(r), 0, int(end_sample[i]) + 1)
        reason = "fall" if fell_any[i] else ("success" if success[i] else "time")
        out.append(Episode(d["t_s"], d["xyz_m"], d["up_z"], d["yaw_deg"], d["feet_contact"], bool(fell_any[i]), reason,
                           handover=handover, success=bool(success[i]), early_handover=bool(early[i]),
                           handover_obs=obs0[i], handover_lean_deg=float(lean0[i]),
                           handover_acc_y_mps2=float(acc_y0[i])))
    env.close()
    return out
