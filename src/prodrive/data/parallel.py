"""Run a per-log worker over many logs: a fork process pool (or in-process for one worker), one progress bar."""

from __future__ import annotations

import multiprocessing as mp
import os
from typing import Callable, Iterable

from tqdm import tqdm


def map_logs(worker: Callable[[tuple], list[dict]], tasks: list[tuple], workers: int | None, bar: tqdm) -> list[dict]:
    """``worker(task)`` returns one status row per scene; rows of all tasks, the bar advanced per finished log."""
    workers = workers or os.cpu_count() or 1
    rows: list[dict] = []

    def collect(results: Iterable[list[dict]]) -> None:
        for r in results:
            rows.extend(r)
            bar.update(len(r))

    if workers > 1 and len(tasks) > 1:
        with mp.get_context("fork").Pool(min(workers, len(tasks))) as pool:
            collect(pool.imap_unordered(worker, tasks))
    else:
        collect(worker(t) for t in tasks)
    return rows
