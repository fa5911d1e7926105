"""Process pools for the per-log jobs (world generation, metric and feature caching), and one progress bar.

Pools use the ``forkserver`` start method: children fork from a clean server process, never from the caller. A plain
``fork`` copies whatever threads and locks the caller holds (after an in-process Lightning run, torch's or a
logger's), and such a child can hang forever before running its first task. A worker process that dies makes the
pool fail with an error rather than wait for a result that never comes.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Iterable, Iterator

from tqdm import tqdm


def _init_worker() -> None:
    """One torch thread per worker process (the pool is already one process per core)."""
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a dependency
        return
    torch.set_num_threads(1)


def imap_unordered(worker: Callable, tasks: list, workers: int) -> Iterator:
    """``worker(task)`` for every task in a pool of ``workers`` processes, results in completion order.

    A worker that dies (killed, out of memory, a crash or an import error in the child) raises
    ``BrokenProcessPool`` here instead of leaving the caller waiting forever, as ``multiprocessing.Pool`` would.
    ``worker`` must be a module-level function; its module is what the fork server preloads.
    """
    ctx = mp.get_context("spawn" if os.name == "nt" else "forkserver")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["torch", worker.__module__])  # at the server's first start; children fork warm
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker) as pool:
        futures = [pool.submit(worker, t) for t in tasks]
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            for f in futures:
                f.cancel()


def map_logs(worker: Callable[[tuple], list[dict]], tasks: list[tuple], workers: int | None, bar: tqdm) -> list[dict]:
    """``worker(task)`` returns one status row per scene; rows of all tasks, the bar advanced per finished log."""
    workers = workers or os.cpu_count() or 1
    rows: list[dict] = []

    def collect(results: Iterable[list[dict]]) -> None:
        for r in results:
            rows.extend(r)
            bar.update(len(r))

    if workers > 1 and len(tasks) > 1:
        collect(imap_unordered(worker, tasks, min(workers, len(tasks))))
    else:
        collect(worker(t) for t in tasks)
    return rows
