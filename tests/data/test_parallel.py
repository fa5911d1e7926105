import os
from concurrent.futures.process import BrokenProcessPool

import pytest
from tqdm import tqdm

from prodrive.data.parallel import imap_unordered, map_logs


def _square_rows(task):
    return [{"task": task, "value": task * task}]


def _die(task):
    if task == 2:
        os._exit(3)  # a worker killed mid-task (OOM killer, segfault)
    return task


def _raise(task):
    raise ValueError(f"bad task {task}")


def test_pool_results_match_the_in_process_run():
    tasks = list(range(5))
    with tqdm(disable=True) as bar:
        pooled = map_logs(_square_rows, tasks, 2, bar)
    with tqdm(disable=True) as bar:
        serial = map_logs(_square_rows, tasks, 1, bar)
    key = lambda r: r["task"]  # noqa: E731
    assert sorted(pooled, key=key) == sorted(serial, key=key)


def test_a_dying_worker_fails_the_pool_instead_of_hanging():
    with pytest.raises(BrokenProcessPool):
        list(imap_unordered(_die, [1, 2, 3], 2))


def test_a_worker_exception_reaches_the_caller():
    with pytest.raises(ValueError, match="bad task"):
        list(imap_unordered(_raise, [7], 2))
