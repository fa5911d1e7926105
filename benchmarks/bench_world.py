"""Benchmark: synthetic-world generation and scene loading speed (prints a table, writes JSON).

Usage: python benchmarks/bench_world.py [--preset ci|small] [--out DIR] [--workers N] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

from bench_host import cpu_model, machine
from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.pickle_io import load_pickle
from prodrive.data.scene_filter import load_scene_filter
from prodrive.datatypes.sensors import SensorConfig
from prodrive.world.config import world_config
from prodrive.world.generator import generate_world


def _du(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def bench_loading(root: Path, split: str, max_full: int = 40) -> dict:
    paths, yaml_path = data_paths(root, split)
    sf = load_scene_filter(yaml_path)
    t0 = time.perf_counter()
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, sf, maps_root=paths.maps_root)
    t_index = time.perf_counter() - t0
    n = len(loader)
    t0 = time.perf_counter()
    for tok in loader.tokens:
        loader.get_scene_metadata(tok)
    t_meta = time.perf_counter() - t0
    toks = loader.tokens[:max_full]
    loader.get_scene_from_token(toks[0])  # map load (cached per process) is not per-scene cost
    t0 = time.perf_counter()
    for tok in toks:
        loader.get_scene_from_token(tok)
    t_scene = time.perf_counter() - t0
    sensor_loader = SceneLoader(
        paths.navsim_logs, paths.sensor_blobs, sf, SensorConfig.build_all_sensors([3]), maps_root=paths.maps_root
    )
    t0 = time.perf_counter()
    for tok in toks:
        sensor_loader.get_agent_input_from_token(tok)
    t_sensor = time.perf_counter() - t0
    # baseline in the same run: what navsim's SceneLoader does per log (a full pickle load) without our index
    files = sorted(paths.navsim_logs.glob("*.pkl"))
    t0 = time.perf_counter()
    for f in files:
        load_pickle(f)
    t_pickles = time.perf_counter() - t0
    return {
        "split": split,
        "scenes": n,
        "index_scenes_per_s": n / t_index,
        "metadata_scenes_per_s": n / max(t_meta, 1e-9),
        "scene_objects_per_s": len(toks) / t_scene,
        "agent_inputs_with_8cams_lidar_per_s": len(toks) / t_sensor,
        "pickle_load_s_per_log": t_pickles / len(files),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="ci")
    ap.add_argument("--out", default="/tmp/prodrive_bench_world")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--json", default="benchmarks/results/world.json")
    ap.add_argument("--keep", action="store_true")
    args = ap.parse_args()
    out = Path(args.out) / args.preset
    if out.exists():
        shutil.rmtree(out)
    cfg = world_config(args.preset)
    t0 = time.perf_counter()
    manifest = generate_world(cfg, out, seed=0, workers=args.workers)
    t_gen = time.perf_counter() - t0
    scenes = sum(s["num_scenes"] for s in manifest["splits"].values())
    frames = sum(r["num_frames"] for r in manifest["logs"].values())
    size = _du(out)
    res = {
        "machine": machine(),
        "cpu": cpu_model(),
        "preset": args.preset,
        "workers": args.workers,
        "generation": {
            "seconds": t_gen,
            "scenes": scenes,
            "frames": frames,
            "scenes_per_s": scenes / t_gen,
            "frames_per_s": frames / t_gen,
            "bytes": size,
            "bytes_per_scene": size / scenes,
            "bytes_per_frame": size / frames,
            "splits": manifest["splits"],
            "mix": manifest["mix"],
            "expert_collision_logs": sum(1 for r in manifest["logs"].values() if r["expert_collision_steps"]),
            "mean_attempts": sum(r["attempts"] for r in manifest["logs"].values()) / len(manifest["logs"]),
        },
        "loading": [bench_loading(out, s) for s in ("synthetic_train", "synthetic_test")],
    }
    g = res["generation"]
    print(f"{'preset':<8} {'scenes':>7} {'frames':>7} {'time [s]':>9} {'scenes/s':>9} {'MB/scene':>9}")
    print(
        f"{args.preset:<8} {scenes:>7} {frames:>7} {t_gen:>9.1f} {g['scenes_per_s']:>9.2f} "
        f"{g['bytes_per_scene'] / 1e6:>9.3f}"
    )
    print(f"\n{'split':<16} {'scenes':>7} {'index/s':>9} {'meta/s':>10} {'Scene/s':>9} {'AgentIn+sensors/s':>18}")
    for r in res["loading"]:
        print(
            f"{r['split']:<16} {r['scenes']:>7} {r['index_scenes_per_s']:>9.0f} {r['metadata_scenes_per_s']:>10.0f} "
            f"{r['scene_objects_per_s']:>9.1f} {r['agent_inputs_with_8cams_lidar_per_s']:>18.1f}"
        )
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2, default=str) + "\n")
    print(f"\nwrote {args.json}")
    if not args.keep:
        shutil.rmtree(out)


if __name__ == "__main__":
    main()
