"""Benchmark: reading metric-cache scenes as training and evaluation do (file -> JSON -> :class:`ScoringScene`).

ProDrive's online PDM targets read the metric cache of every scene of every training step
(``training/pdm_targets.py: MetricCacheStore.get``: the gzip'd JSON, its SHA-256 check, the scene's tensors and
polygon index). Each row: ``--scenes`` scenes of the cache (a fixed random draw), each read ``--passes`` times (a
fresh read each time: the store's memory is cleared), the fastest pass counts. With ``--old SRC`` (the ``src/`` of
another checkout, e.g. ``git worktree add /tmp/old <rev>``) both packages read each scene in turn in this process, so
the host's drift hits both alike, and the median of the per-scene new / old ratios is printed. ``--heap N`` first
allocates N small Python containers that live to the end, as a training process holds its loaders, datasets and
modules (a cost the cyclic collector pays on every full pass). docs/benchmarks.md, "Reading metric caches".

Usage: python benchmarks/bench_cache_read.py --cache W/metric_cache/synthetic_train [--scenes 200] [--passes 2]
       [--heap 1000000] [--old SRC] [--json FILE]
"""

from __future__ import annotations

import argparse
import importlib
import json
import random
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from prodrive.data.atomic import atomic_write_text


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", required=True, help="a complete metric cache (prodrive cache-metrics)")
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--passes", type=int, default=2, help="reads per scene and package; the fastest counts")
    ap.add_argument("--heap", type=int, default=0, help="long-lived Python containers held during the reads")
    ap.add_argument("--old", default=None, help="src/ of another checkout, read alternately in this process")
    ap.add_argument("--json", default="benchmarks/results/cache_read.json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    packages = ["prodrive"]
    if args.old:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from bench_ab import import_renamed

        import_renamed(args.old)
        packages.insert(0, "prodrive_old")
    stores = {p: importlib.import_module(f"{p}.training.pdm_targets").MetricCacheStore(args.cache) for p in packages}
    tokens = sorted(next(iter(stores.values())).index)
    random.Random(0).shuffle(tokens)
    tokens = tokens[: args.scenes]
    heap = [[i] for i in range(args.heap)]  # (heap,) one-element lists: containers the collector traverses
    times = {p: np.full((args.passes, len(tokens)), np.inf) for p in packages}  # [s] per read
    for r in range(args.passes):
        for i, tok in enumerate(tokens):
            for p, store in stores.items():
                store._lru.clear()
                t0 = time.perf_counter()
                store.get(tok)
                times[p][r, i] = time.perf_counter() - t0
    best = {p: t.min(0) for p, t in times.items()}  # (scenes,) fastest read per scene
    res = {
        "cache": args.cache,
        "scenes": len(tokens),
        "passes": args.passes,
        "heap_objects": args.heap,
        "old": args.old,
        **{f"{p}_median_ms": float(1e3 * np.median(b)) for p, b in best.items()},
        **{f"{p}_p90_ms": float(1e3 * np.percentile(b, 90)) for p, b in best.items()},
        **{f"{p}_mean_ms": float(1e3 * b.mean()) for p, b in best.items()},
    }
    for p, b in best.items():
        med, p90, mean = 1e3 * np.median(b), 1e3 * np.percentile(b, 90), 1e3 * b.mean()
        print(f"{p:13s} median {med:6.1f} ms / scene, p90 {p90:6.1f} ms, mean {mean:6.1f} ms")
    if args.old:
        res["paired_ratio"] = statistics.median((best["prodrive"] / best["prodrive_old"]).tolist())
        res["mean_ratio"] = float(best["prodrive"].mean() / best["prodrive_old"].mean())
        print(f"new / old per scene, median {res['paired_ratio']:.3f}; of the means {res['mean_ratio']:.3f}")
    del heap
    atomic_write_text(Path(args.json), json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
