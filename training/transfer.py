"""Start a policy for one robot type from a policy trained on another with another layout.

``--init-from`` of a run whose observation and action sizes match copies the learner as it
is. When they differ (type 4 has toe joints and toe force sensors: 108 observations and
22 actions against the other types' 80 and 20), ``transfer_policy`` maps the source's
weights *by name* (``agent.observation.observation_layout`` entries and body joint names):

- the first layer of the actor and of the critic keeps the source's column for every
  observation the two layouts share; a new observation gets a zero column, so it does not
  change the output until PPO learns to use it;
- hidden layers and the critic's head are copied unchanged;
- the actor's head and ``log_std`` keep the source's row for every shared joint; a new
  joint gets zero weights, the mean of the source's ``log_std``, and a bias that targets
  ``new_joint_target_deg`` (0 deg: the toe held flat);
- the observation statistics keep the source's mean and variance for the shared entries,
  mean 0 and variance 1 for the new ones, with the sample count cut to
  ``stats_count`` so that the statistics adapt to the new robot within a few rollouts.

The optimiser starts afresh.
"""

from __future__ import annotations

import io
import logging
import pickle
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from agent.observation import observation_layout
from agent.robot import nao

if TYPE_CHECKING:
    from stable_baselines3 import PPO

log = logging.getLogger(__name__)

#: Observation sample count the transferred statistics start from (a few 4096-step rollouts).
DEFAULT_STATS_COUNT = 10_000.0


def _index_map(src_names: list[str], dst_names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(dst indices, src indices) of the names both lists hold."""
    pos = {n: i for i, n in enumerate(src_names)}
    pairs = [(j, pos[n]) for j, n in enumerate(dst_names) if n in pos]
    dst, src = zip(*pairs) if pairs else ((), ())
    return np.array(dst, np.intp), np.array(src, np.intp)


def transfer_policy(checkpoint: Path, src_robot_type: int, model: PPO, dst_robot_type: int,
                    new_joint_target_deg: float = 0.0, stats_count: float = DEFAULT_STATS_COUNT) -> dict[str, int]:
    """Load ``checkpoint`` (a type-``src_robot_type`` learner: model.zip + vecnormalize.pkl) into
    ``model`` (a freshly built type-``dst_robot_type`` learner behind a ``VecNormalize``), mapped by
    name as the module docstring says. Returns how many observations and joints were shared/new."""
    import torch

    from agent.action import action_from_targets
    from training.ppo import MODEL_FILE, VECNORM_FILE

    src_robot, dst_robot = nao(src_robot_type), nao(dst_robot_type)
    obs_dst, obs_src = _index_map([n for n, _ in observation_layout(src_robot)], [n for n, _ in observation_layout(dst_robot)])
    jnt_dst, jnt_src = _index_map(list(src_robot.body_joint_names), list(dst_robot.body_joint_names))
    with zipfile.ZipFile(Path(checkpoint) / MODEL_FILE) as z:
        src = torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu")
    dst = model.policy.state_dict()
    out: dict[str, torch.Tensor] = {}
    for name, value in dst.items():
        s = src[name]
        if s.shape == value.shape and name not in ("action_net.weight", "action_net.bias", "log_std") \
                and not name.endswith(".0.weight"):
            out[name] = s.clone()
            continue
        v = torch.zeros_like(value)
        if name.endswith(".0.weight"):  # first layer: (hidden, obs)
            v[:, obs_dst] = s[:, obs_src]
        elif name == "action_net.weight":  # (joints, hidden)
            v[jnt_dst] = s[jnt_src]
        elif name in ("action_net.bias", "log_std"):
            fill = float(s.mean()) if name == "log_std" else 0.0
            v.fill_(fill)
            v[jnt_dst] = s[jnt_src]
            if name == "action_net.bias":
                new = np.setdiff1d(np.arange(v.shape[0]), jnt_dst)
                if new.size:
                    target = np.zeros((1, v.shape[0]))
                    target[0, new] = new_joint_target_deg
                    x = np.clip(action_from_targets(target, dst_robot), -1.0, 1.0)[0]
                    v[new] = torch.as_tensor(x[new], dtype=v.dtype)
        else:
            raise ValueError(f"cannot map {name}: {tuple(s.shape)} -> {tuple(value.shape)}")
        out[name] = v
    model.policy.load_state_dict(out)

    with (Path(checkpoint) / VECNORM_FILE).open("rb") as f:
        src_vn = pickle.load(f)
    vn = model.get_vec_normalize_env()
    if vn is None:
        raise ValueError("the destination learner has no VecNormalize")
    mean = np.zeros_like(vn.obs_rms.mean)
    var = np.ones_like(vn.obs_rms.var)
    mean[obs_dst], var[obs_dst] = src_vn.obs_rms.mean[obs_src], src_vn.obs_rms.var[obs_src]
    vn.obs_rms.mean, vn.obs_rms.var = mean, var
    vn.obs_rms.count = float(min(src_vn.obs_rms.count, stats_count))
    counts = {"shared_obs": int(obs_dst.size), "new_obs": int(len(mean) - obs_dst.size),
              "shared_joints": int(jnt_dst.size), "new_joints": int(len(out["action_net.bias"]) - jnt_dst.size)}
    log.info("mapped a type-%d policy onto type %d: %s", src_robot_type, dst_robot_type, counts)
    return counts
