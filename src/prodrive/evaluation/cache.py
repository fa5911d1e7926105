"""``prodrive cache-metrics``: one metric cache per scene (gzip interchange JSON, docs/scoring.md), resumable and
parallel.

Layout: ``<out>/<log_name>/<token>.json.gz`` plus ``<out>/manifest.json`` (counts, versions, config and a hash of
every cache file). Files are written atomically; finished scenes are skipped on a rerun; failures are recorded
per scene in the manifest, never dropped.
"""

from __future__ import annotations

import gc
import hashlib
import json
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from prodrive import __version__
from prodrive.data.atomic import atomic_write_text
from prodrive.data.loader import SceneLoader
from prodrive.data.parallel import map_logs
from prodrive.data.paths import DataPaths
from prodrive.data.scene_filter import SceneFilter
from prodrive.scoring.cache_io import CACHE_FORMAT, cache_file, read_cache, write_cache  # noqa: F401 (re-exported)


@dataclass(frozen=True)
class CacheJob:
    paths: DataPaths
    scene_filter: SceneFilter
    out: Path


BATCH_SCENES = 16  # scenes whose PDM-Closed proposals are simulated and scored in one call (the blocks do not change)


def failed_row(token: str, log_name: str, error: Exception, traceback_limit: int = 3) -> dict:
    """The status row of a scene that failed (caching or evaluation), called where ``error`` was caught: its token,
    log, the error's one line and the last frames of its traceback."""
    return {
        "token": token,
        "log_name": log_name,
        "status": "failed",
        "error": f"{type(error).__name__}: {error}",
        "traceback": traceback.format_exc(limit=traceback_limit),
    }


def _failed(tok: str, log_name: str, e: Exception, seconds: float) -> dict:
    return {**failed_row(tok, log_name, e), "seconds": seconds}


def _cache_log(args: tuple[CacheJob, str, list[str]]) -> list[dict]:
    """Worker: cache every scene of one log, ``BATCH_SCENES`` at a time; returns one status row per token."""
    import torch

    torch.set_num_threads(1)
    from prodrive.scoring.metric_cache import metric_cache_blocks
    from prodrive.scoring.navsim_inputs import metric_cache_inputs

    job, log_name, tokens = args
    sf = SceneFilter(
        num_history_frames=job.scene_filter.num_history_frames,
        num_future_frames=job.scene_filter.num_future_frames,
        frame_interval=job.scene_filter.frame_interval,
        has_route=job.scene_filter.has_route,
        log_names=(log_name,),
        tokens=tuple(tokens),
    )
    loader = SceneLoader(job.paths.navsim_logs, job.paths.sensor_blobs, sf, maps_root=job.paths.maps_root)
    rows = []
    frozen = False
    todo = []
    for tok in tokens:
        if cache_file(job.out, log_name, tok).is_file():
            rows.append({"token": tok, "log_name": log_name, "status": "cached", "seconds": 0.0})
        else:
            todo.append(tok)
    for start in range(0, len(todo), BATCH_SCENES):
        batch, inputs, seconds = [], [], []
        for tok in todo[start : start + BATCH_SCENES]:
            t0 = time.perf_counter()
            try:
                inputs.append(metric_cache_inputs(loader.get_scene_from_token(tok)))
                batch.append(tok)
                seconds.append(time.perf_counter() - t0)
            except Exception as e:  # recorded per scene, never silently dropped
                rows.append(_failed(tok, log_name, e, time.perf_counter() - t0))
        if not frozen and batch:
            # once scenes are loaded, the log, the map and its road graph are too, and they live as long as the
            # worker: keep them out of the cyclic GC's full passes (~15 % of the mean time per scene)
            gc.freeze()
            frozen = True
        t0 = time.perf_counter()
        try:
            blocks = metric_cache_blocks(inputs)
            share = (time.perf_counter() - t0) / max(1, len(batch))
            done = [(tok, block, s + share) for tok, block, s in zip(batch, blocks, seconds)]
        except Exception:  # some scene of the batch fails: each on its own, so that the error names its scene
            done = []
            for tok, one, s in zip(batch, inputs, seconds):
                t1 = time.perf_counter()
                try:
                    done.append((tok, metric_cache_blocks([one])[0], s + time.perf_counter() - t1))
                except Exception as e:
                    rows.append(_failed(tok, log_name, e, s + time.perf_counter() - t1))
        for tok, block, sec in done:
            block["token"], block["log_name"] = tok, log_name
            write_cache(cache_file(job.out, log_name, tok), block)
            rows.append({"token": tok, "log_name": log_name, "status": "ok", "seconds": sec})
    if frozen:
        gc.unfreeze()
    order = {tok: i for i, tok in enumerate(tokens)}
    return sorted(rows, key=lambda r: order[r["token"]])


def _hash_files(out: Path, rows: list[dict]) -> tuple[str, dict[str, str]]:
    """The hash over all files (token order) and every file's own SHA-256."""
    h = hashlib.sha256()
    files = {}
    for r in sorted(rows, key=lambda r: r["token"]):
        p = cache_file(out, r["log_name"], r["token"])
        if p.is_file():
            digest = hashlib.sha256(p.read_bytes()).digest()
            h.update(r["token"].encode())
            h.update(digest)
            files[r["token"]] = digest.hex()
    return h.hexdigest(), files


def cache_metrics(job: CacheJob, workers: int | None = None, backend: str = "process", progress: bool = True) -> dict:
    """Cache every scene the filter selects; returns (and writes) the manifest.

    Args:
        workers: processes (default: all cores). backend: ``process`` or ``ray`` (extra ``cluster``).
    """
    out = Path(job.out)
    out.mkdir(parents=True, exist_ok=True)
    index = SceneLoader(job.paths.navsim_logs, job.paths.sensor_blobs, job.scene_filter)
    per_log = index.get_tokens_list_per_log()
    tasks = [(job, log, toks) for log, toks in per_log.items()]
    rows: list[dict] = []
    bar = tqdm(total=len(index), desc="metric caching", unit="scene", disable=not progress)
    t0 = time.perf_counter()
    if backend == "ray":
        try:
            import ray
        except ImportError as e:
            raise RuntimeError("backend 'ray' needs the optional extra: pip install -e '.[cluster]'") from e
        ray.init(ignore_reinit_error=True, include_dashboard=False)  # RAY_ADDRESS joins a running cluster
        remote = ray.remote(num_cpus=1)(_cache_log)
        pending = [remote.remote(t) for t in tasks]
        while pending:  # collect logs as they finish, so the bar moves and a failing task raises at once
            done, pending = ray.wait(pending, num_returns=1)
            for r in ray.get(done):
                rows.extend(r)
                bar.update(len(r))
    else:
        rows.extend(map_logs(_cache_log, tasks, workers, bar))
    bar.close()
    from prodrive.scoring.config import PDMScorerConfig

    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "cached", "failed")}
    total_hash, files = _hash_files(out, rows)
    manifest = {
        "format": CACHE_FORMAT,
        "prodrive_version": __version__,
        "data_root": str(job.paths.data_root),
        "data_split": job.paths.data_split,
        "scene_filter": job.scene_filter.to_yaml_dict(),
        "scorer_config": {k: str(v) for k, v in PDMScorerConfig().__dict__.items()},
        "expected": len(index),
        "counts": counts,
        "seconds": time.perf_counter() - t0,
        "failed": [{k: r[k] for k in ("token", "log_name", "error")} for r in rows if r["status"] == "failed"],
        "tokens": {r["token"]: r["log_name"] for r in rows if r["status"] != "failed"},
        "hash": total_hash,
        "files": files,
    }
    atomic_write_text(out / "manifest.json", json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest
