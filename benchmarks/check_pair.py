"""The shipping rule for a sprint + stop pair (any robot type), in one command.

    .venv/bin/python benchmarks/check_pair.py --sprint-model S.onnx --stop-model P.onnx \
        [--sprint-episodes 1000] [--demos 10] --out benchmarks/check_pair_X.json

The rule (fixed in session 8, before any of these pairs was measured; the field-end check was
added in session 42, after the pairs it was first run on had been measured): with the hand-over
gate the stop model records,

* at most 2/100 falls stopping from top speed (4.0 s of sprint) with seed 7, and with seed 0;
* at most 7/240 over the paper's sweep (0.42-1.80 s, 10 per extent, seed 0);
* (since session 42) at most 2/100 falls after the hand-over stopping from 13.5 s of sprint
  (seed 0), near the far goal, where the 20-s demo stops: the ensemble sprint's stops fell
  there 2-4/100 in the batched evaluation and 3/30 in seeded demos while falling 1/100
  from 4.0 s; the pair shipped until then (177.50M sprint + ``runs/stop_type0_t50`` 7.51M stop)
  1/100 (and one sprint fall before the hand-over, which is the sprint's business, not this
  check's: its ``episodes`` are the hand-overs, ``sprint_falls`` the runs that fell before one).
  Pairs checked before session 42 (types 1-4's shipped ones among them) never ran it;
* the demos stand: ``agent --behavior sprint --seconds 20`` and ``--target -4 0`` end with
  0 falls (``--demos`` runs of each). Ten runs of each since session 16 (three before): the
  103.10M type-0 sprint with its fine-tuned stop stood in 3 of 3 target demos in session 15
  and fell in 5 of 20 in session 16. Until session 42 every run used the embedded simulator's
  seed 0 and the runs differed only by when the agent connected (the vision phase), which
  often gave one case ten times (all ten end points equal); since session 42 run ``i`` uses
  ``--sim-seed i`` (its own vision noise, calibration offset and beam noise), so the ten are
  ten cases. The vision phase still depends on when the agent connects (the embedded server,
  like the real one, idles at 50 Hz until then), so a rerun is not the same ten runs. Demo 0
  runs on seed 0, the default of ``agent --behavior sprint``.

The sprint's own figures (``agent-eval sprint``, 28 m runs + magma runs) are measured and
reported beside them (``--sprint-episodes``; 0 skips them).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from agent.cli_args import count, positive_int
from evaluation.evaluate import evaluate_sprint, evaluate_stop, json_safe, parse_extents
from evaluation.policy import load_batch_policy

STOP_CHECKS = (  # name, extents, episodes per extent, seed, most falls allowed, count the sprint's falls too
    ("top_seed7", "4.0", 100, 7, 2, True),
    ("top_seed0", "4.0", 100, 0, 2, True),
    ("sweep_seed0", "0.42:1.80:0.06", 10, 0, 7, True),
    ("field_end_seed0", "13.5", 100, 0, 2, False),
)
DEMOS = (("sprint_20s", ["--seconds", "20"]), ("target_-4_0", ["--target", "-4", "0", "--seconds", "20"]))


def _span(rows: list[dict[str, Any]], key: str) -> list[float | None]:
    """[min, max] of ``key`` over the extents' rows (None when there are none)."""
    vals = [r[key] for r in rows]
    return [min(vals), max(vals)] if vals else [None, None]


def _demo(models: Path, robot_type: int, extra: list[str], sim_seed: int) -> dict[str, Any]:
    """One ``agent --behavior sprint`` run on the embedded simulator (seed ``sim_seed``) with the pair in ``models``."""
    agent = Path(sys.executable).with_name("agent")
    out = subprocess.run([str(agent), "--behavior", "sprint", "--robot-type", str(robot_type), "--models-dir", str(models),
                          "--sim-seed", str(sim_seed), "--json", *extra],
                         capture_output=True, text=True, check=True)
    s = json.loads(out.stdout.strip().splitlines()[-1])
    return {"sim_seed": sim_seed, **{k: s[k] for k in ("falls", "distance_m", "avg_speed_mps", "end_xy_m", "behaviors_run")}}


def check_pair(sprint_model: str, stop_model: str, sprint_episodes: int = 1000, demos: int = 10,
               workers: int = 2, stop_checks: bool = True) -> dict[str, Any]:
    """Every check of the rule, each with its falls, limit and verdict; ``passed`` for all of them
    (``stop_checks=False``: the demos only, a quick look that is not the rule's verdict)."""
    result: dict[str, Any] = {"sprint_model": sprint_model, "stop_model": stop_model, "checks": {},
                              "stop_checks": stop_checks}
    if sprint_episodes:
        sp = evaluate_sprint(sprint_model, sprint_episodes, workers=workers, progress=False)
        result["sprint"] = {k: sp[k] for k in ("episodes", "falls", "finished", "magma_episodes", "magma_falls",
                                               "magma_speed_mps", "magma_speed_sd_mps", "speed_28m_mps",
                                               "heading_dev_mean_deg", "heading_dev_sd_deg", "flight_fraction",
                                               "orientation_bias_deg")}
    for name, extents, per, seed, limit, with_sprint in STOP_CHECKS if stop_checks else ():
        r = evaluate_stop(sprint_model, stop_model, parse_extents(extents), per, workers=workers, seed=seed, progress=False)
        rows = [e for e in r["extents"] if e["stop_distance_m"] is not None]
        sprint_falls = r.get("sprint_falls", 0)
        left_out = 0 if with_sprint else sprint_falls  # runs that fell before a hand-over: not this check's
        falls = r["falls"] - left_out
        result["checks"][name] = {
            "falls": falls, "episodes": r["episodes"] - left_out, "limit": limit, "passed": falls <= limit,
            "sprint_falls": sprint_falls, "gate": r.get("gate"),
            "max_speed_mps": _span(rows, "max_speed_mps")[1],
            "stop_distance_m": _span(rows, "stop_distance_m"), "rotation_deg": _span(rows, "rotation_deg")}
    t = load_batch_policy(sprint_model, "sprint").metadata.robot_type
    result["robot_type"] = t
    with tempfile.TemporaryDirectory() as tmp:
        models = Path(tmp)
        shutil.copy(sprint_model, models / f"sprint_type{t}.onnx")
        shutil.copy(stop_model, models / f"stop_type{t}.onnx")
        for name, extra in DEMOS:
            runs = [_demo(models, t, extra, i) for i in range(demos)]
            result["checks"][f"demo_{name}"] = {"falls": sum(r["falls"] for r in runs), "episodes": len(runs), "limit": 0,
                                                "passed": all(r["falls"] == 0 and r["behaviors_run"][-1] == "stand" for r in runs),
                                                "runs": runs}
    result["passed"] = all(c["passed"] for c in result["checks"].values())
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sprint-model", required=True)
    ap.add_argument("--stop-model", required=True)
    ap.add_argument("--sprint-episodes", type=count, default=1000, help="the sprint's own figures (0: skip them)")
    ap.add_argument("--demos", type=count, default=10, help="runs of each demo, run i on simulator seed i")
    ap.add_argument("--workers", type=positive_int, default=2)
    ap.add_argument("--demos-only", action="store_true",
                    help="the demos only: no stop evaluations, no sprint figures (not the rule's verdict)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.demos_only and args.demos == 0:
        ap.error("--demos-only with --demos 0 checks nothing")
    res = json_safe(check_pair(args.sprint_model, args.stop_model, 0 if args.demos_only else args.sprint_episodes,
                               args.demos, args.workers, stop_checks=not args.demos_only))
    if args.out:
        args.out.write_text(json.dumps(res, indent=1) + "\n")
    for name, c in res["checks"].items():
        print(f"{name:>20}: {c['falls']}/{c['episodes']} falls (limit {c['limit']}) {'ok' if c['passed'] else 'FAIL'}")
    if "sprint" in res:
        s = res["sprint"]
        print(f"{'sprint':>20}: {s['falls']}/{s['episodes']} falls, magma {s['magma_speed_mps']:.3f} m/s "
              f"({s['magma_falls']}/{s['magma_episodes']} falls), 28 m {s['speed_28m_mps']:.3f} m/s")
    verdict = "PASS" if res["passed"] else "FAIL"
    print(verdict if not args.demos_only else f"{verdict} (demos only: not the rule's verdict)")
    return 0 if res["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
