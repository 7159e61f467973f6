"""``agent-export``: a training checkpoint -> an ONNX policy with its metadata.

The graph is the deterministic policy with the observation normalisation folded in::

    action = clip(action_net(pi_mlp(clip((obs - mean) / sqrt(var + eps), -c, c))), -1, 1)

input ``obs`` (batch, obs_dim) float32, output ``action`` (batch, act_dim) float32, and
``PolicyMetadata`` (agent.policy.metadata) in ``metadata_props``.

    agent-export runs/sprint_type0 models/sprint_type0.onnx [--orientation-bias-deg D]
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agent.cli_args import count
from agent.policy.metadata import PolicyMetadata
from agent.policy.onnx_policy import INPUT_NAME, OUTPUT_NAME, store_metadata
from training.checkpoint import INIT_KEYS, checkpoint_dir, read_state
from training.ppo import MODEL_FILE, read_normalization

log = logging.getLogger(__name__)

OPSET = 17


class DeterministicPolicy(nn.Module):
    """Normalise -> SB3 policy MLP -> mean action -> clip to [-1, 1]."""

    def __init__(self, policy: Any, obs_mean: np.ndarray, obs_var: np.ndarray, epsilon: float, clip_obs: float) -> None:
        super().__init__()
        self.register_buffer("obs_mean", torch.as_tensor(obs_mean, dtype=torch.float32))
        self.register_buffer("obs_inv_std", torch.as_tensor(1.0 / np.sqrt(obs_var + epsilon), dtype=torch.float32))
        self.clip_obs = float(clip_obs)
        self.features = policy.pi_features_extractor if hasattr(policy, "pi_features_extractor") else policy.features_extractor
        self.pi_net = policy.mlp_extractor.policy_net
        self.action_net = policy.action_net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.clamp((obs - self.obs_mean) * self.obs_inv_std, -self.clip_obs, self.clip_obs)
        return torch.clamp(self.action_net(self.pi_net(self.features(x))), -1.0, 1.0)


def load_normalization(ckpt: Path) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(mean, var, epsilon, clip_obs) of the checkpoint's VecNormalize (identity if absent)."""
    vn = read_normalization(ckpt)
    if vn is None or not vn.norm_obs:
        return np.zeros(0), np.ones(0), 0.0, np.inf
    return np.asarray(vn.obs_rms.mean), np.asarray(vn.obs_rms.var), float(vn.epsilon), float(vn.clip_obs)


def policy_module(checkpoint: Path) -> DeterministicPolicy:
    """The exportable torch module of a checkpoint (eval mode, CPU)."""
    from stable_baselines3 import PPO

    ckpt = checkpoint_dir(checkpoint)
    model = PPO.load(ckpt / MODEL_FILE, device="cpu")
    mean, var, eps, clip = load_normalization(ckpt)
    obs_dim = model.observation_space.shape[0]
    if mean.size == 0:
        mean, var, eps, clip = np.zeros(obs_dim), np.ones(obs_dim), 0.0, 1e30
    return DeterministicPolicy(model.policy, mean, var, eps, clip).eval()


def build_metadata(state: dict[str, Any], obs_dim: int, act_dim: int, orientation_bias_deg: float | None = None) -> PolicyMetadata:
    """``PolicyMetadata`` from a checkpoint's ``state.json``."""
    training = {
        "commands": state.get("commands", []),
        "steps": int(state.get("steps", 0)),
        "wall_time_s": float(state.get("wall_time_s", 0.0)),
        "seed": state.get("seed"),
        "ppo": state.get("ppo", {}),
        "task_config": state.get("task_config", {}),
        "randomization": state.get("randomization", {}),
    }
    for key in INIT_KEYS:
        if key in state:
            training[key] = state[key]
    bias = float(state.get("orientation_bias_deg", 0.0)) if orientation_bias_deg is None else float(orientation_bias_deg)
    return PolicyMetadata(
        behavior=str(state["task"]),
        robot_type=int(state["robot_type"]),
        obs_layout_version=str(state["obs_layout_version"]),
        obs_dim=int(obs_dim),
        act_dim=int(act_dim),
        joint_order=tuple(state["joint_order"]),
        k=float(state.get("k", 7.0)),
        action_period_cycles=int(state.get("action_period_cycles", 3)),
        orientation_bias_deg=bias,
        physics_hash=str(state.get("physics_hash", "")),
        zpredictor=str(state.get("zpredictor", "")),
        training=training,
    )


def export_onnx(checkpoint: Path, out_path: Path, orientation_bias_deg: float | None = None) -> PolicyMetadata:
    """Write ``out_path`` (ONNX + metadata); returns the metadata written."""
    import onnx

    ckpt = checkpoint_dir(checkpoint)
    state = read_state(ckpt)
    module = policy_module(ckpt)
    obs_dim = int(module.obs_mean.shape[0])
    act_dim = int(module.action_net.out_features)
    meta = build_metadata(state, obs_dim, act_dim, orientation_bias_deg)
    if act_dim != len(meta.joint_order):
        raise ValueError(f"policy has {act_dim} outputs but the checkpoint names {len(meta.joint_order)} joints")
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    dummy = torch.zeros(1, obs_dim, dtype=torch.float32)
    torch.onnx.export(
        module, (dummy,), str(out_path), input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
        dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}}, opset_version=OPSET, dynamo=False,
    )
    model = onnx.load(str(out_path))
    store_metadata(model, meta)
    onnx.checker.check_model(model)
    onnx.save(model, str(out_path))
    _ship_zpredictor(state, out_path)
    log.info("exported %s (%d steps) -> %s", ckpt, meta.training["steps"], out_path)
    return meta


def _ship_zpredictor(state: dict[str, Any], out_path: Path) -> None:
    """Copy the run's z-predictor next to the exported model (the metadata names it there)."""
    import shutil

    name, src = str(state.get("zpredictor", "")), str(state.get("zpredictor_path", ""))
    if not name:
        return
    dst = out_path.parent / name
    if dst.is_file():
        return
    if not src or not Path(src).is_file():
        log.warning("the policy names z-predictor %s but it is neither next to %s nor at %r: copy it there", name, out_path, src)
        return
    shutil.copyfile(src, dst)
    log.info("copied z-predictor %s -> %s", src, dst)


def read_metadata(onnx_path: Path) -> PolicyMetadata:
    """The ``PolicyMetadata`` of an ONNX policy (via onnxruntime, as the runtime reads it)."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    return PolicyMetadata.from_props(dict(sess.get_modelmeta().custom_metadata_map), source=str(onnx_path))


def main(argv: list[str] | None = None) -> int:
    """``agent-export``: write a checkpoint's policy as ONNX; returns the exit status."""
    p = argparse.ArgumentParser(prog="agent-export", description="Export a training checkpoint as an ONNX policy.")
    p.add_argument("checkpoint", type=Path, help="run directory or its checkpoint/ directory")
    p.add_argument("out", type=Path, help="output .onnx file")
    p.add_argument("--orientation-bias-deg", type=float, default=None, help="override the measured heading bias correction")
    p.add_argument("--measure-bias", type=count, default=0, metavar="EPISODES",
                   help="sprint: measure the heading bias over this many episodes and store it (paper §4.1)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        meta = export_onnx(args.checkpoint, args.out, args.orientation_bias_deg)
    except (FileNotFoundError, KeyError, ValueError) as e:
        log.error("%s", e)
        return 1
    log.info("behavior=%s robot_type=%d obs_dim=%d act_dim=%d", meta.behavior, meta.robot_type, meta.obs_dim, meta.act_dim)
    if args.measure_bias > 0:
        from training.orientation_bias import measure_and_store

        if measure_and_store(args.out, args.measure_bias) is None:
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
