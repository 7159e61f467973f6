"""Why a sprint export falls: read the fall traces of ``agent-eval sprint --fall-traces``.

    .venv/bin/agent-eval sprint --model M --episodes 1000 --fall-traces --out eval.json
    .venv/bin/python benchmarks/fall_anatomy.py eval.json [--z 4] [--plot falls.png] [--out anatomy.json]

Per fall: protocol, time and x of the fall, its direction (the larger torso lean at the
fallen sample), the robot's fixed vision calibration error, and the signals (observation
values and world-model errors, ``evaluation.fall_traces``) that left ``--z`` standard
deviations of the survivors' steady running first, with how long before the fall. Then the
counts over all falls: directions, how often each signal deviated and its median lead time,
and whether the fallen robots' calibration errors differ from the survivors' (the rank of
their mean |error| among survivors, per axis). ``--plot``: the lean, heading-error and
foot-contact traces of every fall against time to the fall (matplotlib).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.fall_traces import ESTIMATE_ERRORS, first_deviations, z_scores


def signal_group(name: str) -> str:
    """The sensor a signal comes from: ``d_force_rf_fy`` -> "force_rf", ``gyro_x`` -> "gyro",
    ``joint_rlj3`` -> "joint_rl", ``est_heading_err_deg`` -> "est_heading"."""
    n = name[2:] if name.startswith("d_") else name
    if n.startswith(("force_", "joint_")):
        return n[:8]
    if n.startswith("est_"):
        return f"est_{n.split('_')[1]}"
    return n.split("_")[0]


def anatomy(result: dict[str, Any], z_min: float = 4.0, last_s: float = 0.2) -> dict[str, Any]:
    """Per-fall rows and the summary over falls of one ``agent-eval sprint --fall-traces`` result.
    ``last_s``: the world-model error maxima leave out the fall's last seconds (the torso is going down)."""
    ft = result["fall_traces"]
    names, env = ft["signal_names"], ft["envelope"]
    rows, first_names, leads, first_groups = [], Counter(), {}, {}
    head = names.index("est_heading_err_deg")
    for f in ft["falls"]:
        dev = first_deviations(f, env, names, z_min)
        for name, lead, _ in dev:
            first_names[name] += 1
            leads.setdefault(name, []).append(lead)
        if dev:  # the sensor(s) whose signal deviated at the earliest step
            for g in sorted({signal_group(n) for n, lead, _ in dev if lead == dev[0][1]}):
                first_groups.setdefault(g, []).append(dev[0][1])
        sig, t = np.asarray(f["signals"], float), np.asarray(f["step_t_s"], float)
        before = sig[t <= f["fall_time_s"] - last_s + 1e-9]
        est_z = np.abs(z_scores(before, env)[:, -len(ESTIMATE_ERRORS):]) if before.size else np.zeros(1)
        rows.append({"kind": f["kind"], "batch_seed": f["batch_seed"], "index": f["index"], "fall_time_s": f["fall_time_s"],
                     "fall_x_m": f["fall_xyz_m"][0], "direction": f["direction"], "cal_offset_m": f["cal_offset_m"],
                     "max_abs_est_heading_err_deg": float(np.abs(before[:, head]).max()) if before.size else float("nan"),
                     "max_est_error_z": float(est_z.max()), "first_deviations": dev[:6]})
    cal_ok = np.abs(np.asarray(ft["survivor_cal_offset_m"], float).reshape(-1, 3))
    cal_fell = np.abs(np.asarray([f["cal_offset_m"] for f in ft["falls"]], float).reshape(-1, 3))
    # per axis: the mean over fallen robots of the fraction of survivors with a smaller |error| (0.5: no difference)
    cal_rank = ([float((cal_ok[None, :, a] < cal_fell[:, None, a]).mean()) for a in range(3)]
                if cal_ok.size and cal_fell.size else [])
    return {"model": result.get("model"), "falls": len(rows), "survivor_steps": env["n"], "z_min": z_min,
            "directions": dict(Counter(r["direction"] for r in rows)),
            "first_sensor_counts": sorted(((g, len(v), float(np.median(v))) for g, v in first_groups.items()),
                                          key=lambda r: -r[1]),
            "est_heading_err_normal_deg": [float(env["mean"][head]), float(env["std"][head])],
            "max_abs_est_heading_err_deg": max((r["max_abs_est_heading_err_deg"] for r in rows), default=float("nan")),
            "max_est_error_z": max((r["max_est_error_z"] for r in rows), default=float("nan")),
            "signal_counts": [(n, c, float(np.median(leads[n]))) for n, c in first_names.most_common()],
            "cal_abs_mean_fell_m": cal_fell.mean(axis=0).tolist() if cal_fell.size else [],
            "cal_abs_mean_ok_m": cal_ok.mean(axis=0).tolist() if cal_ok.size else [],
            "cal_rank_fell_among_ok": cal_rank, "rows": rows}


def _print(a: dict[str, Any]) -> None:
    print(f"{a['model']}: {a['falls']} falls; envelope from {a['survivor_steps']} survivor steps; |z| >= {a['z_min']}")
    print(f"{'kind':5s} {'seed':>6s} {'#':>3s} {'t s':>6s} {'x m':>6s} {'dir':>8s}  first deviations (signal lead s z)")
    for r in a["rows"]:
        dev = "; ".join(f"{n} {lead:.2f} {z:+.1f}" for n, lead, z in r["first_deviations"][:4])
        print(f"{r['kind']:5s} {r['batch_seed']:6d} {r['index']:3d} {r['fall_time_s']:6.2f} {r['fall_x_m']:6.2f} "
              f"{r['direction']:>8s}  {dev}")
    print("directions:", a["directions"])
    print("sensor that deviated first (falls, median lead s):",
          ", ".join(f"{g} {c} ({lead:.2f})" for g, c, lead in a["first_sensor_counts"]))
    m, sd = a["est_heading_err_normal_deg"]
    print(f"world model until the last 0.2 s: |heading error| <= {a['max_abs_est_heading_err_deg']:.1f} deg "
          f"(normal {m:+.2f} +- {sd:.2f}), its errors within {a['max_est_error_z']:.1f} SD")
    print("signals that deviated (count, median lead s):")
    for n, c, lead in a["signal_counts"][:15]:
        print(f"  {n:28s} {c:3d} {lead:5.2f}")
    if a["cal_rank_fell_among_ok"]:
        f, o = a["cal_abs_mean_fell_m"], a["cal_abs_mean_ok_m"]
        print("calibration |error| mm, fallen vs survivors: " + ", ".join(
            f"{ax} {1000 * f[i]:.2f} vs {1000 * o[i]:.2f} (rank {a['cal_rank_fell_among_ok'][i]:.2f})"
            for i, ax in enumerate("xyz")))


def plot(result: dict[str, Any], path: Path) -> None:
    """Lean forward/right, world-model heading error and both-feet-off of every fall vs time to it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ft = result["fall_traces"]
    head = ft["signal_names"].index("est_heading_err_deg")
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for f in ft["falls"]:
        t = np.asarray(f["t_s"]) - f["fall_time_s"]
        ax[0].plot(t, f["lean_fwd_deg"], lw=0.8)
        ax[1].plot(t, f["lean_right_deg"], lw=0.8)
        ax[2].plot(np.asarray(f["step_t_s"]) - f["fall_time_s"], np.asarray(f["signals"])[:, head], lw=0.8)
        ax[3].plot(t, (~np.asarray(f["feet_contact"], bool).any(axis=1)).astype(float) + 0.02 * len(ax[3].lines), lw=0.8)
    for a, label in zip(ax, ("forward lean deg", "right lean deg", "world-model heading error deg", "both feet off")):
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    ax[-1].set_xlabel("time to the fall s")
    fig.suptitle(f"{Path(str(result.get('model'))).name}: {len(ft['falls'])} falls")
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("eval", type=Path, help="agent-eval sprint --fall-traces JSON")
    ap.add_argument("--z", type=float, default=4.0, help="deviation threshold in survivor standard deviations")
    ap.add_argument("--plot", type=Path, default=None, help="write the falls' traces to this PNG")
    ap.add_argument("--out", type=Path, default=None, help="write the anatomy as JSON")
    args = ap.parse_args()
    try:
        result = json.loads(args.eval.read_text())
    except (OSError, ValueError) as e:
        raise SystemExit(f"{args.eval}: cannot read an agent-eval JSON ({e})") from None
    if "fall_traces" not in result:
        raise SystemExit(f"{args.eval}: no fall_traces (run agent-eval sprint with --fall-traces)")
    a = anatomy(result, args.z)
    _print(a)
    if args.out is not None:
        args.out.write_text(json.dumps(a, indent=1) + "\n")
    if args.plot is not None:
        plot(result, args.plot)
        print("wrote", args.plot)


if __name__ == "__main__":
    main()
