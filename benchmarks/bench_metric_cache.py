"""Benchmark: metric-cache building (prodrive's PDM-Closed + GT interpolation: the block ``prodrive cache-metrics``
writes) per scene, one process.

Usage: python benchmarks/bench_metric_cache.py (--data DIR [--split synthetic_test] [--scenes 100] | --dense N)
    [--passes 1] [--batch 16] [--old SRC] [--json FILE]
``--dense N`` times the N dense scenes of ``dense_scenes.py`` (>= 50 objects, junction maps) instead of a world's
split: the hard case.
Scenes are built ``--batch`` at a time (``metric_cache_blocks``, as ``prodrive cache-metrics`` does: their PDM-Closed
proposals simulated and scored in one call; 1: scene by scene), and each scene of a batch is charged the batch's
time over its size. With ``--passes P`` every batch is built P times (in P passes, the inputs loaded once) and its
fastest build counts: on a host whose speed drifts this is the steadier figure for an A/B. With ``--old SRC`` (the
``src/`` of another checkout, e.g. a ``git worktree``) that checkout's package builds every scene too (in the same
batches if it has ``metric_cache_blocks``, else scene by scene), alternating with this one batch by batch in the same
process (``bench_ab.py``), and both results are printed with the median of the per-scene new / old ratios.
navsim v1.1's MetricCacheProcessor takes 0.22-0.30 s per scene on this machine kind (0.7-0.9 s with 80 objects),
docs/scoring.md; navsim is not installed here, so that is a recorded reference, not a same-run baseline.
"""

from __future__ import annotations

import argparse
import importlib
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive.scoring.metric_cache import metric_cache_blocks


def _inputs(pkg: str, data: str, split: str, scenes: int) -> tuple[list, list, list]:
    """Package ``pkg``'s metric-cache inputs of ``scenes`` evenly spaced scenes: (inputs, load seconds, objects)."""
    paths_mod = importlib.import_module(f"{pkg}.data.paths")
    loader_mod = importlib.import_module(f"{pkg}.data.loader")
    filt = importlib.import_module(f"{pkg}.data.scene_filter")
    nav = importlib.import_module(f"{pkg}.scoring.navsim_inputs")
    paths, yaml_path = paths_mod.data_paths(data, split)
    loader = loader_mod.SceneLoader(
        paths.navsim_logs, paths.sensor_blobs, filt.load_scene_filter(yaml_path), maps_root=paths.maps_root
    )
    toks = loader.tokens[:: max(1, len(loader) // scenes)][:scenes]
    loader.get_scene_from_token(toks[0])  # map load is per process, not per scene
    t_load, n_obj, inputs = [], [], []
    for tok in toks:
        t0 = time.perf_counter()
        scene = loader.get_scene_from_token(tok)
        inputs.append(nav.metric_cache_inputs(scene))
        t_load.append(time.perf_counter() - t0)
        n_obj.append(len(inputs[-1][1][0]))
    return inputs, t_load, n_obj


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", help="a generated world (its --split); or --dense")
    ap.add_argument("--dense", type=int, default=0, help="N dense scenes of dense_scenes.py instead (>= 50 objects)")
    ap.add_argument("--split", default="synthetic_test")
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--passes", type=int, default=1, help="builds per scene; its fastest counts")
    ap.add_argument("--batch", type=int, default=16, help="scenes per metric_cache_blocks call (1: one by one)")
    ap.add_argument("--old", default=None, help="src/ of another checkout, built alternately in this process")
    ap.add_argument("--json", default="benchmarks/results/metric_cache.json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    versions = {"new": ("prodrive", metric_cache_blocks)}
    if args.old:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from bench_ab import import_renamed

        import_renamed(args.old)
        old = importlib.import_module("prodrive_old.scoring.metric_cache")
        if hasattr(old, "metric_cache_blocks"):
            blocks = old.metric_cache_blocks
        else:  # a checkout before batching: scene by scene

            def blocks(scenes, block=old.metric_cache_block):
                return [block(*inputs) for inputs in scenes]

        versions = {"old": ("prodrive_old", blocks), **versions}
    if args.dense:  # the hard case: dense traffic, junction maps (the same input objects for both checkouts)
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from dense_scenes import dense_cache_inputs

        dense = [x[:5] for x in dense_cache_inputs(args.dense)]
        prepared = {code: (dense, [float("nan")] * len(dense), [len(x[1][0]) for x in dense]) for code in versions}
    elif args.data:
        prepared = {code: _inputs(pkg, args.data, args.split, args.scenes) for code, (pkg, _) in versions.items()}
    else:
        ap.error("give --data DIR or --dense N")
    _, t_load, n_obj = prepared["new"]
    n = len(n_obj)
    builds = {code: np.full((max(1, args.passes), n), np.inf) for code in versions}
    for p in tqdm(range(max(1, args.passes)), desc="passes", disable=args.passes <= 1):
        for i in range(0, n, max(1, args.batch)):
            j = min(n, i + max(1, args.batch))
            for code, (_, build) in versions.items():
                t1 = time.perf_counter()
                build(prepared[code][0][i:j])
                builds[code][p, i:j] = (time.perf_counter() - t1) / (j - i)
    t_cache = builds["new"].min(0)
    res = {
        "scenes": n,
        "source": f"{args.dense} dense scenes" if args.dense else f"{args.data} {args.split}",
        "passes": max(1, args.passes),
        "batch": max(1, args.batch),
        "median_s_per_scene": float(np.median(t_cache)),
        "p90_s_per_scene": float(np.percentile(t_cache, 90)),
        "median_scene_load_s": float(np.median(t_load)),
        "median_objects": float(np.median(n_obj)),
        "max_objects": int(max(n_obj)),
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "navsim_reference_s_per_scene": [0.22, 0.30],
    }
    print(
        f"metric cache (batches of {res['batch']}): median {res['median_s_per_scene']:.3f} s/scene "
        f"(p90 {res['p90_s_per_scene']:.3f}), "
        f"{res['median_objects']:.0f} objects median; navsim reference 0.22-0.30 s/scene; max RSS "
        f"{res['max_rss_mb']:.0f} MB"
    )
    if args.old:
        old = builds["old"].min(0)
        res["old_median_s_per_scene"] = float(np.median(old))
        res["old_p90_s_per_scene"] = float(np.percentile(old, 90))
        res["paired_ratio"] = statistics.median((t_cache / old).tolist())
        print(
            f"old ({args.old}): median {res['old_median_s_per_scene']:.3f} s/scene (p90 "
            f"{res['old_p90_s_per_scene']:.3f}); new / old per scene, median {res['paired_ratio']:.3f}"
        )
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
