"""Fall traces: the last seconds of every fallen sprint episode beside the envelope of normal running.

A deterministic policy on nominal physics falls only where the server's noise (vision
noise and each robot's fixed calibration error, ``simulator.vision``) meets its gait, so a
fall is a rare event among thousands of runs. ``agent-eval sprint --fall-traces`` keeps,
for each fall, what the policy saw and did in the ``window_s`` before it (``fall_trace``),
and for the runs that did not fall the mean and spread of every signal in steady running
(``SignalEnvelope``), so a fall's trace can be read as "which signal left the normal range
first, and how long before the fall" (``first_deviations``; ``benchmarks/fall_anatomy.py``).

Signals, every policy step (60 ms): the 80 observation values (``agent.observation``
layout), then the world model's errors against the ground truth: heading (deg), forward and
sideways lean of its torso rotation (deg), position (m).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from agent.worldmodel.rotation import lean_from_up_deg, wrap_deg
from simulator.physics_config import CYCLE_S

#: Seconds of each fall kept, up to the first fallen sample.
FALL_WINDOW_S = 2.5
#: Survivors' steps from this time on (s) make the envelope (the start's acceleration left out).
STEADY_FROM_S = 2.0
#: The world model's error signals appended to the observation.
ESTIMATE_ERRORS = ("est_heading_err_deg", "est_lean_fwd_err_deg", "est_lean_right_err_deg", "est_xy_err_m")


def lean_right_deg(up_torso: np.ndarray) -> np.ndarray:
    """Sideways lean (deg, + = toward the torso's right, +x, going down) from world up in the torso
    frame (..., 3): leaning right, up points toward the torso's left (-x)."""
    return -np.degrees(np.arcsin(np.clip(np.asarray(up_torso)[..., 0], -1.0, 1.0)))


def leans_deg(rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(forward, right) lean in deg of torso -> world rotations (..., 3, 3)."""
    up = np.asarray(rot)[..., 2, :]
    return lean_from_up_deg(up), lean_right_deg(up)


def fall_direction(rot: np.ndarray) -> str:
    """"forward" | "backward" | "right" | "left": the larger lean of one torso rotation (3, 3)."""
    fwd, right = (float(v) for v in leans_deg(rot))
    if abs(fwd) >= abs(right):
        return "forward" if fwd > 0 else "backward"
    return "right" if right > 0 else "left"


def step_signals(ep: Any) -> np.ndarray:
    """(S, D + 4) signals of one episode with a ``StepLog``: observation, then ``ESTIMATE_ERRORS``."""
    s = ep.steps
    true_rot = s.torso_rot[s.sample]
    est_fwd, est_right = leans_deg(s.est_rot)
    fwd, right = leans_deg(true_rot)
    head_err = wrap_deg(s.est_heading_deg - ep.yaw_deg[s.sample])
    xy_err = np.linalg.norm(s.est_xy_m - ep.xyz_m[s.sample, :2], axis=1)
    return np.column_stack([s.obs.astype(np.float64), head_err, est_fwd - fwd, est_right - right, xy_err])


@dataclass
class SignalEnvelope:
    """Running count, sum and sum of squares of every signal (mergeable across batches)."""

    n: int = 0
    s1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    s2: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def add(self, rows: np.ndarray) -> None:
        rows = np.asarray(rows, np.float64)
        if rows.size == 0:
            return
        if self.n == 0:
            self.s1, self.s2 = np.zeros(rows.shape[1]), np.zeros(rows.shape[1])
        self.n += rows.shape[0]
        self.s1 = self.s1 + rows.sum(axis=0)
        self.s2 = self.s2 + (rows ** 2).sum(axis=0)

    def merge(self, other: "SignalEnvelope") -> None:
        if other.n == 0:
            return
        if self.n == 0:
            self.n, self.s1, self.s2 = other.n, other.s1.copy(), other.s2.copy()
            return
        self.n += other.n
        self.s1 = self.s1 + other.s1
        self.s2 = self.s2 + other.s2

    @property
    def mean(self) -> np.ndarray:
        return self.s1 / max(self.n, 1)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.s2 / max(self.n, 1) - self.mean ** 2, 0.0))

    def to_dict(self) -> dict[str, Any]:
        return {"n": self.n, "s1": self.s1.tolist(), "s2": self.s2.tolist()}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "SignalEnvelope":
        return SignalEnvelope(int(d["n"]), np.asarray(d["s1"], float), np.asarray(d["s2"], float))


def _r(a: np.ndarray, nd: int) -> list:
    return np.round(np.asarray(a, np.float64), nd).tolist()


def fall_trace(ep: Any, signals: np.ndarray, window_s: float = FALL_WINDOW_S) -> dict[str, Any]:
    """The last ``window_s`` of one fallen episode (with a ``StepLog``) as a JSON-ready dict:
    per sample (20 ms) ``t_s``, torso ``xyz_m``, ``up_z``, ``yaw_deg``, ``lean_fwd_deg``,
    ``lean_right_deg``, ``feet_contact``; per policy step ``step_t_s``, ``signals`` (rows of
    ``step_signals``), ``action``; and ``fall_time_s``, ``fall_xyz_m``, ``direction``,
    ``cal_offset_m``."""
    t = ep.t_s
    end = t.size - 1
    keep = t >= t[end] - window_s - 1e-9
    s = ep.steps
    fwd, right = leans_deg(s.torso_rot)
    sk = keep[s.sample]
    return {
        "fall_time_s": round(float(t[end]), 3), "fall_xyz_m": _r(ep.xyz_m[end], 4),
        "direction": fall_direction(s.torso_rot[end]), "cal_offset_m": _r(s.cal_offset_m, 5),
        "t_s": _r(t[keep], 3), "xyz_m": _r(ep.xyz_m[keep], 4), "up_z": _r(ep.up_z[keep], 4),
        "yaw_deg": _r(ep.yaw_deg[keep], 2), "lean_fwd_deg": _r(fwd[keep], 2), "lean_right_deg": _r(right[keep], 2),
        "feet_contact": np.asarray(ep.feet_contact[keep], int).tolist(),
        "step_t_s": _r(t[s.sample[sk]], 3), "signals": _r(signals[sk], 4), "action": _r(s.action[sk], 4),
    }


def batch_record(eps: Sequence[Any], window_s: float = FALL_WINDOW_S,
                 steady_from_s: float = STEADY_FROM_S) -> dict[str, Any]:
    """One batch's falls (``fall_trace`` each, with its ``index`` in the batch) and its
    survivors' ``SignalEnvelope`` of steps from ``steady_from_s`` on and calibration errors."""
    falls, env, cal_ok = [], SignalEnvelope(), []
    for i, ep in enumerate(eps):
        sig = step_signals(ep)
        if ep.fell:
            falls.append({"index": i, **fall_trace(ep, sig, window_s)})
        else:
            env.add(sig[ep.t_s[ep.steps.sample] >= steady_from_s - 1e-9])
            cal_ok.append(_r(ep.steps.cal_offset_m, 5))
    return {"falls": falls, "envelope": env.to_dict(), "survivor_cal_offset_m": cal_ok}


def merge_records(records: Sequence[tuple[str, int, dict[str, Any]]], names: Sequence[str],
                  window_s: float = FALL_WINDOW_S) -> dict[str, Any]:
    """One result from (kind, batch seed, ``batch_record``) of every batch: the falls tagged
    with their protocol ``kind`` and ``batch_seed``, one envelope (``mean``/``std`` per
    signal, named by ``names``), every survivor's calibration error."""
    env, falls, cal_ok = SignalEnvelope(), [], []
    for kind, seed, rec in records:
        env.merge(SignalEnvelope.from_dict(rec["envelope"]))
        falls.extend({"kind": kind, "batch_seed": seed, **f} for f in rec["falls"])
        cal_ok.extend(rec["survivor_cal_offset_m"])
    falls.sort(key=lambda f: (f["kind"], f["batch_seed"], f["index"]))
    return {"window_s": window_s, "steady_from_s": STEADY_FROM_S, "cycle_s": CYCLE_S, "signal_names": list(names),
            "envelope": {"n": env.n, "mean": _r(env.mean, 5), "std": _r(env.std, 5)},
            "falls": falls, "survivor_cal_offset_m": cal_ok}


def z_scores(signals: np.ndarray, envelope: dict[str, Any], min_std: float = 1e-6) -> np.ndarray:
    """``signals`` (..., D) in SDs from the envelope's mean (``merge_records``' "envelope"); 0 for
    a signal whose SD is at most ``min_std`` (no spread to measure against)."""
    mean, std = np.asarray(envelope["mean"], float), np.asarray(envelope["std"], float)
    return (np.asarray(signals, float) - mean) / np.where(std > min_std, std, np.inf)


def first_deviations(fall: dict[str, Any], envelope: dict[str, Any], names: Sequence[str], z_min: float = 4.0,
                     min_std: float = 1e-6, ignore: Sequence[str] = ("counter",),
                     steady_from_s: float = STEADY_FROM_S) -> list[tuple[str, float, float]]:
    """(signal name, lead time s before the fall, z-score) of every signal whose value left
    ``z_min`` standard deviations of the envelope's mean, at its first such step, earliest
    first. Only steps from ``steady_from_s`` on count (the envelope's own domain: the start
    is not steady running); signals with no spread in the envelope and those in ``ignore``
    (the step counter is a clock, not a state) are skipped."""
    t = np.asarray(fall["step_t_s"], float)
    steady = t >= steady_from_s - 1e-9
    sig = np.asarray(fall["signals"], float).reshape(t.size, -1)[steady]
    if sig.size == 0 or len(envelope["mean"]) != sig.shape[1]:  # no steady steps, or no survivors to compare with
        return []
    z = z_scores(sig, envelope, min_std)
    lead = fall["fall_time_s"] - t[steady]
    out = []
    for j in np.flatnonzero((np.abs(z) >= z_min).any(axis=0)):
        if names[j] in ignore:
            continue
        k = int(np.flatnonzero(np.abs(z[:, j]) >= z_min)[0])
        out.append((str(names[j]), round(float(lead[k]), 3), round(float(z[k, j]), 2)))
    return sorted(out, key=lambda r: -r[1])
