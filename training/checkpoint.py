"""Checkpoints of a training run: learner + normalisation + a JSON state, replaced atomically.

Layout of a run directory::

    RUN/checkpoint/model.zip          SB3 PPO: weights, optimiser state, hyper-parameters
    RUN/checkpoint/vecnormalize.pkl   running observation (and return) statistics
    RUN/checkpoint/state.json         steps, cumulative wall time, task/robot/configs, commands
    RUN/progress.csv                  one row per rollout
    RUN/tb/                           TensorBoard event files

A checkpoint is written to ``checkpoint.tmp`` and then renamed over ``checkpoint`` so a
run stopped at any moment leaves a complete one behind.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO

from training.ppo import save_learner

log = logging.getLogger(__name__)

CHECKPOINT_DIR = "checkpoint"
STATE_FILE = "state.json"
#: state.json keys saying how a run began -- the scripted teacher it was cloned from
#: (training.clone; "init_gait" runs before a stop teacher) or the run it started from
#: (--init-from) -- and the action-std resets along the way (--action-std); kept on resume
#: and copied into the exported metadata.
INIT_KEYS = ("init_clone", "init_gait", "init_from", "action_std_resets")


def checkpoint_dir(path: Path) -> Path:
    """Accept a run directory or a checkpoint directory; return the checkpoint directory."""
    path = Path(path)
    if (path / STATE_FILE).is_file():
        return path
    if (path / CHECKPOINT_DIR / STATE_FILE).is_file():
        return path / CHECKPOINT_DIR
    raise FileNotFoundError(f"no checkpoint in {path} (expected {STATE_FILE} or {CHECKPOINT_DIR}/{STATE_FILE})")


def read_state(path: Path) -> dict[str, Any]:
    """The ``state.json`` of a run or checkpoint directory."""
    return json.loads((checkpoint_dir(path) / STATE_FILE).read_text())


def write_checkpoint(model: PPO, run_dir: Path, state: dict[str, Any]) -> Path:
    """Save ``model`` and ``state`` under ``run_dir/checkpoint`` atomically; returns that path."""
    run_dir = Path(run_dir)
    final = run_dir / CHECKPOINT_DIR
    tmp = run_dir / (CHECKPOINT_DIR + ".tmp")
    old = run_dir / (CHECKPOINT_DIR + ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    save_learner(model, tmp)
    state = dict(state, saved_at_unix_s=time.time())
    (tmp / STATE_FILE).write_text(json.dumps(state, indent=1, sort_keys=True))
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    log.info("checkpoint at %d steps -> %s", state.get("steps", -1), final)
    return final
