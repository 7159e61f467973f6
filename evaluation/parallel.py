"""Run tasks on worker processes (both cores) with a progress bar counted in episodes."""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

log = logging.getLogger(__name__)


def _init_worker(niceness: int) -> None:
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    if niceness > 0:
        os.nice(niceness)


def run_parallel(fn: Callable[[Any], dict[str, Any]], tasks: Sequence[Any], workers: int = 2, progress: bool = True,
                 niceness: int = 0, unit: str = "episode", size: Callable[[Any], int] = lambda t: int(t.n)) -> Iterator[dict[str, Any]]:
    """Yield ``fn(task)`` for every task as they complete (any order).

    ``workers <= 1`` runs in this process (tests, debugging). The bar advances by
    ``size(task)`` per finished task.
    """
    from tqdm import tqdm

    bar = tqdm(total=sum(size(t) for t in tasks), unit=unit, disable=not progress, dynamic_ncols=True, mininterval=1.0)
    try:
        if workers <= 1:
            for t in tasks:
                out = fn(t)
                bar.update(size(t))
                yield out
            return
        ctx = mp.get_context("spawn")
        with ctx.Pool(processes=min(workers, len(tasks)) or 1, initializer=_init_worker, initargs=(niceness,)) as pool:
            for out in pool.imap_unordered(fn, tasks):
                bar.update(size(out["task"]))
                yield out
    finally:
        bar.close()


def split_batches(total: int, batch: int) -> list[int]:
    """``total`` episodes as near-equal batches of at most ``batch``."""
    if total <= 0:
        return []
    k = -(-total // max(1, batch))
    base, extra = divmod(total, k)
    return [base + (1 if i < extra else 0) for i in range(k)]
