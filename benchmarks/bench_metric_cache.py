"""Benchmark: metric-cache building (prodrive's PDM-Closed + GT interpolation: the block ``prodrive cache-metrics``
writes) per scene, one process.

Usage: python benchmarks/bench_metric_cache.py --data DIR [--split synthetic_test] [--scenes 100] [--passes 1]
    [--json FILE]
With ``--passes P`` every scene is built P times (in P passes over all scenes, the inputs loaded once) and its fastest
build counts: on a host whose speed drifts this is the steadier figure for an A/B.
navsim v1.1's MetricCacheProcessor takes 0.22-0.30 s per scene on this machine kind (0.7-0.9 s with 80 objects),
docs/scoring.md; navsim is not installed here, so that is a recorded reference, not a same-run baseline.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.scoring.metric_cache import metric_cache_block
from prodrive.scoring.navsim_inputs import metric_cache_inputs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="synthetic_test")
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--passes", type=int, default=1, help="builds per scene; its fastest counts")
    ap.add_argument("--json", default="benchmarks/results/metric_cache.json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    paths, yaml_path = data_paths(args.data, args.split)
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path), maps_root=paths.maps_root)
    toks = loader.tokens[:: max(1, len(loader) // args.scenes)][: args.scenes]
    loader.get_scene_from_token(toks[0])  # map load is per process, not per scene
    t_load, n_obj, inputs = [], [], []
    for tok in toks:
        t0 = time.perf_counter()
        scene = loader.get_scene_from_token(tok)
        inputs.append(metric_cache_inputs(scene))
        t_load.append(time.perf_counter() - t0)
        n_obj.append(len(inputs[-1][1][0]))
    builds = np.full((max(1, args.passes), len(toks)), np.inf)
    for p in tqdm(range(len(builds)), desc="passes", disable=len(builds) == 1):
        for i, inp in enumerate(inputs):
            t1 = time.perf_counter()
            metric_cache_block(*inp)
            builds[p, i] = time.perf_counter() - t1
    t_cache = builds.min(0)
    res = {
        "scenes": len(toks),
        "passes": len(builds),
        "median_s_per_scene": float(np.median(t_cache)),
        "p90_s_per_scene": float(np.percentile(t_cache, 90)),
        "median_scene_load_s": float(np.median(t_load)),
        "median_objects": float(np.median(n_obj)),
        "max_objects": int(max(n_obj)),
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "navsim_reference_s_per_scene": [0.22, 0.30],
    }
    print(
        f"metric cache: median {res['median_s_per_scene']:.3f} s/scene (p90 {res['p90_s_per_scene']:.3f}), "
        f"{res['median_objects']:.0f} objects median; navsim reference 0.22-0.30 s/scene; max RSS "
        f"{res['max_rss_mb']:.0f} MB"
    )
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
