"""An ensemble of exported policies as one ONNX policy: the mean of their actions.

Every member reads the same ``obs`` and the ensemble's ``action`` is the mean of the
members' (each already clipped to [-1, 1], so the mean is too)::

    action = (1 / n) * sum_i member_i(obs)

Members must be made for the same thing: the same behaviour, robot type, observation
layout and width, joint order, indirect-control divisor, action period, physics hash and
z-predictor (and, for stop models, the same hand-over gate), in the default ONNX opset 17,
none of them an ensemble itself; otherwise the ensemble is refused with the reason. A named
z-predictor file must be the same next to every member and is copied next to the ensemble.
The orientation-bias correction starts as the mean of the members' and should be measured
on the ensemble (``--measure-bias``), since one correction now feeds every member. The
runtime loads an ensemble like any policy.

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
from agent.policy.onnx_policy import INPUT_NAME, OUTPUT_NAME, model_metadata, save_policy_graph

log = logging.getLogger(__name__)

# metadata fields that may differ between members; every other field must agree
FREE_FIELDS = ("orientation_bias_deg", "training")
OPSET = 17  # the ensemble's opset (``save_policy_graph``): members must use the same, so no node changes meaning


def load_member(path: Path) -> tuple["object", PolicyMetadata]:
    """(onnx.ModelProto, metadata) of a member policy; raises ModelError naming the file and the reason."""
    import onnx

    try:
        model = onnx.load(str(path))
    except FileNotFoundError:
        raise ModelError(f"{path}: no such file") from None
    except Exception as e:  # onnx raises DecodeError & co. on a corrupt file
        raise ModelError(f"{path}: not an ONNX model ({e})") from None
    meta = model_metadata(model, str(path))
    opsets = {(o.domain or "", int(o.version)) for o in model.opset_import}
    if opsets != {("", OPSET)}:
        raise ModelError(f"{path}: uses opsets {sorted(opsets)}, an ensemble is built in the default opset {OPSET} only")
    if "ensemble_of" in meta.training:
        raise ModelError(f"{path}: is an ensemble itself; join its members instead (they would be weighted unevenly)")
    names_in = [i.name for i in model.graph.input]
    names_out = [o.name for o in model.graph.output]
    if names_in != [INPUT_NAME] or names_out != [OUTPUT_NAME]:
        raise ModelError(f"{path}: needs one input {INPUT_NAME!r} and one output {OUTPUT_NAME!r}, has {names_in} -> {names_out}")
    return model, meta


def check_compatible(metas: list[PolicyMetadata], paths: list[Path]) -> None:
    """Raise ModelError (naming the member and the fields) unless every member matches the first."""
    first = dataclasses.asdict(metas[0])
    for meta, path in zip(metas[1:], paths[1:]):
        other = dataclasses.asdict(meta)
        differ = [k for k in first if k not in FREE_FIELDS and first[k] != other[k]]
        if differ:
            raise ModelError(f"{path}: cannot join an ensemble with {paths[0]}: "
                             + "; ".join(f"{k} {other[k]!r} != {first[k]!r}" for k in differ))


def _ship_zpredictor(meta: PolicyMetadata, members: list[Path], out_path: Path) -> None:
    """The runtime looks for the members' z-predictor next to the model: every member's file must
    be the same, and it is copied next to ``out_path`` (refused if a different one is there)."""
    import shutil

    if not meta.zpredictor:
        return
    files = [p.parent / meta.zpredictor for p in members]
    for f in files:
        if not f.is_file():
            raise ModelError(f"{f.parent}: the members name z-predictor {meta.zpredictor!r}, but it is not there")
    digest = {_sha256(f) for f in files}
    if len(digest) > 1:
        raise ModelError(f"the members' z-predictor files {meta.zpredictor!r} differ: {', '.join(map(str, files))}")
    dst = out_path.parent / meta.zpredictor
    if dst.is_file() and _sha256(dst) not in digest:
        raise ModelError(f"{dst}: another z-predictor of that name is already there")
    if not dst.is_file():
        shutil.copyfile(files[0], dst)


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
    import onnx
    from onnx import helper, numpy_helper

    members = [Path(p) for p in members]
    out_path = Path(out_path)
    if len(members) < 2:
        raise ModelError("an ensemble needs at least two member models")
    if any(p.resolve() == out_path.resolve() for p in members):
        raise ModelError(f"{out_path}: is one of the members; write the ensemble to another file")
    loaded = [load_member(p) for p in members]
    metas = [meta for _, meta in loaded]
    check_compatible(metas, members)
    nodes, inits, outputs = [], [], []
    for i, (model, _) in enumerate(loaded):
        prefix = f"m{i}/"

        def rename(name: str, prefix: str = prefix) -> str:
            return name if name in ("", INPUT_NAME) else prefix + name

        for init in model.graph.initializer:
            inits.append(numpy_helper.from_array(numpy_helper.to_array(init), rename(init.name)))
        for j, node in enumerate(model.graph.node):
            copy = helper.make_node(node.op_type, [rename(x) for x in node.input], [rename(x) for x in node.output],
                                    name=prefix + (node.name or f"node{j}"), domain=node.domain or None)
            copy.attribute.extend(node.attribute)
            nodes.append(copy)
        outputs.append(rename(OUTPUT_NAME))
    inits.append(numpy_helper.from_array(np.array(1.0 / len(members), np.float32), "ensemble/weight"))
    nodes.append(helper.make_node("Sum", outputs, ["ensemble/sum"], name="ensemble/Sum"))
    nodes.append(helper.make_node("Mul", ["ensemble/sum", "ensemble/weight"], [OUTPUT_NAME], name="ensemble/Mul"))
    first = loaded[0][0].graph
    graph = helper.make_graph(nodes, "ensemble", list(first.input), list(first.output), inits)
    meta = ensemble_metadata(metas, members, command)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    _ship_zpredictor(meta, members, out_path)
    try:
        save_policy_graph(graph, meta, out_path)
    except onnx.checker.ValidationError as e:
        raise ModelError(f"{out_path}: the joined graph is not a valid ONNX model ({e})") from None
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
    except (ModelError, OSError) as e:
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
