"""SB3 callback of a training run: progress bar, CSV + TensorBoard metrics, timed checkpoints."""

from __future__ import annotations

import csv
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

log = logging.getLogger(__name__)

CSV_FIELDS = ("steps", "wall_time_s", "episodes", "mean_reward", "episode_length", "speed_mps", "falls", "fall_rate", "successes", "sim_errors", "steps_per_s")


class TrainingCallback(BaseCallback):
    """Per rollout: one CSV row and TensorBoard scalars; every ``checkpoint_every_s``: a checkpoint.

    ``save(model, steps, wall_time_s)`` writes the checkpoint (see ``training.checkpoint``);
    ``wall_time_offset_s`` is the wall time of the runs this one resumes.
    """

    def __init__(
        self,
        csv_path: Path,
        save: Callable[[Any, int, float], None],
        total_steps: int,
        checkpoint_every_s: float = 300.0,
        wall_time_offset_s: float = 0.0,
        progress_bar: bool = True,
    ) -> None:
        super().__init__()
        self.csv_path = Path(csv_path)
        self._save = save
        self.total_steps = int(total_steps)
        self.checkpoint_every_s = float(checkpoint_every_s)
        self.wall_time_offset_s = float(wall_time_offset_s)
        self.progress_bar = progress_bar
        self._pbar = None
        self._t0 = 0.0
        self._last_ckpt = 0.0
        self._rollout_t0 = 0.0
        self._rollout_steps0 = 0
        self._reset_stats()

    def _reset_stats(self) -> None:
        self._returns: list[float] = []
        self._lengths: list[int] = []
        self._speeds: list[float] = []
        self._falls = 0
        self._sim_errors = 0
        self._successes = 0
        self._by_start: dict[str, list[int]] = {}  # mixed start: "placed"/"keyframe" -> [episodes, falls]

    def wall_time_s(self) -> float:
        return self.wall_time_offset_s + (time.time() - self._t0)

    def _drop_rows_after(self, steps: int) -> list[str]:
        """Drop CSV rows past ``steps`` (logged after the last checkpoint by a run that died); return the header."""
        with self.csv_path.open(newline="") as f:
            rows = list(csv.reader(f))
        if not rows:
            return []
        header, body = rows[0], rows[1:]
        col = header.index("steps") if "steps" in header else 0
        kept = [r for r in body if not r or not r[col].isdigit() or int(r[col]) <= steps]
        if len(kept) < len(body):
            log.warning("%s: dropping %d rows past the checkpoint at %d steps", self.csv_path, len(body) - len(kept), steps)
            with self.csv_path.open("w", newline="") as f:
                csv.writer(f).writerows([header, *kept])
        return header

    def _on_training_start(self) -> None:
        self._t0 = self._last_ckpt = self._rollout_t0 = time.time()
        self._rollout_steps0 = self.num_timesteps
        new_file = not self.csv_path.exists()
        fields = list(CSV_FIELDS)
        if not new_file:  # a resumed run keeps the columns its file started with
            fields = self._drop_rows_after(self.num_timesteps) or fields
        self.csv_path.parent.mkdir(parents=True, exist_ok=True)
        self._csv_file = self.csv_path.open("a", newline="")
        self._csv = csv.DictWriter(self._csv_file, fieldnames=fields, extrasaction="ignore")
        if new_file:
            self._csv.writeheader()
        if self.progress_bar:
            from tqdm import tqdm

            import sys

            interval_s = 5.0 if sys.stderr.isatty() else 60.0  # a log file gets a line a minute
            self._pbar = tqdm(total=self.total_steps, initial=self.num_timesteps, unit="step", dynamic_ncols=True, mininterval=interval_s)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            ep = info.get("episode")
            if ep is None:
                continue
            self._returns.append(float(ep["r"]))
            self._lengths.append(int(ep["l"]))
            if "speed_mps" in info:
                self._speeds.append(float(info["speed_mps"]))
            fell = int(bool(info.get("fell", False)))
            self._falls += fell
            self._sim_errors += int(bool(info.get("sim_error", False)))
            self._successes += int(bool(info.get("success", False) or info.get("finished", False)))
            if "keyframe_start" in info:
                counts = self._by_start.setdefault("keyframe" if info["keyframe_start"] else "placed", [0, 0])
                counts[0] += 1
                counts[1] += fell
        if self._pbar is not None:
            self._pbar.update(self.training_env.num_envs)
        if time.time() - self._last_ckpt >= self.checkpoint_every_s:
            self.checkpoint()
        return True

    def episodes_and_falls_by_start(self) -> dict[str, tuple[int, int]]:
        """This rollout's (episodes, falls) per sprint start, for a mixed-start env (else empty)."""
        return {k: (v[0], v[1]) for k, v in self._by_start.items()}

    def checkpoint(self) -> None:
        self._save(self.model, self.num_timesteps, self.wall_time_s())
        self._last_ckpt = time.time()

    def _on_rollout_end(self) -> None:
        now = time.time()
        n = len(self._returns)
        row = {
            "steps": self.num_timesteps,
            "wall_time_s": round(self.wall_time_s(), 1),
            "episodes": n,
            "mean_reward": round(float(np.mean(self._returns)), 4) if n else "",
            "episode_length": round(float(np.mean(self._lengths)), 2) if n else "",
            "speed_mps": round(float(np.mean(self._speeds)), 4) if self._speeds else "",
            "falls": self._falls,
            "fall_rate": round(self._falls / n, 4) if n else "",
            "successes": self._successes,
            "sim_errors": self._sim_errors,
            "steps_per_s": round((self.num_timesteps - self._rollout_steps0) / max(now - self._rollout_t0, 1e-9), 1),
        }
        self._csv.writerow(row)
        self._csv_file.flush()
        for key in ("mean_reward", "episode_length", "speed_mps", "fall_rate", "steps_per_s"):
            if row[key] != "":
                self.logger.record(f"run/{key}", row[key])
        for start, (episodes, falls) in self.episodes_and_falls_by_start().items():
            self.logger.record(f"run/fall_rate_{start}_start", round(falls / episodes, 4))
            self.logger.record(f"run/episodes_{start}_start", episodes)
        if self._pbar is not None:
            self._pbar.set_postfix(rew=row["mean_reward"], len=row["episode_length"], v=row["speed_mps"], sps=row["steps_per_s"], refresh=False)
        self._reset_stats()
        self._rollout_t0, self._rollout_steps0 = now, self.num_timesteps

    def _on_training_end(self) -> None:
        self.checkpoint()
        if self._pbar is not None:
            self._pbar.close()
        self._csv_file.close()
