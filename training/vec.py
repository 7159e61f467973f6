"""Stable-Baselines3 ``VecEnv`` adapters for batched (numpy, leading-axis) environments.

A *batched env* is any object with::

    num_envs: int
    observation_space, action_space: gymnasium spaces (of one robot)
    reset(seed: int | None) -> obs (N, D) float32
    step(actions (N, A)) -> obs, reward (N,), terminated (N,), truncated (N,), infos: list[dict]

that auto-resets finished robots (``obs`` is then the first observation of the new
episode and ``infos[i]["terminal_observation"]`` the last one of the old). The
adapters add nothing but SB3's calling convention:

``BatchedVecEnv``       one batched env in this process.
``SubprocBatchedVecEnv`` ``n_workers`` processes, each holding one batched env of
                        ``num_envs / n_workers`` robots (uses both cores while the
                        main process runs the policy).
``GymVectorEnv``        the same batched env as a ``gymnasium.vector.VectorEnv``.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn

log = logging.getLogger(__name__)

BatchedEnvFactory = Callable[[int, int], Any]  # (num_envs, seed) -> batched env


class EnvWorkerError(RuntimeError):
    """An env worker process failed: its env could not be built, a command raised, or it died."""


class _WorkerFailure:
    """What a worker sends back instead of a reply when it fails (then it exits)."""

    def __init__(self, error: BaseException) -> None:
        self.message = f"{type(error).__name__}: {error}"
        self.traceback = traceback.format_exc()


class BatchedVecEnv(VecEnv):
    """SB3 view of one in-process batched env."""

    def __init__(self, env: Any) -> None:
        self.env = env
        super().__init__(env.num_envs, env.observation_space, env.action_space)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None

    def reset(self) -> np.ndarray:
        obs = self.env.reset(seed=self._seed)
        self._seed = None
        return obs

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async first"
        obs, rew, term, trunc, infos = self.env.step(self._actions)
        for i in np.flatnonzero(trunc & ~term):
            infos[i]["TimeLimit.truncated"] = True
        return obs, rew.astype(np.float32), term | trunc, infos

    def close(self) -> None:
        close = getattr(self.env, "close", None)
        if close is not None:
            close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.env, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        return [getattr(self.env, method_name)(*method_args, **method_kwargs)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))


def _worker(remote: Any, factory: BatchedEnvFactory, num_envs: int, seed: int) -> None:
    """Serve one batched env over a pipe until told to close."""
    import torch  # noqa: F401  (keep the worker single-threaded if torch is imported by the env)

    torch.set_num_threads(1)
    try:
        env = factory(num_envs, seed)
        while True:
            cmd, data = remote.recv()
            if cmd == "step":
                obs, rew, term, trunc, infos = env.step(data)
                remote.send((obs, rew, term, trunc, infos))
            elif cmd == "reset":
                remote.send(env.reset(seed=data))
            elif cmd == "spaces":
                remote.send((env.observation_space, env.action_space))
            elif cmd == "getattr":
                remote.send(getattr(env, data))
            elif cmd == "setattr":
                setattr(env, data[0], data[1])
                remote.send(None)
            elif cmd == "method":
                name, args, kwargs = data
                remote.send(getattr(env, name)(*args, **kwargs))
            elif cmd == "close":
                close = getattr(env, "close", None)
                if close is not None:
                    close()
                remote.send(None)
                break
            else:
                raise ValueError(f"unknown command {cmd!r}")
    except (KeyboardInterrupt, EOFError):
        pass
    except Exception as e:  # building the env or a command: report it instead of dying with a traceback the parent never sees
        try:
            remote.send(_WorkerFailure(e))
        except OSError:  # the parent is gone too
            pass
    finally:
        remote.close()


class SubprocBatchedVecEnv(VecEnv):
    """``n_workers`` processes, each stepping a batched env of ``num_envs // n_workers`` robots.

    ``factory(num_envs, seed)`` must be picklable (a module-level function or a
    ``functools.partial`` of one); worker ``w`` gets seed ``seed + 1000 * w``.
    A worker that fails (its env cannot be built, a command raises, the process dies)
    makes the call waiting on it raise ``EnvWorkerError`` with the worker's own error.
    """

    def __init__(self, factory: BatchedEnvFactory, num_envs: int, n_workers: int = 2, seed: int = 0, start_method: str = "spawn") -> None:
        if num_envs % n_workers:
            raise ValueError(f"num_envs {num_envs} must be a multiple of n_workers {n_workers}")
        ctx = mp.get_context(start_method)
        self._per_worker = num_envs // n_workers
        self._remotes, self._procs = [], []
        for w in range(n_workers):
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, factory, self._per_worker, seed + 1000 * w), daemon=True)
            p.start()
            child.close()
            self._remotes.append(parent)
            self._procs.append(p)
        self._closed = False
        try:
            self._send(0, ("spaces", None))
            obs_space, act_space = self._recv(0)
        except EnvWorkerError:
            self.close()
            raise
        super().__init__(num_envs, obs_space, act_space)
        self._seed: int | None = None

    def _recv(self, w: int) -> Any:
        """Worker ``w``'s reply, or ``EnvWorkerError`` if it failed instead."""
        try:
            reply = self._remotes[w].recv()
        except (EOFError, OSError) as e:
            self._procs[w].join(timeout=1)
            raise EnvWorkerError(f"env worker {w} exited without a reply (exit code {self._procs[w].exitcode}): "
                                 f"{type(e).__name__}") from None
        if isinstance(reply, _WorkerFailure):
            log.debug("env worker %d failed:\n%s", w, reply.traceback)
            raise EnvWorkerError(f"env worker {w} failed: {reply.message}")
        return reply

    def _send(self, w: int, message: tuple) -> None:
        try:
            self._remotes[w].send(message)
        except OSError:  # a broken pipe: the worker is gone; its exit is reported by _recv
            pass

    def _shutdown(self) -> None:
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        self._closed = True

    def _split(self, x: np.ndarray) -> list[np.ndarray]:
        return [x[w * self._per_worker:(w + 1) * self._per_worker] for w in range(len(self._remotes))]

    def reset(self) -> np.ndarray:
        for w in range(len(self._remotes)):
            self._send(w, ("reset", None if self._seed is None else self._seed + 1000 * w))
        self._seed = None
        return np.concatenate([self._recv(w) for w in range(len(self._remotes))])

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        for w, a in enumerate(self._split(np.asarray(actions, dtype=np.float32))):
            self._send(w, ("step", a))

    def step_wait(self) -> VecEnvStepReturn:
        parts = [self._recv(w) for w in range(len(self._remotes))]
        obs = np.concatenate([p[0] for p in parts])
        rew = np.concatenate([p[1] for p in parts]).astype(np.float32)
        term = np.concatenate([p[2] for p in parts])
        trunc = np.concatenate([p[3] for p in parts])
        infos: list[dict] = [d for p in parts for d in p[4]]
        for i in np.flatnonzero(trunc & ~term):
            infos[i]["TimeLimit.truncated"] = True
        return obs, rew, term | trunc, infos

    def close(self) -> None:
        if self._closed:
            return
        for r in self._remotes:
            try:
                r.send(("close", None))
                r.recv()
            except (EOFError, OSError):  # the worker is gone already (e.g. a SIGTERM to the process group)
                pass
        self._shutdown()

    def _workers_for(self, indices: Any) -> list[int]:
        return sorted({i // self._per_worker for i in self._get_indices(indices)})

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        out = []
        for w in self._workers_for(indices):
            self._send(w, ("getattr", attr_name))
            out.append(self._recv(w))
        return out

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for w in self._workers_for(indices):
            self._send(w, ("setattr", (attr_name, value)))
            self._recv(w)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        out = []
        for w in self._workers_for(indices):
            self._send(w, ("method", (method_name, method_args, method_kwargs)))
            out.append(self._recv(w))
        return out

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))


class GymVectorEnv(gym.vector.VectorEnv):
    """``gymnasium.vector.VectorEnv`` view of one batched env (same-step autoreset).

    ``infos`` follow gymnasium's vector convention: on the steps where robots finished,
    ``final_obs`` (object array) and ``final_info`` (object array of the per-robot info
    dicts) with ``_final_obs`` / ``_final_info`` masks.
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    def __init__(self, env: Any) -> None:
        self.env = env
        self.num_envs = env.num_envs
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.observation_space = batch_space(env.observation_space, env.num_envs)
        self.action_space = batch_space(env.action_space, env.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        return self.env.reset(seed=seed), {}

    def step(self, actions: np.ndarray) -> tuple:
        obs, rew, term, trunc, infos = self.env.step(np.asarray(actions, np.float32))
        done = term | trunc
        info: dict[str, Any] = {}
        if done.any():
            final_obs = np.empty(self.num_envs, dtype=object)
            final_info = np.empty(self.num_envs, dtype=object)
            for i in np.flatnonzero(done):
                d = dict(infos[i])
                final_obs[i] = d.pop("terminal_observation", None)
                final_info[i] = d
            info.update(final_obs=final_obs, _final_obs=done.copy(), final_info=final_info, _final_info=done.copy())
        return obs, rew, term, trunc, info

    def close_extras(self, **kwargs: Any) -> None:
        close = getattr(self.env, "close", None)
        if close is not None:
            close()
