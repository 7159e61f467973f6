"""An ensemble of exported policies as one ONNX policy: the mean of their actions.

Every member reads the same ``obs`` and the ensemble's ``action`` is the mean of the
members' (each already clipped to [-1, 1], so the mean is too)::

    action = (1 / n) * sum_i member_i(obs)

Members must be made for the same thing: the same behaviour, robot type, observation
layout and width, joint order, indirect-control divisor, action period, physics hash and
z-predictor (and, for stop models, the same hand-over gate); otherwise the ensemble is
refused with the fields that differ. The orientation-bias correction starts as the mean
of the members' and should be measured on the ensemble (``--measure-bias``), since one
correction now feeds every member. The runtime loads an ensemble like any policy.

Members from one training run (exports a few million steps apart) are what this is for:
averaging their actions evens out the step-to-step differences that each one's rare falls
come from, at n times the (tiny) inference cost. Averaging their *weights* instead is not
the same policy and was tried: ``docs/training.md``, "Session 41".

    python -m training.ensemble OUT.onnx A.onnx B.onnx C.onnx [--measure-bias 50]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import logging
from pathlib import Path

import numpy as np

from agent.cli_args import count
from agent.policy.metadata import ModelError, PolicyMetadata
from agent.policy.onnx_policy import INPUT_NAME, OUTPUT_NAME, save_policy_graph

log = logging.getLogger(__name__)

# metadata fields that may differ between members; every other field must agree
FREE_FIELDS = ("orientation_bias_deg", "training")


def _load_member(path: Path) -> tuple["object", PolicyMetadata]:
    import onnx

    try:
        model = onnx.load(str(path))
    except FileNotFoundError:
        raise ModelError(f"{path}: no such file") from None
    except Exception as e:  # onnx raises DecodeError & co. on a corrupt file
        raise ModelError(f"{path}: not an ONNX model ({e})") from None
    meta = PolicyMetadata.from_props({p.key: p.value for p in model.metadata_props}, source=str(path))
    names_in = [i.name for i in model.graph.input]
    names_out = [o.name for o in model.graph.output]
    if names_in != [INPUT_NAME] or names_out != [OUTPUT_NAME]:
        raise ModelError(f"{path}: needs one input {INPUT_NAME!r} and one output {OUTPUT_NAME!r}, has {names_in} -> {names_out}")
    return model, meta


def _check_compatible(metas: list[PolicyMetadata], paths: list[Path]) -> None:
    first = dataclasses.asdict(metas[0])
    for meta, path in zip(metas[1:], paths[1:]):
        other = dataclasses.asdict(meta)
        differ = [k for k in first if k not in FREE_FIELDS and first[k] != other[k]]
        if differ:
            raise ModelError(f"{path}: cannot join an ensemble with {paths[0]}: "
                             + "; ".join(f"{k} {other[k]!r} != {first[k]!r}" for k in differ))


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def ensemble_metadata(metas: list[PolicyMetadata], paths: list[Path], command: str = "") -> PolicyMetadata:
    """The ensemble's metadata: member 0's, with the members' mean bias and their training
    records (file name, SHA-256, steps, wall time, commands) under ``training["ensemble_of"]``."""
    last = max(range(len(metas)), key=lambda i: int(metas[i].training.get("steps", 0)))
    training = {
        "commands": list(metas[last].training.get("commands", [])) + ([command] if command else []),
        "steps": int(metas[last].training.get("steps", 0)),
        "wall_time_s": float(metas[last].training.get("wall_time_s", 0.0)),
        "ensemble_of": [{"file": p.name, "sha256": _sha256(p), **m.training} for m, p in zip(metas, paths)],
    }
    bias = sum(m.orientation_bias_deg for m in metas) / len(metas)
    return dataclasses.replace(metas[0], orientation_bias_deg=bias, training=training)


def ensemble_onnx(members: list[Path], out_path: Path, command: str = "") -> PolicyMetadata:
    """Write the action-mean ensemble of ``members`` (ONNX policies) to ``out_path``; returns its
    metadata. Raises ModelError naming the member and the reason if one cannot be used."""
    from onnx import helper, numpy_helper

    members = [Path(p) for p in members]
    if len(members) < 2:
        raise ModelError("an ensemble needs at least two member models")
    loaded = [_load_member(p) for p in members]
    metas = [meta for _, meta in loaded]
    _check_compatible(metas, members)
    nodes, inits, outputs = [], [], []
    for i, (model, _) in enumerate(loaded):
        prefix = f"m{i}/"

        def rename(name: str, prefix: str = prefix) -> str:
            return name if name in ("", INPUT_NAME) else prefix + name

        for init in model.graph.initializer:
            inits.append(numpy_helper.from_array(numpy_helper.to_array(init), rename(init.name)))
        for node in model.graph.node:
            copy = helper.make_node(node.op_type, [rename(x) for x in node.input], [rename(x) for x in node.output],
                                    name=prefix + node.name, domain=node.domain or None)
            copy.attribute.extend(node.attribute)
            nodes.append(copy)
        outputs.append(rename(OUTPUT_NAME))
    inits.append(numpy_helper.from_array(np.array(1.0 / len(members), np.float32), "ensemble/weight"))
    nodes.append(helper.make_node("Sum", outputs, ["ensemble/sum"], name="ensemble/Sum"))
    nodes.append(helper.make_node("Mul", ["ensemble/sum", "ensemble/weight"], [OUTPUT_NAME], name="ensemble/Mul"))
    first = loaded[0][0].graph
    graph = helper.make_graph(nodes, "ensemble", list(first.input), list(first.output), inits)
    meta = ensemble_metadata(metas, members, command)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    save_policy_graph(graph, meta, out_path)
    log.info("ensemble of %d %s policies -> %s", len(members), meta.behavior, out_path)
    return meta


def main(argv: list[str] | None = None) -> int:
    """``python -m training.ensemble OUT MEMBER...``; returns the exit status."""
    import shlex
    import sys

    p = argparse.ArgumentParser(prog="python -m training.ensemble",
                                description="Join exported policies into one ONNX policy that averages their actions.")
    p.add_argument("out", type=Path, help="the ensemble's ONNX file")
    p.add_argument("members", type=Path, nargs="+", help="exported policies (.onnx), at least two")
    p.add_argument("--measure-bias", type=count, default=0, metavar="EPISODES",
                   help="sprint: measure the ensemble's heading bias over this many episodes and store it (paper §4.1)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    command = shlex.join(["python", "-m", "training.ensemble", *(sys.argv[1:] if argv is None else argv)])
    try:
        meta = ensemble_onnx(args.members, args.out, command)
    except ModelError as e:
        log.error("%s", e)
        return 1
    if args.measure_bias > 0:
        from training.orientation_bias import measure_and_store

        if measure_and_store(args.out, args.measure_bias) is None:
            return 1
    log.info("%s: %s for type %d from %d members", args.out, meta.behavior, meta.robot_type, len(args.members))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
