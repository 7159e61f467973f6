"""Training curves as PNG from a run's ``progress.csv``.

    python -m training.plots runs/sprint_type0 docs/img/sprint_type0_curve.png
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import sys
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


def read_progress(run_dir: Path) -> dict[str, list[float]]:
    """Columns of ``run_dir/progress.csv`` as float lists."""
    with open(run_dir / "progress.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{run_dir / 'progress.csv'} has no rows yet")
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def plot_progress(run_dir: Path, out_png: Path, title: str | None = None) -> Path:
    """Reward, forward speed, episode length and fall rate against control steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = read_progress(run_dir)
    run_json = Path(run_dir) / "run.json"
    task = json.loads(run_json.read_text()).get("task", "sprint") if run_json.is_file() else "sprint"
    reward = ("episode reward (pose-distance decrease + 1 per step survived)" if task == "stop"
              else "episode reward (x progress m + shaping)")
    steps_m = [s / 1e6 for s in p["steps"]]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    panels = [
        ("mean_reward", reward),
        ("speed_mps", "episode speed (m/s)"),
        ("episode_length", "episode length (policy steps of 60 ms)"),
        ("fall_rate", "share of episodes ending in a fall"),
    ]
    for ax, (key, label) in zip(axes.flat, panels):
        ax.plot(steps_m, p[key], lw=1)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("control steps (millions)")
    hours = p["wall_time_s"][-1] / 3600
    fig.suptitle(title or f"{run_dir.name}: {p['steps'][-1] / 1e6:.2f}M steps, {hours:.2f} h wall clock")
    return save_png(fig, out_png, dpi=100)


def save_png(fig: Any, out_png: Path, dpi: int = 100) -> Path:
    """Lay out ``fig``, write it to ``out_png`` (creating its folder) and close it; returns the path."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=dpi)
    plt.close(fig)
    return out_png


def main(argv: list[str] | None = None) -> int:
    """Plot a training run's progress to a PNG; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out_png", type=Path)
    args = ap.parse_args(argv)
    try:
        plot_progress(args.run_dir, args.out_png)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
