"""Pure numpy metrics over recorded trajectories (paper §4, magmaChallenge run benchmark).

Every function takes arrays sampled once per server cycle (20 ms) of ONE episode:
``t_s`` (T,) time since the episode started (PlayOn / placement), ``x_m``/``xy_m``
torso-centre positions (world frame, m), ``yaw_deg`` (T,) the direction the torso's
forward axis points on the ground (0 = +x, counter-clockwise), ``feet_contact`` (T, S)
bool per foot sensor. Nothing here touches a simulator.

The fall rule (``is_fallen``) is the league tool's and is the ONLY fall rule of the
evaluation; training may import it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.worldmodel.rotation import wrap_deg

#: magmaChallenge fall rule: torso centre below this height ...
FALL_TORSO_Z_M = 0.25
#: ... or the z component of the torso's up vector below this (tilted more than ~53 deg).
FALL_UP_Z = 0.6

#: magmaChallenge run benchmark (RunBenchmarkReferee): robot placed at x = -13.5 facing +x.
MAGMA_BEAM_X_M = -13.5
#: The clock starts when the torso passes beam x + 0.5 m ...
MAGMA_START_OFFSET_M = 0.5
#: ... or this long after the start (PlayOn), whichever comes first.
MAGMA_WAIT_S = 4.0
#: The run lasts this long after the clock started ...
MAGMA_RUN_S = 20.0
#: ... or ends when the torso reaches this x.
MAGMA_FINISH_X_M = 14.5
#: Distance taken off the end position after a fall.
MAGMA_FALL_PENALTY_M = 2.0

#: Instantaneous speed window of the paper (Fig. 4a): the last 3 steps = 60 ms.
INSTANT_WINDOW_STEPS = 3


def is_fallen(torso_z_m: np.ndarray | float, up_z: np.ndarray | float) -> np.ndarray:
    """The one fall rule: torso z < 0.25 m or torso up-vector z < 0.6 (elementwise, bool)."""
    return (np.asarray(torso_z_m) < FALL_TORSO_Z_M) | (np.asarray(up_z) < FALL_UP_Z)


def first_fall_index(torso_z_m: np.ndarray, up_z: np.ndarray) -> int:
    """Index of the first fallen sample, or -1 if the robot never fell."""
    f = np.flatnonzero(is_fallen(torso_z_m, up_z))
    return int(f[0]) if f.size else -1


@dataclass(frozen=True)
class MagmaResult:
    """One run of the magmaChallenge run benchmark.

    ``speed_mps`` the benchmark's score; ``start_time_s`` when its clock started (episode
    time, NaN if it never started); ``run_time_s`` the divisor (20 s after a fall);
    ``end_x_m`` the torso x used (before the fall penalty); ``fell``; ``complete`` False
    when the trajectory ended before the benchmark would have (the speed is then the one
    of the data available).
    """

    speed_mps: float
    start_time_s: float
    run_time_s: float
    end_x_m: float
    fell: bool
    complete: bool


def magma_speed(t_s: np.ndarray, x_m: np.ndarray, fallen: np.ndarray, beam_x_m: float = MAGMA_BEAM_X_M,
                run_s: float = MAGMA_RUN_S, finish_x_m: float = MAGMA_FINISH_X_M) -> MagmaResult:
    """The run benchmark's speed, cycle by cycle as ``RunBenchmarkReferee`` computes it.

    Per sample: before the start, the clock starts at the first sample with
    x > beam_x + 0.5 or t > 4 s; after it, the run ends at the first sample with
    (t - t_start) > ``run_s`` or x >= ``finish_x_m`` (run time = t - t_start). A fall
    (``fallen`` sample, checked after the line/finish tests of the same sample) ends the run
    at once with the full ``run_s`` as run time and 2 m taken off x. Then
    ``speed = (max(x_end, beam_x + 0.5) - (beam_x + 0.5)) / run_time``.
    """
    t = np.asarray(t_s, float)
    x = np.asarray(x_m, float)
    fl = np.asarray(fallen, bool)
    real_start = beam_x_m + MAGMA_START_OFFSET_M
    t0 = float(t[0])
    started = False
    t_start = np.nan
    for k in range(t.size):
        if not started:
            if x[k] > real_start or (t[k] - t0) > MAGMA_WAIT_S:
                started, t_start = True, float(t[k])
        else:
            cur = float(t[k]) - t_start
            if cur > run_s + 1e-9 or x[k] >= finish_x_m:
                return MagmaResult(_magma_score(x[k], real_start, cur, False), t_start, cur, float(x[k]), False, True)
        if fl[k]:
            return MagmaResult(_magma_score(x[k], real_start, run_s, True), t_start, run_s, float(x[k]), True, True)
    k = t.size - 1
    cur = float(t[k]) - t_start if started else 0.0
    speed = _magma_score(x[k], real_start, cur, False) if cur > 0 else 0.0
    return MagmaResult(speed, t_start, cur, float(x[k]), False, False)


def _magma_score(x_end_m: float, real_start_m: float, run_time_s: float, fell: bool) -> float:
    end = float(x_end_m) - (MAGMA_FALL_PENALTY_M if fell else 0.0)
    end = max(end, real_start_m)
    return (end - real_start_m) / run_time_s


def crossing_index(x_m: np.ndarray, line_x_m: float) -> int:
    """First index with x >= ``line_x_m``, or -1."""
    hit = np.flatnonzero(np.asarray(x_m) >= line_x_m)
    return int(hit[0]) if hit.size else -1


def start_line_speeds(t_s: np.ndarray, x_m: np.ndarray, lines_m: np.ndarray) -> np.ndarray:
    """Fig. 3: average x-speed from each starting line to the end of the episode.

    ``lines_m`` are distances from the start position x[0]. Line 0 covers the whole episode
    (from standstill, t[0]); a line L > 0 starts at the first sample whose torso x is at
    least x[0] + L. ``(x[-1] - x[k]) / (t[-1] - t[k])``; NaN where the line was never
    crossed or crossed at the last sample.
    """
    t = np.asarray(t_s, float)
    x = np.asarray(x_m, float)
    out = np.full(len(lines_m), np.nan)
    for i, line in enumerate(np.asarray(lines_m, float)):
        k = 0 if line <= 0 else crossing_index(x, x[0] + line)
        if k < 0 or k >= t.size - 1:
            continue
        out[i] = (x[-1] - x[k]) / (t[-1] - t[k])
    return out


def remaining_average_speed(t_s: np.ndarray, x_m: np.ndarray) -> np.ndarray:
    """Fig. 4a dotted line: (x_T - x_t) / (T - t) per sample; NaN at the last sample."""
    t = np.asarray(t_s, float)
    x = np.asarray(x_m, float)
    out = np.full(t.size, np.nan)
    if t.size > 1:
        out[:-1] = (x[-1] - x[:-1]) / (t[-1] - t[:-1])
    return out


def instantaneous_speed(t_s: np.ndarray, x_m: np.ndarray, window_steps: int = INSTANT_WINDOW_STEPS) -> np.ndarray:
    """Fig. 4a continuous line: (x_t - x_{t-w}) / (t - t_{t-w}), w = 3 steps; NaN for t < w."""
    t = np.asarray(t_s, float)
    x = np.asarray(x_m, float)
    out = np.full(t.size, np.nan)
    w = int(window_steps)
    if t.size > w:
        out[w:] = (x[w:] - x[:-w]) / (t[w:] - t[:-w])
    return out


def heading_deviation_deg(yaw_deg: np.ndarray, target_deg: float = 0.0) -> float:
    """Mean deviation of the torso heading from ``target_deg`` over one episode (deg, signed).

    Circular mean of the wrapped differences, so a heading around +-180 does not average to 0.
    """
    d = np.radians(wrap_deg(np.asarray(yaw_deg, float) - target_deg))
    return float(np.degrees(np.arctan2(np.sin(d).mean(), np.cos(d).mean())))


def travel_direction_deg(xy_m: np.ndarray) -> float:
    """Direction of the straight line from the first to the last position (deg, 0 = +x)."""
    p = np.asarray(xy_m, float)
    d = p[-1, :2] - p[0, :2]
    return float(np.degrees(np.arctan2(d[1], d[0])))


def flight_fraction(feet_contact: np.ndarray) -> float:
    """Share of samples in which no foot touches the ground (both feet off: running's float)."""
    c = np.asarray(feet_contact, bool)
    if c.shape[0] == 0:
        return float("nan")
    return float((~c.any(axis=1)).mean())


def stop_distance_m(xy_m: np.ndarray) -> float:
    """Fig. 5 stopping distance: 2D Euclidean distance from the hand-over position to the end."""
    p = np.asarray(xy_m, float)
    return float(np.hypot(*(p[-1, :2] - p[0, :2])))


def path_length_m(xy_m: np.ndarray) -> float:
    """2D length of the path (sum of per-sample steps)."""
    p = np.asarray(xy_m, float)[:, :2]
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def absolute_rotation_deg(yaw_deg: np.ndarray) -> float:
    """Fig. 5 angle deviation: |net heading change| from the first to the last sample (unwrapped, deg)."""
    y = np.unwrap(np.radians(np.asarray(yaw_deg, float)))
    return float(abs(np.degrees(y[-1] - y[0])))


def max_speed_mps(t_s: np.ndarray, x_m: np.ndarray, window_steps: int = INSTANT_WINDOW_STEPS) -> float:
    """Largest instantaneous x-speed (``window_steps`` window) of the samples; NaN if too short."""
    v = instantaneous_speed(t_s, x_m, window_steps)
    return float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")


#: Fall direction window: the torso's travel over the last 0.3 s before the fall.
FALL_DIRECTION_WINDOW_S = 0.3


def fall_direction_deg(xy_m: np.ndarray, yaw_deg: np.ndarray, window_steps: int) -> float:
    """Where a robot fell, relative to where its torso faced (deg, 0 = forward, +90 = to its left).

    The direction of the torso centre's ground travel over the last ``window_steps``
    samples of ``xy_m`` (ending at the fall), minus the heading at the last sample; NaN if
    it did not move. A torso tipping over moves the way it falls.
    """
    p = np.asarray(xy_m, float)[:, :2]
    if len(p) < 2:
        return float("nan")
    d = p[-1] - p[max(0, len(p) - 1 - window_steps)]
    if np.hypot(*d) < 1e-6:
        return float("nan")
    return float(wrap_deg(np.degrees(np.arctan2(d[1], d[0])) - float(np.asarray(yaw_deg)[-1])))


def fall_side(direction_deg: float) -> str:
    """``fall_direction_deg`` in quarters: "forward" (within 45 deg), "left", "backward", "right"; "" if NaN."""
    if not np.isfinite(direction_deg):
        return ""
    a = float(wrap_deg(direction_deg))
    if abs(a) <= 45.0:
        return "forward"
    if abs(a) >= 135.0:
        return "backward"
    return "left" if a > 0 else "right"


def mean_sd(values: np.ndarray) -> tuple[float, float]:
    """(mean, population SD) of the finite values; (NaN, NaN) if none."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std())
