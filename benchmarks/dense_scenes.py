"""Dense scoring scenes for the scorer benchmarks: generated junction / car-park / straight maps, heavy traffic.

Each scene is one metric cache built the way ``prodrive cache-metrics`` builds it (route correction, PDM-Closed, the
ground-truth interpolation), from a log of the world generator (map, ego expert, scripted and background traffic),
with extra objects placed on the map's drivable area near the ego until every frame holds at least ``min_objects``:
parked and queued vehicles (stopped), moving vehicles along their heading, pedestrians and static objects. So the
scenes carry what makes navtest's dense Las Vegas / Boston scenes expensive: many objects and junction maps with many
polygons. The scenes are cached as metric-cache interchange JSON under ``--cache`` (default
``~/.cache/prodrive/dense_scenes``), keyed by a fingerprint of the code that generates them (this file and the
packages ``world``, ``maps`` and ``data``), so the benchmarks rebuild them once per machine and generator version and
never score scenes an older generator built.

Usage: python benchmarks/dense_scenes.py [--scenes 10] [--min-objects 50] [--cache DIR]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
from shapely import prepare
from shapely.geometry import Point
from shapely.ops import unary_union

FAMILIES = ("cross_junction", "t_junction", "carpark", "straight", "cross_junction")
CATEGORIES = (("vehicle", 0.6), ("pedestrian", 0.2), ("bicycle", 0.05), ("generic_object", 0.1), ("traffic_cone", 0.05))
SIZES = {
    "vehicle": (4.8, 2.0, 1.6),
    "pedestrian": (0.7, 0.7, 1.8),
    "bicycle": (1.8, 0.6, 1.5),
    "generic_object": (1.0, 1.0, 1.0),
    "traffic_cone": (0.4, 0.4, 0.8),
}


def default_cache() -> Path:
    return Path(os.environ.get("PRODRIVE_DENSE_CACHE", Path.home() / ".cache" / "prodrive" / "dense_scenes"))


def generator_fingerprint() -> str:
    """12 hex digits of SHA-256 over this file and the sources of ``prodrive.world`` / ``maps`` / ``data``."""
    import hashlib

    import prodrive

    root = Path(prodrive.__file__).parent
    h = hashlib.sha256(Path(__file__).read_bytes())
    for f in sorted(p for pkg in ("world", "maps", "data") for p in (root / pkg).rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _extra_objects(rng: np.random.Generator, ego, graph, count: int, taken: list[np.ndarray]):
    """``count`` objects on the drivable area within 60 m of the ego, each as 11 frames of TrackedBox."""
    from prodrive.scoring.observation import TrackedBox
    from prodrive.scoring.route import drivable_area

    area = unary_union([p for _, _, p in drivable_area(graph, ego.center, 70.0)]).intersection(
        Point(*ego.center).buffer(60.0)
    )
    lo, hi = np.array(area.bounds[:2]), np.array(area.bounds[2:])
    prepare(area)
    names, weights = zip(*CATEGORIES)
    out, tries = [], 0
    while len(out) < count and tries < 500 * count:
        tries += 1
        xy = rng.uniform(lo, hi)
        if min(np.hypot(*(xy - t)) for t in taken) < 3.0 or not area.contains(Point(*xy)):
            continue
        cat = str(rng.choice(names, p=np.asarray(weights) / sum(weights)))
        length, width, height = SIZES[cat]
        heading = float(rng.uniform(-np.pi, np.pi))
        speed = 0.0
        if cat == "vehicle" and rng.random() < 0.4:
            speed = float(rng.uniform(2.0, 10.0))
        elif cat in ("pedestrian", "bicycle") and rng.random() < 0.7:
            speed = float(rng.uniform(0.8, 4.0))
        vx, vy = speed * np.cos(heading), speed * np.sin(heading)
        tok = f"dense{len(out):03d}{rng.integers(1 << 30):08x}"
        out.append(
            [
                TrackedBox(
                    tok,
                    cat,
                    float(xy[0] + vx * 0.5 * k),
                    float(xy[1] + vy * 0.5 * k),
                    heading,
                    length,
                    width,
                    height,
                    vx,
                    vy,
                )
                for k in range(11)
            ]
        )
        taken.append(xy)
    return out


def dense_cache_inputs(num_scenes: int = 10, min_objects: int = 50, seed: int = 0) -> list[tuple]:
    """The metric-cache inputs (ego, frames, graph, route ids, traffic lights) of ``num_scenes`` dense scenes, each
    with its family name appended (deterministic per seed)."""
    import torch

    from prodrive.data.loader import scene_from_frames, scene_windows
    from prodrive.data.scene_filter import SceneFilter
    from prodrive.datatypes.sensors import SensorConfig
    from prodrive.maps.api import MapAPI
    from prodrive.scoring.navsim_inputs import metric_cache_inputs
    from prodrive.world.calibration import build_camera_rig
    from prodrive.world.frames import build_frames
    from prodrive.world.scenario import FAMILY_EVENTS, build_log_world
    from prodrive.world.tiles import build_tile

    torch.set_num_threads(1)
    rig = build_camera_rig(64, 36)
    sf = SceneFilter(frame_interval=4)
    inputs = []
    for i in range(num_scenes):
        family = FAMILIES[i % len(FAMILIES)]
        rng = np.random.default_rng([seed, i])
        tile = build_tile(
            rng, family, np.array([664000.0 + 1000.0 * i, 3996000.0]), (i + 1) * 100_000, 300.0, "EPSG:32611"
        )
        api = MapAPI.from_layers("us-nv-las-vegas-strip", tile.layers)
        events = list(FAMILY_EVENTS[family][:1]) if FAMILY_EVENTS.get(family) else []
        world = build_log_world(rng, tile, api, 24, events)
        frames = build_frames(
            rng, world, f"dense_{i:02d}", "us-nv-las-vegas-strip", 1_600_000_000_000_000, rig, "veh-00"
        )
        windows = scene_windows(frames, sf, f"dense scene {i}")
        token, window = windows[len(windows) // 2]
        scene = scene_from_frames(
            window, Path("."), sf.num_history_frames, sf.num_future_frames, SensorConfig.build_no_sensors(), api
        )
        ego, obs_frames, graph, route, lights = metric_cache_inputs(scene)
        have = min(len(f) for f in obs_frames)
        taken = [ego.center] + [np.array([b.x, b.y]) for b in obs_frames[0]]
        for track in _extra_objects(rng, ego, graph, max(0, min_objects + 5 - have), taken):
            for k, box in enumerate(track):
                obs_frames[k].append(box)
        inputs.append((ego, obs_frames, graph, route, lights, family))
    return inputs


def build_dense_scenes(num_scenes: int = 10, min_objects: int = 50, seed: int = 0) -> list[dict]:
    """Metric-cache interchange blocks of ``num_scenes`` dense scenes (deterministic per seed)."""
    from prodrive.scoring.interchange import interchange_from_scene
    from prodrive.scoring.metric_cache import build_metric_cache

    blocks = []
    for *inputs, family in dense_cache_inputs(num_scenes, min_objects, seed):
        scoring_scene, block = build_metric_cache(*inputs)
        block = interchange_from_scene(scoring_scene, np.asarray(block["pdm_closed_states_10hz"]))
        block["family"] = family
        blocks.append(block)
    return blocks


def dense_scene_paths(
    num_scenes: int = 10, min_objects: int = 50, seed: int = 0, cache: Path | None = None
) -> list[Path]:
    """Paths of the cached interchange files, building the missing ones."""
    from prodrive.data.atomic import atomic_write_text

    cache = Path(cache or default_cache()) / f"seed{seed}_min{min_objects}_{generator_fingerprint()}"
    paths = [cache / f"dense_{i:02d}.json" for i in range(num_scenes)]
    if not all(p.exists() for p in paths):
        cache.mkdir(parents=True, exist_ok=True)
        for p, block in zip(paths, build_dense_scenes(num_scenes, min_objects, seed)):
            atomic_write_text(p, json.dumps(block))
    return paths


def dense_proposals(scene, k: int, rng: np.random.Generator) -> np.ndarray:
    """(K, 8, 3) ego-frame proposals: half the PDM-Closed reference rescaled, half constant-curvature arcs
    (0-15 m/s, curvature within +-0.12 1/m), so they cross lanes, junction corners and the objects' paths."""
    ref = scene.pdm_closed_reference.cpu().numpy()  # (41, 3) global rear axle
    x0, y0, h0 = scene.ego_state[:3].tolist()
    c, s = np.cos(h0), np.sin(h0)
    d = ref[5::5, :2] - [x0, y0]
    base = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], ref[5::5, 2] - h0], -1)  # (8, 3) ego frame
    half = k // 2
    scaled = base[None] * rng.uniform(0.6, 1.3, (half, 1, 1))
    t = np.arange(1, 9) * 0.5
    v = rng.uniform(0.0, 15.0, (k - half, 1))
    kappa = rng.uniform(-0.12, 0.12, (k - half, 1))
    arc = v * t  # (K - half, 8) arc length
    yaw = kappa * arc
    safe = np.where(np.abs(kappa) < 1e-9, 1.0, kappa)
    x = np.where(np.abs(kappa) < 1e-9, arc, np.sin(yaw) / safe)
    y = np.where(np.abs(kappa) < 1e-9, 0.0, (1.0 - np.cos(yaw)) / safe)
    arcs = np.stack([x, y, yaw], -1)
    out = np.concatenate([scaled, arcs])
    out[..., 2] = np.arctan2(np.sin(out[..., 2]), np.cos(out[..., 2]))
    return out


def thin_objects(block: dict, keep: float) -> dict:
    """The interchange block with only the first ``keep`` fraction of its object tokens (in order of appearance)."""
    tokens = list(dict.fromkeys(o["token"] for frame in block["observation_10hz"] for o in frame))
    kept = set(tokens[: int(round(keep * len(tokens)))])
    return {
        **block,
        "observation_10hz": [[o for o in frame if o["token"] in kept] for frame in block["observation_10hz"]],
    }


def dense_inputs(
    device: str, b: int, k: int, seed: int = 0, cache: Path | None = None, transform=None, scene_offset: int = 0
):
    """(B, K, 8, 3) proposals and the batch of B dense scenes (the 10 cached ones, cycled from ``scene_offset``) they
    are scored against; ``transform`` maps each interchange block before the scene is built."""
    import torch

    from prodrive.scoring import SceneBatch
    from prodrive.scoring.interchange import scene_from_interchange

    paths = dense_scene_paths(cache=cache)
    blocks = [json.loads(paths[(scene_offset + i) % len(paths)].read_text()) for i in range(b)]
    scenes = [scene_from_interchange(transform(bl) if transform else bl, device=device) for bl in blocks]
    rng = np.random.default_rng(seed)
    props = np.stack([dense_proposals(s, k, rng) for s in scenes])
    return torch.tensor(props, device=device), SceneBatch.collate(scenes)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--min-objects", type=int, default=50)
    ap.add_argument("--cache", type=Path, default=None)
    args = ap.parse_args()
    from prodrive.scoring.interchange import load_interchange

    for p in dense_scene_paths(args.scenes, args.min_objects, cache=args.cache):
        s = load_interchange(p)
        fam = json.loads(p.read_text()).get("family")
        print(
            f"{p.name}: {fam:>15}  objects {len(s.obs_tokens):>3}  boxes {int(s.obs_valid.sum()):>5}  polygons "
            f"{len(s.map_tokens):>3}"
            f"  edges {sum(sum(len(r) for r in rings) for rings in s.map_rings):>5}"
        )


if __name__ == "__main__":
    main()
