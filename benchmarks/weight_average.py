"""Weight average of exported policies of one run (a "model soup"), for comparison with
``training.ensemble``'s action average (docs/training.md, "Session 41"; it did worse).

Each export is ``clip((obs - mu) * s) -> W1, b1 -> tanh -> ...``. Their normalisations differ,
so the first layer is first rewritten in raw-observation units (``W1 * s``, ``b1 - (W1 * s) @ mu``;
exact while the input clip is inactive), then every tensor is averaged, and the first layer
is put back in the averaged normalisation's units. The metadata is the first member's; the
orientation correction is then measured (``python -m training.orientation_bias OUT --write``).

    .venv/bin/python benchmarks/weight_average.py OUT.onnx A.onnx B.onnx C.onnx
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def weight_average(members: list[Path], out: Path) -> None:
    """Write the weight average of ``members`` (same graph) to ``out``."""
    import onnx
    from onnx import numpy_helper

    from training.ensemble import check_compatible, load_member

    paths = [Path(p) for p in members]
    loaded = [load_member(p) for p in paths]  # refused like an ensemble's members
    check_compatible([meta for _, meta in loaded], paths)
    models = [model for model, _ in loaded]
    params = [{i.name: numpy_helper.to_array(i).astype(np.float64) for i in m.graph.initializer} for m in models]
    raw_w = [p["pi_net.0.weight"] * p["obs_inv_std"][None, :] for p in params]
    raw_b = [p["pi_net.0.bias"] - w @ p["obs_mean"] for p, w in zip(params, raw_w)]
    avg = {k: np.mean([p[k] for p in params], axis=0) for k in params[0]}
    w, b = np.mean(raw_w, axis=0), np.mean(raw_b, axis=0)
    avg["pi_net.0.weight"] = w / avg["obs_inv_std"][None, :]
    avg["pi_net.0.bias"] = b + w @ avg["obs_mean"]
    base = models[0]
    for init in base.graph.initializer:
        init.CopyFrom(numpy_helper.from_array(avg[init.name].astype(np.float32), init.name))
    onnx.save(base, str(out))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", type=Path)
    p.add_argument("members", type=Path, nargs="+")
    a = p.parse_args(argv)
    weight_average(a.members, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
