"""PNG figures of a result (matplotlib, Agg backend): Figs. 3, 4a and 5 of the paper."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _arr(v: list) -> np.ndarray:
    return np.array([np.nan if x is None else x for x in v], float)


def _plot_fig3(plt: Any, result: dict[str, Any], path: Path) -> Path:
    """Fig. 3: mean, min and max x-speed from each starting line to the finish."""
    f3 = result["fig3"]
    fig, ax = plt.subplots(figsize=(7, 4))
    line = np.asarray(f3["line_m"], float)
    ax.plot(line, _arr(f3["mean_mps"]), "b-", label="mean")
    ax.plot(line, _arr(f3["min_mps"]), "r--", label="min / max")
    ax.plot(line, _arr(f3["max_mps"]), "r--")
    ax.set_xlabel("starting line (m from the start)")
    ax.set_ylabel("average x-speed to the end (m/s)")
    ax.set_title(f"Fig. 3: {result['finished']} of {result['episodes']} episodes reached the finish")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_sprint(result: dict[str, Any], out_dir: Path) -> list[Path]:
    """fig3_start_line_speed.png (if an episode reached the finish) and, if a trace is present,
    fig4a_episode_speed.png."""
    plt = _plt()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    if result.get("finished", 0) > 0:
        paths.append(_plot_fig3(plt, result, out_dir / "fig3_start_line_speed.png"))
    else:  # Fig. 3 averages over the runs that reached x >= 14 m: nothing to draw
        log.info("Fig. 3 not drawn: none of the %d episodes reached the finish", result["episodes"])
    tr = result.get("trace")
    if tr:
        fig, ax = plt.subplots(figsize=(7, 4))
        t = _arr(tr["t_s"])
        ax.plot(t, _arr(tr["instant_speed_mps"]), "b-", label="instantaneous (60 ms)")
        ax.plot(t, _arr(tr["remaining_avg_speed_mps"]), "r:", label="average from t to the end")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("x-speed (m/s)")
        ax.set_title("Fig. 4a: one episode")
        ax.grid(alpha=0.3)
        ax.legend()
        p = out_dir / "fig4a_episode_speed.png"
        fig.savefig(p, dpi=120, bbox_inches="tight")
        plt.close(fig)
        paths.append(p)
    return paths


def plot_stop(result: dict[str, Any], out_dir: Path) -> list[Path]:
    """fig5_stop_sweep.png: max speed, stopping distance and rotation per running extent (+-1 SD)."""
    plt = _plt()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = result["extents"]
    e = np.array([r["extent_s"] for r in rows], float)

    def col(k: str) -> np.ndarray:
        return np.array([np.nan if r[k] is None else r[k] for r in rows], float)

    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.errorbar(e, col("max_speed_mps"), yerr=col("max_speed_sd_mps"), fmt="b--", capsize=2, label="max x-speed (m/s)")
    ax.errorbar(e, col("stop_distance_m"), yerr=col("stop_distance_sd_m"), fmt="r-", capsize=2, label="stopping distance (m)")
    ax.set_xlabel("running extent (s)")
    ax.set_ylabel("m/s, m")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.errorbar(e, col("rotation_deg"), yerr=col("rotation_sd_deg"), fmt="go", capsize=2, label="rotation (deg)")
    ax2.set_ylabel("absolute rotation (deg)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8)
    ax.set_title(f"Fig. 5: {result['episodes']} episodes, {result['falls']} falls")
    p = out_dir / "fig5_stop_sweep.png"
    fig.savefig(p, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return [p]
