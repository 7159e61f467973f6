"""The learned torso-height predictor of paper §3.2: feature selection + least squares.

Pipeline (``collect`` then ``fit``):

1. **Collect** states with the ground-truth torso height from the simulator
   (``collect``): N robots in ``training.simloop.SimBatch`` (agent world model in the
   loop) doing standing, crouching, running (a sprint policy, if given) and random /
   falling motions. Each sample is exactly the ``ZFeatures`` the world model hands its
   z-predictor in that cycle, plus the simulator's torso z and a phase label.
2. **Candidates**: base variables (body joints, tilt = world-up in the torso frame,
   gyro, accelerometer, per-foot contact/point/force, and the leg-kinematics estimate
   ``LegKinematicsZ``) and all pairwise products (feature crosses) of the
   ``cross_top`` base variables best correlated with the target.
3. **Filter** to the ``keep`` candidates with the highest |correlation| with the
   target. The target is the residual of the leg-kinematics estimate (which enters the
   model with coefficient 1): that estimate is exact whenever a sole rests flat on the
   ground, so the regression only has to learn flight and falls.
4. **Stepwise AIC** (forward additions, then backward removals while one lowers
   AIC = n ln(RSS/n) + 2k, n = *effective* samples, see ``stepwise_aic``), at most
   ``max_features``.
5. **Least squares** on the selected features, refined by IRLS towards least absolute
   error; saved as JSON (``agent.worldmodel.zpredictor.LinearZPredictor``: the runtime's
   numpy-only evaluator, imported here, not copied).

Phases (ground truth): *falling* = torso tilt > 25 deg; *flight* = no foot contact;
*running* = horizontal torso speed > 0.3 m/s; *standing* = the rest.

CLI::

    python -m training.zpredictor --robot-type 0 --out models/zpredictor_type0.json \\
        [--sprint-model models/sprint_type0.onnx] [--cycles 1500] [--robots 32]
    # a saved predictor on the held-out rollouts of another (e.g. a newer) sprint, no fit:
    python -m training.zpredictor --evaluate models/zpredictor_type0.json --sprint-model NEW.onnx
"""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from agent.cli_args import positive_int, robot_type
from agent.robot import RobotSpec, nao
from agent.worldmodel import LegKinematicsZ, ZFeatures
from agent.worldmodel.zpredictor import LINEAR_FORMAT, LinearZPredictor, ZPredictorFileError, base_variables, feature_matrix

__all__ = ["FORMAT", "LinearZPredictor", "ZData", "base_variables", "candidates", "collect", "feature_matrix", "fit",
           "least_absolute", "mae_by_phase", "main", "stepwise_aic"]

log = logging.getLogger(__name__)

FORMAT = LINEAR_FORMAT  # the evaluator (and its file format) lives in agent.worldmodel.zpredictor
PHASES = ("standing", "running", "flight", "falling")
FALL_TILT_DEG = 25.0
RUN_SPEED_MPS = 0.3


# ------------------------------------------------------------------ data collection
@dataclass
class ZData:
    """Samples: base variables (N, V) with names, truth z (N,), phase index (N,), episode id (N,)."""

    robot_type: int
    names: list[str]
    base: np.ndarray
    z_m: np.ndarray
    phase: np.ndarray
    episode: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


class _Recorder:
    """A z-predictor wrapper that records what the world model asks it, with the truth."""

    def __init__(self, robot: RobotSpec, truth: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        self.inner = LegKinematicsZ(robot)
        self.truth = truth
        self.on = False
        self.rows: list[tuple[ZFeatures, np.ndarray, np.ndarray, np.ndarray]] = []

    def predict(self, features: ZFeatures) -> np.ndarray:
        if self.on:
            z, tilt, speed = self.truth()
            self.rows.append((features, z, tilt, speed))
        return self.inner.predict(features)


def _phase(z: np.ndarray, tilt_deg: np.ndarray, speed: np.ndarray, contact: np.ndarray) -> np.ndarray:
    ph = np.zeros(z.shape[0], np.int64)
    ph[speed > RUN_SPEED_MPS] = 1
    ph[~contact.any(axis=1)] = 2
    ph[tilt_deg > FALL_TILT_DEG] = 3
    return ph


def collect(robot_type: int, n_robots: int, cycles: int, seed: int, sprint_policy: Callable[[np.ndarray], np.ndarray] | None = None) -> ZData:
    """Run mixed motions for ``cycles`` server cycles per robot and record samples."""
    from behaviors.keyframe import SPRINT_START_POSE, STAND_POSE
    from training.envs import _pose
    from training.simloop import CONTROL_PERIOD_CYCLES, SimBatch

    robot = nao(robot_type)
    rng = np.random.default_rng(seed)
    sim_ref: list[SimBatch] = []

    def truth() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = sim_ref[0].world
        rot = w.torso_rotation()
        tilt = np.degrees(np.arccos(np.clip(rot[:, 2, 2], -1, 1)))
        v = w.torso_vel_mps()
        return w.torso_pos_m()[:, 2].copy(), tilt, np.hypot(v[:, 0], v[:, 1])

    rec = _Recorder(robot, truth)
    sim = SimBatch(robot_type, n_robots, seed=seed, z_predictor=rec)
    sim_ref.append(sim)
    body = sim.body_idx
    lo = np.array([robot.joint(n).min_deg for n in robot.body_joint_names])
    hi = np.array([robot.joint(n).max_deg for n in robot.body_joint_names])

    def act_for(pose_body_deg: np.ndarray) -> np.ndarray:
        return np.clip(2.0 * (pose_body_deg - lo) / (hi - lo) - 1.0, -1, 1)

    sprint_pose = _pose(robot_type, SPRINT_START_POSE)
    stand_pose = _pose(robot_type, STAND_POSE)
    n = n_robots
    kinds = np.array(["stand", "crouch", "random", "lean"] + (["sprint", "sprint"] if sprint_policy is not None else []))
    kind = np.empty(n, dtype=kinds.dtype)
    t_ep = np.zeros(n, np.int64)
    period = np.ones(n)
    lean = np.zeros((n, body.size))
    episode = np.zeros(n, np.int64)
    next_ep = 0

    def start(mask: np.ndarray) -> None:
        nonlocal next_ep
        if not mask.any():
            return
        k = rng.choice(kinds, size=n)
        kind[mask] = k[mask]
        pose = np.where((kind == "sprint")[:, None] | (rng.random(n) < 0.5)[:, None], sprint_pose, stand_pose)
        sim.reset_rows(mask, np.full(n, -10.0), np.zeros(n), rng.uniform(-30, 30, n), pose)
        t_ep[mask] = 0
        period[mask] = rng.uniform(15, 60, n)[mask]  # policy steps per crouch cycle
        lean[mask] = rng.normal(0, 8, (n, body.size))[mask]
        ids = np.arange(next_ep, next_ep + int(mask.sum()))
        episode[mask] = ids
        next_ep += int(mask.sum())

    start(np.ones(n, bool))
    rec.on = True
    ep_rows: list[np.ndarray] = []
    deep = sprint_pose[body] * 2.0  # a deep crouch: knees -120, hips/ankles 60
    for step in range(cycles // CONTROL_PERIOD_CYCLES):
        x = np.zeros((n, body.size))
        ph = 0.5 - 0.5 * np.cos(2 * np.pi * t_ep / period)
        crouch_pose = (1 - ph)[:, None] * stand_pose[body] + ph[:, None] * deep
        for name, m in (("stand", kind == "stand"), ("crouch", kind == "crouch"), ("random", kind == "random"), ("lean", kind == "lean")):
            if not m.any():
                continue
            if name == "stand":
                x[m] = act_for(sprint_pose[body] + rng.normal(0, 2, body.size))
            elif name == "crouch":
                x[m] = act_for(crouch_pose[m])
            elif name == "random":
                x[m] = rng.uniform(-1, 1, (int(m.sum()), body.size))
            else:
                x[m] = act_for(stand_pose[body] + lean[m] * np.minimum(t_ep[m, None] / 20.0, 3.0))
        sp = kind == "sprint"
        if sp.any() and sprint_policy is not None:
            x[sp] = sprint_policy(sim.observation(t_ep)[sp])
        before = len(rec.rows)
        sim.step_policy(x)
        ep_rows += [episode.copy()] * (len(rec.rows) - before)
        t_ep += 1
        z = sim.world.torso_pos_m()[:, 2]
        done = (z < 0.12) | (t_ep > rng.integers(60, 150)) | ~np.isfinite(z)
        rec.on = False
        start(done)
        rec.on = True
    rec.on = False
    feats = [r[0] for r in rec.rows]
    names, _ = base_variables(robot, feats[0], rec.inner)
    base = np.concatenate([base_variables(robot, f, rec.inner)[1] for f in feats])
    z = np.concatenate([r[1] for r in rec.rows])
    tilt = np.concatenate([r[2] for r in rec.rows])
    speed = np.concatenate([r[3] for r in rec.rows])
    contact = np.concatenate([f.force_contact for f in feats])
    # drop the samples of robots whose physics diverged (the env's guard does the same)
    ok = np.isfinite(base).all(axis=1) & np.isfinite(z) & (np.abs(base) < 1e4).all(axis=1) & (z > 0.0) & (z < 1.0)
    return ZData(robot_type, names, base[ok], z[ok], _phase(z, tilt, speed, contact)[ok], np.concatenate(ep_rows)[ok])


# ------------------------------------------------------------------ selection and fit
def candidates(data: ZData, cross_top: int) -> tuple[list[str], np.ndarray]:
    """Base variables plus the pairwise products of the ``cross_top`` best-correlated ones."""
    corr = _abs_corr(data.base, data.z_m)
    top = np.argsort(-corr)[:cross_top]
    names = list(data.names)
    cols = [data.base]
    extra = []
    for a_i, a in enumerate(top):
        for b in top[a_i:]:
            names.append(f"{data.names[a]}*{data.names[b]}")
            extra.append(data.base[:, a] * data.base[:, b])
    if extra:
        cols.append(np.stack(extra, axis=1))
    return names, np.concatenate(cols, axis=1)


def _abs_corr(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    xc = x - x.mean(0)
    yc = y - y.mean()
    den = np.sqrt((xc**2).sum(0) * (yc**2).sum()) + 1e-12
    return np.abs(xc.T @ yc) / den


def _rss(x: np.ndarray, y: np.ndarray, cols: list[int]) -> float:
    a = np.column_stack([np.ones(len(y))] + [x[:, c] for c in cols])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ coef
    return float(r @ r)


def _aic(n: int, rss: float, k: int) -> float:
    return n * np.log(max(rss, 1e-300) / n) + 2.0 * (k + 1)


def stepwise_aic(x: np.ndarray, y: np.ndarray, max_features: int, thin: int = 100) -> list[int]:
    """Stepwise selection by AIC: forward additions (each the column that lowers AIC the
    most), then backward removals while a removal lowers AIC. ``thin``: consecutive
    cycles (and the cycles of one episode) are strongly correlated, so AIC counts
    ``n / thin`` effective samples (100: about one per 2 s episode; chosen on held-out
    rollouts, smaller values over-fit)."""
    n, m = x.shape
    n_eff = max(n // max(thin, 1), 1)
    xs = (x - x.mean(0)) / (x.std(0) + 1e-12)
    yc = y - y.mean()
    chosen: list[int] = []
    rss = float(yc @ yc)
    best_aic = _aic(n_eff, rss * n_eff / n, 0)
    proj = xs.copy()  # candidates, kept orthogonal to the chosen ones
    r = yc.copy()
    while len(chosen) < max_features:
        norms = (proj**2).sum(0)
        gain = np.where(norms > 1e-8 * n, (proj.T @ r) ** 2 / np.maximum(norms, 1e-300), 0.0)
        gain[chosen] = 0.0
        c = int(np.argmax(gain))
        new_aic = _aic(n_eff, (rss - float(gain[c])) * n_eff / n, len(chosen) + 1)
        if gain[c] <= 0 or new_aic >= best_aic:
            break
        chosen.append(c)
        rss -= float(gain[c])
        best_aic = new_aic
        v = proj[:, c] / np.sqrt(norms[c])
        r -= v * (v @ r)
        proj -= np.outer(v, v @ proj)
    improved = True
    while improved and len(chosen) > 1:
        improved = False
        for c_old in list(chosen):
            rest = [k for k in chosen if k != c_old]
            a = _aic(n_eff, _rss(xs, yc, rest) * n_eff / n, len(rest))
            if a < best_aic:
                chosen, best_aic, improved = rest, a, True
                break
    return chosen


def fit(data: ZData, cross_top: int = 30, keep: int = 200, max_features: int = 80) -> LinearZPredictor:
    """Candidates -> correlation filter -> stepwise AIC -> least (absolute) squares."""
    names, x = candidates(data, cross_top)
    li = names.index("legkin")
    # the leg-kinematics estimate enters with coefficient 1; the rest models its residual
    target = data.z_m - x[:, li]
    corr = np.nan_to_num(_abs_corr(x, target))
    corr[li] = -1.0
    keep_idx = np.argsort(-corr)[:keep]
    sel = stepwise_aic(x[:, keep_idx], target, max_features)
    cols = keep_idx[sel]
    a = np.column_stack([np.ones(len(target)), x[:, cols]])
    coef = least_absolute(a, target)
    feats = ["legkin"] + [names[c] for c in cols]
    log.info("z-predictor: %d candidates, %d kept by correlation, %d selected by AIC", len(names), keep_idx.size, len(cols))
    return LinearZPredictor(nao(data.robot_type), feats, np.concatenate([[1.0], coef[1:]]), float(coef[0]),
                            {"candidates": len(names), "kept": int(keep_idx.size), "selected": len(feats), "samples": int(len(data.z_m))})


def least_absolute(a: np.ndarray, y: np.ndarray, iterations: int = 20, eps_m: float = 1e-3) -> np.ndarray:
    """Least squares refined by iteratively reweighted least squares towards the least
    *absolute* error (the metric we report): falls, with large errors, then do not pull
    the fit away from the common standing/running states."""
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    for _ in range(iterations):
        w = 1.0 / np.sqrt(np.maximum(np.abs(y - a @ coef), eps_m))
        coef, *_ = np.linalg.lstsq(a * w[:, None], y * w, rcond=None)
    return coef


def mae_by_phase(pred: np.ndarray, data: ZData) -> dict[str, Any]:
    """Mean absolute error (m) overall and per phase, with sample counts."""
    err = np.abs(pred - data.z_m)
    out: dict[str, Any] = {"all": {"mae_m": round(float(err.mean()), 4), "n": int(err.size)}}
    for i, p in enumerate(PHASES):
        m = data.phase == i
        out[p] = {"mae_m": round(float(err[m].mean()), 4) if m.any() else None, "n": int(m.sum())}
    return out


def held_out_report(model: LinearZPredictor, test: ZData) -> dict[str, Any]:
    """Per-phase MAE of ``model`` and of the bare leg kinematics it refines, on ``test``."""
    li = test.names.index("legkin")
    return {"learned": mae_by_phase(model.predict_from_base(test.names, test.base), test),
            "leg_kinematics": mae_by_phase(test.base[:, li], test)}


def main(argv: list[str] | None = None) -> int:
    """Collect data, fit and save the linear torso-height predictor (or, with ``--evaluate``,
    only measure a saved one on fresh held-out rollouts); returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m training.zpredictor", description="Fit the paper's linear torso-height predictor.")
    p.add_argument("--robot-type", type=robot_type, default=0)
    p.add_argument("--out", type=Path, default=None, help="where to save the fit (required unless --evaluate)")
    p.add_argument("--evaluate", type=Path, default=None, metavar="PREDICTOR",
                   help="do not fit: print the held-out MAE of this saved predictor as JSON")
    p.add_argument("--sprint-model", type=Path, default=None, help="ONNX sprint policy for running samples")
    p.add_argument("--robots", type=positive_int, default=32)
    p.add_argument("--cycles", type=positive_int, default=1500, help="server cycles per robot (training set; the test set is half)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-features", type=int, default=80)
    args = p.parse_args(argv)
    if (args.out is None) == (args.evaluate is None):
        p.error("give exactly one of --out (fit and save) and --evaluate (measure a saved predictor)")
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from training.envs import OnnxBatchPolicy, install_mujoco_warning_counter

    install_mujoco_warning_counter()
    policy = OnnxBatchPolicy(str(args.sprint_model)) if args.sprint_model else None
    saved = None
    if args.evaluate is not None:
        try:
            saved = LinearZPredictor.load(args.evaluate, nao(args.robot_type))
        except ZPredictorFileError as e:
            log.error("%s", e)
            return 2
    test = collect(args.robot_type, args.robots, args.cycles // 2, args.seed + 1, policy)  # held-out rollouts
    if saved is not None:
        print(json.dumps({"predictor": str(args.evaluate), "sprint_model": str(args.sprint_model or ""),
                          "test_samples": int(test.z_m.size), "test_mae": held_out_report(saved, test)}, indent=1))
        return 0
    train = collect(args.robot_type, args.robots, args.cycles, args.seed, policy)
    model = fit(train, max_features=args.max_features)
    report = held_out_report(model, test)
    model.meta.update({"test_mae": report, "train_samples": int(train.z_m.size), "test_samples": int(test.z_m.size),
                       "sprint_model": str(args.sprint_model or "")})
    model.save(args.out)
    log.info("held-out MAE (m): %s", json.dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
