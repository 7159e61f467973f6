"""Steady speed and stride per degree of hip swing of sprint exports against their PPO steps.

    .venv/bin/python benchmarks/plot_gait_lineages.py --inputs benchmarks/gait_limits_type0_*.json \
        --lineage "6-step:runs/sprint_type0_c6" --lineage "5-step:runs/sprint_type0_" \
        [--exclude runs/sprint_type0_c6/sprint_5.0M.onnx] --out docs/img/sprint_type0_gait_lineages.png

Reads ``benchmarks/gait_limits.py`` results (8 deterministic placed runs per export, steady window
4-12 s) and each export's training steps from its ONNX metadata (``training.steps``; 0 for a clone
before PPO). ``--lineage LABEL:PREFIX`` puts the exports whose path starts with PREFIX in one line
(the first match wins; exports that match none are left out). A gait near the hips' speed clamp
runs at most stride per degree x 176 deg/s (``gait_limits.py``), so the right panel is the ceiling
each lineage has reached; the dotted line is the ceiling 2.45 m/s (the paper) needs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

HIP_PITCH = ("llj3", "rlj3")
#: The hip pitch's mean speed can be at most the clamp (351.77 deg/s), i.e. 2 S f <= 351.77.
HALF_CLAMP_DEG_S = 351.77 / 2


def export_steps(model: str) -> int:
    """PPO steps behind an export, from its metadata (``training.steps``)."""
    from training.export import read_metadata

    return int(read_metadata(Path(model)).training.get("steps", 0))


def gait_points(paths: list[Path], lineages: list[tuple[str, str]], exclude: set[str]) -> list[dict[str, Any]]:
    """One point per export (the last result file wins for an export measured twice), with the
    label of the first ``(label, path prefix)`` of ``lineages`` that its path starts with."""
    by_model: dict[str, dict[str, Any]] = {}
    for path in paths:
        for run in json.loads(path.read_text())["runs"]:
            lineage = next((label for label, prefix in lineages if run["model"].startswith(prefix)), None)
            if lineage is None or run["model"] in exclude or not Path(run["model"]).is_file():
                continue
            swing_deg = sum(run["joints"][j]["swing_deg"] for j in HIP_PITCH) / len(HIP_PITCH)
            by_model[run["model"]] = {
                "model": run["model"], "steps": export_steps(run["model"]), "speed_mps": run["speed_mps"],
                "cadence_hz": run["cadence_hz"], "stride_m": run["stride_m"], "hip_swing_deg": swing_deg,
                "m_per_deg": run["stride_m"] / swing_deg, "lineage": lineage,
            }
    return sorted(by_model.values(), key=lambda p: p["steps"])


def plot(points: list[dict[str, Any]], out_png: Path, target_mps: float = 2.45) -> Path:
    """Two panels (speed, stride per degree) against steps, one line per lineage."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from training.plots import save_png

    fig, (ax_v, ax_d) = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    for lineage in dict.fromkeys(p["lineage"] for p in points):  # in order of first appearance
        pts = [p for p in points if p["lineage"] == lineage]
        label = f"{lineage} ({len(pts)} exports)"
        steps_m = [p["steps"] / 1e6 for p in pts]
        ax_v.plot(steps_m, [p["speed_mps"] for p in pts], "o-", label=label)
        ax_d.plot(steps_m, [p["m_per_deg"] for p in pts], "o-", label=label)
    ax_d.axhline(target_mps / HALF_CLAMP_DEG_S, ls=":", c="k", label=f"needed for {target_mps} m/s at the clamp")
    ax_v.axhline(target_mps, ls=":", c="k")
    ax_v.set(xlabel="PPO steps (M)", ylabel="steady speed, 4-12 s (m/s)", title="deterministic speed")
    ax_d.set(xlabel="PPO steps (M)", ylabel="stride per degree of hip swing (m/deg)",
             title="ground per degree of hip swing")
    ax_d.legend(fontsize=8, loc="lower right")
    for ax in (ax_v, ax_d):
        ax.grid(alpha=0.3)
    return save_png(fig, out_png, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--inputs", type=Path, nargs="+", required=True, help="gait_limits.py result files")
    p.add_argument("--lineage", action="append", required=True, metavar="LABEL:PREFIX",
                   help="exports whose path starts with PREFIX form the line LABEL (repeatable; first match wins)")
    p.add_argument("--exclude", nargs="*", default=[], help="exports to leave out (their model paths)")
    p.add_argument("--out", type=Path, required=True, help="PNG")
    p.add_argument("--json", type=Path, default=None, help="also write the points")
    args = p.parse_args(argv)
    lineages = [tuple(x.split(":", 1)) for x in args.lineage]
    if any(len(x) != 2 for x in lineages):
        p.error("--lineage takes LABEL:PREFIX")
    points = gait_points(args.inputs, lineages, set(args.exclude))
    plot(points, args.out)
    if args.json is not None:
        args.json.write_text(json.dumps(points, indent=1) + "\n")
    for q in points:
        print(f"{q['steps'] / 1e6:7.2f}M {q['lineage']}: {q['speed_mps']:.2f} m/s at {q['cadence_hz']:.2f} Hz, "
              f"stride {q['stride_m']:.3f} m, hips {q['hip_swing_deg']:.1f} deg, {q['m_per_deg']:.4f} m/deg  {q['model']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
