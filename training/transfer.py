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
    from training.ppo import MODEL_FILE, VECNORM_FILE, read_normalization

    src_robot, dst_robot = nao(src_robot_type), nao(dst_robot_type)
    obs_dst, obs_src = _index_map([n for n, _ in observation_layout(src_robot)], [n for n, _ in observation_layout(dst_robot)])
    jnt_dst, jnt_src = _index_map(list(src_robot.body_joint_names), list(dst_robot.body_joint_names))
    with zipfile.ZipFile(Path(checkpoint) / MODEL_FILE) as z:
        src = torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu")
    dst = model.policy.state_dict()
    n_joints = dst["action_net.bias"].shape[0]
    new_joints = np.setdiff1d(np.arange(n_joints), jnt_dst)
    # Every tensor starts as the new joints' / new observations' value, then takes the source's shared entries.
    bias = np.clip(action_from_targets(np.full((1, n_joints), new_joint_target_deg), dst_robot), -1.0, 1.0)[0]
    out = {name: torch.zeros_like(value) for name, value in dst.items()}
    out["action_net.bias"][new_joints] = torch.as_tensor(bias[new_joints], dtype=out["action_net.bias"].dtype)
    out["log_std"].fill_(float(src["log_std"].mean()))
    for name, value in out.items():
        s = src[name]
        if name.endswith(".0.weight"):  # first layers of actor and critic: (hidden, obs)
            value[:, obs_dst] = s[:, obs_src]
        elif name in ("action_net.weight", "action_net.bias", "log_std"):  # per joint
            value[jnt_dst] = s[jnt_src]
        elif s.shape == value.shape:  # hidden layers, the critic's head
            value.copy_(s)
        else:
            raise ValueError(f"cannot map {name}: {tuple(s.shape)} -> {tuple(value.shape)}")
    model.policy.load_state_dict(out)

    src_vn = read_normalization(Path(checkpoint))
    if src_vn is None:
        raise ValueError(f"{checkpoint} has no observation statistics ({VECNORM_FILE})")
    vn = model.get_vec_normalize_env()
    if vn is None:
        raise ValueError("the destination learner has no VecNormalize")
    mean = np.zeros_like(vn.obs_rms.mean)
    var = np.ones_like(vn.obs_rms.var)
    mean[obs_dst], var[obs_dst] = src_vn.obs_rms.mean[obs_src], src_vn.obs_rms.var[obs_src]
    vn.obs_rms.mean, vn.obs_rms.var = mean, var
    vn.obs_rms.count = float(min(src_vn.obs_rms.count, stats_count))
    counts = {"shared_obs": int(obs_dst.size), "new_obs": int(len(mean) - obs_dst.size),
              "shared_joints": int(jnt_dst.size), "new_joints": int(new_joints.size)}
    log.info("mapped a type-%d policy onto type %d: %s", src_robot_type, dst_robot_type, counts)
    return counts
