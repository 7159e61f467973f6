"""A checked ONNX policy over a batch of observations (N, D) -> actions (N, B)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agent.policy.metadata import ModelError, PolicyMetadata
from agent.policy.onnx_policy import INPUT_NAME, OUTPUT_NAME
from agent.robot import nao



class BatchPolicy:
    """Deterministic policy of an ``agent-export`` ONNX file; ``metadata`` is its PolicyMetadata."""

    def __init__(self, path: Path, session: object, metadata: PolicyMetadata) -> None:
        self.path = Path(path)
        self.metadata = metadata
        self._session = session

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out = self._session.run([OUTPUT_NAME], {INPUT_NAME: np.asarray(obs, np.float32)})[0]  # type: ignore[attr-defined]
        return np.clip(out, -1.0, 1.0)


def load_batch_policy(path: str | Path, behavior: str | None = None) -> BatchPolicy:
    """Open ``path`` (one onnxruntime thread) and check its metadata against its robot type.

    Raises ``ModelError`` naming the file for a missing/unreadable file, a behaviour other
    than ``behavior`` or an observation/joint layout the simulator loop does not produce.
    """
    import onnxruntime as ort

    from agent.observation import OBS_LAYOUT_VERSION, observation_size

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: model file not found")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    try:
        sess = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime has its own exception types
        raise ModelError(f"{path}: not a readable ONNX model ({type(e).__name__})") from None
    meta = PolicyMetadata.from_props(dict(sess.get_modelmeta().custom_metadata_map), source=str(path))
    if behavior is not None and meta.behavior != behavior:
        raise ModelError(f"{path}: made for behaviour {meta.behavior!r}, not {behavior!r}")
    robot = nao(meta.robot_type)
    meta.check(robot_type=meta.robot_type, obs_layout_version=str(OBS_LAYOUT_VERSION), obs_dim=observation_size(robot),
               joint_order=tuple(robot.body_joint_names), source=str(path))
    return BatchPolicy(path, sess, meta)
