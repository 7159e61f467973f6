"""Load a policy ONNX file for one robot and run it (CPU, one thread, low latency).

``load_policy`` checks the file's ``PolicyMetadata`` against the robot type, the
observation layout (version, dim) and the joint order; any problem -- missing file,
not ONNX, no/invalid metadata, made for something else, wrong tensor shapes -- is a
``ModelError`` whose message starts with the file name.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from agent.policy.metadata import ModelError, PolicyMetadata
from agent.robot import RobotSpec

log = logging.getLogger(__name__)

INPUT_NAME = "obs"
OUTPUT_NAME = "action"


def model_path(behavior: str, robot_type: int, models_dir: Path | None = None) -> Path:
    """Where the model of ``behavior`` for ``robot_type`` lives: ``models/<behavior>_type<T>.onnx``."""
    if models_dir is None:
        from agent.paths import models_dir as _models_dir

        models_dir = _models_dir()
    return Path(models_dir) / f"{behavior}_type{robot_type}.onnx"


def _observation_layout(robot: RobotSpec) -> tuple[str, int]:
    """(layout version, dim) of the runtime's observation builder for ``robot``."""
    from agent.observation import OBS_LAYOUT_VERSION, observation_size

    return str(OBS_LAYOUT_VERSION), int(observation_size(robot))


class OnnxPolicy:
    """A checked policy: ``act(obs) -> x`` in [-1, 1], one row in, one row out."""

    def __init__(self, path: Path, session: "object", metadata: PolicyMetadata) -> None:
        self.path = path
        self.metadata = metadata
        self._session = session
        self._obs = np.zeros((1, metadata.obs_dim), np.float32)
        self._feed = {INPUT_NAME: self._obs}
        self._outputs = [OUTPUT_NAME]

    @property
    def obs_dim(self) -> int:
        return self.metadata.obs_dim

    @property
    def act_dim(self) -> int:
        return self.metadata.act_dim

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action for one observation (obs_dim,) -> (act_dim,), clipped to [-1, 1]."""
        self._obs[0] = obs
        out = self._session.run(self._outputs, self._feed)[0]  # type: ignore[attr-defined]
        return np.clip(out[0], -1.0, 1.0)


def load_policy(path: str | Path, robot: RobotSpec, *, behavior: str | None = None,
                obs_layout_version: str | None = None, obs_dim: int | None = None) -> OnnxPolicy:
    """Open ``path`` for ``robot``; raises ModelError naming the file and the mismatch.

    ``obs_layout_version``/``obs_dim`` default to the runtime observation builder's."""
    import onnxruntime as ort

    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ModelError(f"{src}: model file not found")
    try:
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.log_severity_level = 3
        session = ort.InferenceSession(src, sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own exception types for garbage
        raise ModelError(f"{src}: not a readable ONNX model ({type(e).__name__}: {str(e).splitlines()[0][:200]})") from None
    props = dict(session.get_modelmeta().custom_metadata_map)
    meta = PolicyMetadata.from_props(props, source=src)
    if behavior is not None and meta.behavior != behavior:
        raise ModelError(f"{src}: made for behaviour {meta.behavior!r}, not {behavior!r}")
    if obs_layout_version is None or obs_dim is None:
        version, dim = _observation_layout(robot)
        obs_layout_version = version if obs_layout_version is None else obs_layout_version
        obs_dim = dim if obs_dim is None else obs_dim
    meta.check(robot_type=robot.robot_type, obs_layout_version=obs_layout_version, obs_dim=obs_dim,
               joint_order=robot.body_joint_names, source=src)
    _check_tensors(session, meta, src)
    log.info("loaded %s (%s, type %d, obs %d -> act %d)", src, meta.behavior, meta.robot_type, meta.obs_dim, meta.act_dim)
    return OnnxPolicy(path, session, meta)


def _check_tensors(session: "object", meta: PolicyMetadata, src: str) -> None:
    inputs = {i.name: i for i in session.get_inputs()}  # type: ignore[attr-defined]
    outputs = {o.name: o for o in session.get_outputs()}  # type: ignore[attr-defined]
    if INPUT_NAME not in inputs or OUTPUT_NAME not in outputs:
        raise ModelError(f"{src}: needs input {INPUT_NAME!r} and output {OUTPUT_NAME!r}, "
                         f"has inputs {sorted(inputs)} outputs {sorted(outputs)}")
    for what, t, want in (("input", inputs[INPUT_NAME], meta.obs_dim), ("output", outputs[OUTPUT_NAME], meta.act_dim)):
        last = t.shape[-1] if t.shape else None
        if isinstance(last, int) and last != want:
            raise ModelError(f"{src}: {what} {t.name!r} has width {last}, metadata says {want}")
        if t.type != "tensor(float)":
            raise ModelError(f"{src}: {what} {t.name!r} is {t.type}, expected tensor(float)")


def write_random_policy(path: str | Path, metadata: PolicyMetadata, hidden: tuple[int, ...] = (64, 64),
                        seed: int = 0) -> Path:
    """Write an MLP ``obs -> tanh layers -> action`` with random weights and ``metadata``
    (for tests and benchmarks; needs the ``onnx`` package)."""
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(seed)
    dims = (metadata.obs_dim, *hidden, metadata.act_dim)
    nodes, inits, x = [], [], INPUT_NAME
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        w = (rng.standard_normal((a, b)) / np.sqrt(a)).astype(np.float32)
        inits += [numpy_helper.from_array(w, f"w{i}"), numpy_helper.from_array(np.zeros(b, np.float32), f"b{i}")]
        y = OUTPUT_NAME if i == len(dims) - 2 else f"h{i}"
        pre = f"z{i}"
        nodes.append(helper.make_node("Gemm", [x, f"w{i}", f"b{i}"], [pre]))
        nodes.append(helper.make_node("Tanh", [pre], [y]))
        x = y
    graph = helper.make_graph(
        nodes, "policy",
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, ["batch", metadata.obs_dim])],
        [helper.make_tensor_value_info(OUTPUT_NAME, TensorProto.FLOAT, ["batch", metadata.act_dim])], inits)
    return save_policy_graph(graph, metadata, path)


def save_policy_graph(graph: "object", metadata: PolicyMetadata, path: str | Path) -> Path:
    """Wrap an ONNX ``graph`` (opset 17, IR 8) with ``metadata`` as model props, check it, save it."""
    import onnx
    from onnx import helper

    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    store_metadata(model, metadata)
    onnx.checker.check_model(model)
    path = Path(path)
    onnx.save(model, str(path))
    return path


def store_metadata(model: "object", metadata: PolicyMetadata) -> None:
    """Write ``metadata`` into an ``onnx.ModelProto``'s ``metadata_props`` (in memory).

    The one writer of policy metadata: every key of ``metadata.to_props()`` is set, in
    place where the model has it already, else appended (in field order); other props
    are kept. The reader is ``PolicyMetadata.from_props``."""
    props = metadata.to_props()
    for p in model.metadata_props:  # type: ignore[attr-defined]
        if p.key in props:  # every copy of a duplicated key, so no reader sees a stale one
            p.value = props[p.key]
    present = {p.key for p in model.metadata_props}  # type: ignore[attr-defined]
    for k, v in props.items():
        if k in present:
            continue
        e = model.metadata_props.add()  # type: ignore[attr-defined]
        e.key, e.value = k, v


def model_metadata(model: "object", source: str) -> PolicyMetadata:
    """The ``PolicyMetadata`` of an in-memory ``onnx.ModelProto``; raises ModelError naming ``source``."""
    return PolicyMetadata.from_props({p.key: p.value for p in model.metadata_props}, source=source)  # type: ignore[attr-defined]


def update_metadata(path: str | Path, out: str | Path | None = None, **changes: object) -> PolicyMetadata:
    """Change fields of a policy file's metadata (e.g. ``orientation_bias_deg=-3.0``) and
    save it in place or to ``out``; returns the new metadata. Raises ModelError if the
    file carries no valid policy metadata (needs the ``onnx`` package)."""
    import onnx

    path = Path(path)
    model = onnx.load(str(path))
    meta = dataclasses.replace(model_metadata(model, str(path)), **changes)
    store_metadata(model, meta)
    onnx.save(model, str(out or path))
    return meta
