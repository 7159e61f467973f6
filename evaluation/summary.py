"""Per-episode metrics and their aggregation into the JSON result (paper §4, Figs. 3-5).

Per-episode functions turn an ``Episode``-like object (attributes ``t_s``, ``xyz_m``,
``up_z``, ``yaw_deg``, ``feet_contact``, ``fell``, ``end_reason``, ``handover``,
``success``) into small dicts of floats (cheap to send between processes); the
aggregators combine many of them. Only the functions of ``evaluation.metrics`` compute.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from evaluation import metrics as M

if TYPE_CHECKING:
    from agent.handover_gate import HandoverGate

#: Fig. 3 starting lines: every 0.5 m from the start.
LINE_STEP_M = 0.5
#: The paper's sprint distance (-14 -> 14).
SPRINT_DISTANCE_M = 28.0


def start_lines_m(distance_m: float = SPRINT_DISTANCE_M, step_m: float = LINE_STEP_M) -> np.ndarray:
    """0, 0.5, ... up to (not including) ``distance_m`` (the finish line itself has no 'after')."""
    return np.arange(0.0, distance_m - 1e-9, step_m)


def _window_steps(t_s: np.ndarray, window_s: float = 0.06) -> int:
    dt = float(np.median(np.diff(t_s))) if t_s.size > 1 else 0.02
    return max(1, int(round(window_s / dt)))


def paper_episode_metrics(ep: Any, lines_m: np.ndarray) -> dict[str, Any]:
    """Sprint from (-14, 0): Fig. 3 speeds, 28 m speed, heading, flight fraction."""
    t, x = ep.t_s, ep.xyz_m[:, 0]
    finished = ep.end_reason == "finish"
    return {
        "fell": bool(ep.fell),
        "finished": finished,
        "duration_s": float(t[-1] - t[0]),
        "distance_x_m": float(x[-1] - x[0]),
        "line_speeds_mps": M.start_line_speeds(t, x, lines_m),
        "speed_28m_mps": float((x[-1] - x[0]) / (t[-1] - t[0])) if finished else float("nan"),
        "heading_dev_deg": M.heading_deviation_deg(ep.yaw_deg),
        "travel_dir_deg": M.travel_direction_deg(ep.xyz_m) if x[-1] - x[0] > 0.5 else float("nan"),
        "flight_fraction": M.flight_fraction(ep.feet_contact),
    }


def magma_episode_metrics(ep: Any) -> dict[str, Any]:
    """Sprint from (-13.5, 0), scored like the magmaChallenge run benchmark."""
    fallen = M.is_fallen(ep.xyz_m[:, 2], ep.up_z)
    r = M.magma_speed(ep.t_s, ep.xyz_m[:, 0], fallen)
    out = {"fell": r.fell, "magma_speed_mps": r.speed_mps, "start_time_s": r.start_time_s,
           "run_time_s": r.run_time_s, "complete": r.complete}
    if r.fell:  # the benchmark ends at the first fallen sample: where (m from the start) and when (s)
        k = int(np.argmax(fallen))
        out["fall_distance_x_m"] = float(ep.xyz_m[k, 0] - ep.xyz_m[0, 0])
        out["fall_time_s"] = float(ep.t_s[k] - ep.t_s[0])
    return out


def stop_episode_metrics(ep: Any) -> dict[str, Any]:
    """Fig. 5: max speed before the hand-over, stopping distance and rotation after it."""
    h = int(ep.handover)
    t, x = ep.t_s, ep.xyz_m[:, 0]
    run_t, run_x = t[: h + 1], x[: h + 1]
    stop = slice(h, None)
    has_stop = ep.t_s.size - h > 1
    fell_in_stop = bool(ep.fell) and has_stop
    stop_time_s = float(t[-1] - t[h]) if has_stop else 0.0
    direction = (M.fall_direction_deg(ep.xyz_m[stop, :2], ep.yaw_deg[stop], _window_steps(t, M.FALL_DIRECTION_WINDOW_S))
                 if fell_in_stop else float("nan"))
    return {
        "fell": bool(ep.fell),
        # fell while still sprinting: the stop never took over (its falls are the others)
        "fell_before_handover": bool(ep.fell) and not has_stop,
        "success": bool(ep.success),
        "early_handover": bool(getattr(ep, "early_handover", False)),
        "max_speed_mps": M.max_speed_mps(run_t, run_x, _window_steps(t)),
        "handover_speed_mps": float(M.instantaneous_speed(run_t, run_x, _window_steps(t))[-1]) if h >= 3 else float("nan"),
        "stop_distance_m": M.stop_distance_m(ep.xyz_m[stop, :2]) if has_stop else float("nan"),
        "stop_path_m": M.path_length_m(ep.xyz_m[stop, :2]) if has_stop else float("nan"),
        "rotation_deg": M.absolute_rotation_deg(ep.yaw_deg[stop]) if has_stop else float("nan"),
        "stop_time_s": stop_time_s,
        # how far the torso leant (any direction) when the stop took over: the falls start leant further
        "handover_tilt_deg": float(np.degrees(np.arccos(np.clip(ep.up_z[h], -1.0, 1.0)))),
        # the world model's forward lean then (what a match agent knows; nan over TCP)
        "handover_lean_deg": float(getattr(ep, "handover_lean_deg", float("nan"))),
        # and its accelerometer's forward (torso y) specific force (m/s^2; nan over TCP)
        "handover_acc_y_mps2": float(getattr(ep, "handover_acc_y_mps2", float("nan"))),
        # falls after the hand-over (the episode ends at the fall): when, and which way
        "fall_after_handover_s": stop_time_s if fell_in_stop else float("nan"),
        "fall_side": M.fall_side(direction),
    }


def _stats(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray(values, float)
    mean, sd = M.mean_sd(v)
    fin = v[np.isfinite(v)]
    return {"mean": mean, "sd": sd, "min": float(fin.min()) if fin.size else float("nan"),
            "max": float(fin.max()) if fin.size else float("nan"), "n": int(fin.size)}


def sprint_summary(paper: list[dict[str, Any]], magma: list[dict[str, Any]], lines_m: np.ndarray) -> dict[str, Any]:
    """The sprint result. Fig. 3, 28 m speed and heading use the episodes that reached the finish."""
    ok = [e for e in paper if e["finished"]]
    fell = sorted((e for e in paper if e["fell"]), key=lambda e: e["distance_x_m"])
    magma_fell = sorted((e for e in magma if "fall_time_s" in e), key=lambda e: e["fall_distance_x_m"])
    lines = np.array([e["line_speeds_mps"] for e in ok]) if ok else np.full((0, lines_m.size), np.nan)
    with np.errstate(all="ignore"):
        fig3 = {
            "line_m": lines_m.tolist(),
            "mean_mps": _nan_list(np.nanmean(lines, axis=0) if ok else np.full(lines_m.size, np.nan)),
            "min_mps": _nan_list(np.nanmin(lines, axis=0) if ok else np.full(lines_m.size, np.nan)),
            "max_mps": _nan_list(np.nanmax(lines, axis=0) if ok else np.full(lines_m.size, np.nan)),
        }
    mg = _stats([e["magma_speed_mps"] for e in magma])
    s28 = _stats([e["speed_28m_mps"] for e in ok])
    hd = _stats([e["heading_dev_deg"] for e in ok])
    ff = _stats([e["flight_fraction"] for e in ok])
    td = _stats([e["travel_dir_deg"] for e in ok])
    return {
        "episodes": len(paper),
        "falls": int(sum(e["fell"] for e in paper)),
        "finished": len(ok),
        "magma_episodes": len(magma),
        "magma_falls": int(sum(e["fell"] for e in magma)),
        "magma_incomplete": int(sum(not e["complete"] for e in magma)),
        "magma_speed_mps": mg["mean"],
        "magma_speed_sd_mps": mg["sd"],
        "magma_speed_min_mps": mg["min"],
        "magma_speed_max_mps": mg["max"],
        "speed_28m_mps": s28["mean"],
        "speed_28m_sd_mps": s28["sd"],
        "speed_28m_min_mps": s28["min"],
        "speed_28m_max_mps": s28["max"],
        "heading_dev_mean_deg": hd["mean"],
        "heading_dev_sd_deg": hd["sd"],
        "travel_dir_mean_deg": td["mean"],
        "flight_fraction": ff["mean"],
        "flight_fraction_sd": ff["sd"],
        "mean_distance_x_m": float(np.mean([e["distance_x_m"] for e in paper])) if paper else float("nan"),
        "mean_duration_s": float(np.mean([e["duration_s"] for e in paper])) if paper else float("nan"),
        # where the 28 m runs fell: distance from the start (m) and time (s), sorted by distance
        "fall_distance_x_m": [round(e["distance_x_m"], 2) for e in fell],
        "fall_time_s": [round(e["duration_s"], 2) for e in fell],
        # where the magma runs fell by its rule (torso below 0.25 m or tilted ~53 deg), sorted by distance
        "magma_fall_distance_x_m": [round(e["fall_distance_x_m"], 2) for e in magma_fell],
        "magma_fall_time_s": [round(e["fall_time_s"], 2) for e in magma_fell],
        "fig3": fig3,
    }


def stop_extent_summary(extent_s: float, eps: list[dict[str, Any]]) -> dict[str, Any]:
    """One row of Fig. 5."""
    row: dict[str, Any] = {"extent_s": round(float(extent_s), 4), "episodes": len(eps),
                           "falls": int(sum(e["fell"] for e in eps)),
                           "sprint_falls": int(sum(e.get("fell_before_handover", False) for e in eps)),
                           "successes": int(sum(e["success"] for e in eps)),
                           "early_handovers": int(sum(e.get("early_handover", False) for e in eps))}
    # the falls after the hand-over: times (s, sorted) and sides (forward/left/backward/right)
    row["fall_times_s"] = sorted(round(float(e["fall_after_handover_s"]), 2) for e in eps
                                 if np.isfinite(e.get("fall_after_handover_s", float("nan"))))
    sides = [e.get("fall_side", "") for e in eps if e.get("fall_side", "")]
    row["fall_sides"] = {k: sides.count(k) for k in ("forward", "left", "backward", "right") if k in sides}
    for key in ("max_speed_mps", "stop_distance_m", "rotation_deg", "stop_path_m", "stop_time_s", "handover_tilt_deg"):
        s = _stats([e[key] for e in eps])
        row[key] = s["mean"]
        row[_sd_key(key)] = s["sd"]
    # the torso tilt at the hand-over of the episodes that fell and of those that did not (mean, deg)
    for label, group in (("fell", [e for e in eps if e["fell"]]), ("stood", [e for e in eps if not e["fell"]])):
        row[f"handover_tilt_{label}_deg"] = _stats([e["handover_tilt_deg"] for e in group])["mean"] if group else float("nan")
    if any("gate_delay_s" in e for e in eps):  # a lean-gated hand-over: how late it came (s)
        row["gate_delay_s"] = _stats([e.get("gate_delay_s", 0.0) for e in eps])["mean"]
    return row


def _sd_key(key: str) -> str:
    """``max_speed_mps`` -> ``max_speed_sd_mps``, ``rotation_deg`` -> ``rotation_sd_deg``."""
    stem, unit = key.rsplit("_", 1)
    return f"{stem}_sd_{unit}"


def first_open_phase(ok: np.ndarray) -> np.ndarray:
    """Per robot (axis 1), the first phase (axis 0) where ``ok`` holds, else the last phase."""
    ok = np.asarray(ok, bool)
    return np.where(ok.any(axis=0), np.argmax(ok, axis=0), ok.shape[0] - 1)


def gated_episodes(by_phase: Sequence[Sequence[dict[str, Any]]], gate: HandoverGate,
                   step_s: float) -> list[dict[str, Any]]:
    """A gated hand-over from the same robots handed over at consecutive policy steps.

    ``by_phase[k][r]``: robot ``r``'s stop-episode metrics when handed over ``k`` steps late
    (same prelude in every phase). Each robot takes the first phase that ``gate`` opens at, from
    the hand-over lean ``handover_lean_deg`` and, if the gate has the term, forward specific force
    ``handover_acc_y_mps2``; else the last one. The chosen metrics gain ``gate_delay_s`` (``k * step_s``)."""
    def field(key: str) -> np.ndarray:
        return np.array([[e[key] for e in phase] for phase in by_phase], float)

    acc = None if gate.acc_y_mps2 is None else field("handover_acc_y_mps2")  # only read when the gate has the term
    first = first_open_phase(gate.is_open(field("handover_lean_deg"), acc))
    return [{**by_phase[k][r], "gate_delay_s": float(k * step_s)} for r, k in enumerate(first.tolist())]


def stop_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Totals over the per-extent rows of a stop evaluation, with the rows under ``extents``."""
    return {"episodes": int(sum(r["episodes"] for r in rows)), "falls": int(sum(r["falls"] for r in rows)),
            "sprint_falls": int(sum(r.get("sprint_falls", 0) for r in rows)),
            "successes": int(sum(r["successes"] for r in rows)), "extents": rows}


def episode_trace(ep: Any) -> dict[str, list[float]]:
    """Fig. 4a of one episode: time, instantaneous speed (60 ms) and remaining average speed."""
    t, x = ep.t_s, ep.xyz_m[:, 0]
    return {"t_s": _nan_list(t), "x_m": _nan_list(x),
            "instant_speed_mps": _nan_list(M.instantaneous_speed(t, x, _window_steps(t))),
            "remaining_avg_speed_mps": _nan_list(M.remaining_average_speed(t, x)),
            "both_feet_off": [bool(b) for b in ~np.asarray(ep.feet_contact, bool).any(axis=1)]}


def _nan_list(a: np.ndarray) -> list[float | None]:
    """JSON-friendly: NaN -> None, rounded to 6 decimals."""
    return [None if not np.isfinite(v) else round(float(v), 6) for v in np.asarray(a, float)]
