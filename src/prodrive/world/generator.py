"""``prodrive world``: generate a synthetic NAVSIM-layout dataset (maps, logs, sensor blobs, scene filters)."""

from __future__ import annotations

import datetime as dt
import json
import os
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from prodrive import __version__
from prodrive.data.atomic import atomic_write_text
from prodrive.data.parallel import imap_unordered
from prodrive.data.scene_filter import SceneFilter, save_scene_filter
from prodrive.data.writer import write_log
from prodrive.datatypes.enums import MAP_LOCATIONS
from prodrive.maps.api import MapAPI
from prodrive.maps.gpkg import write_maps_root
from prodrive.maps.schema import MapLayers
from prodrive.world.calibration import build_camera_rig
from prodrive.world.checks import expert_collisions
from prodrive.world.config import WorldConfig, config_record
from prodrive.world.frames import build_frames, render_sensors
from prodrive.world.scenario import FAMILY_EVENTS, build_log_world
from prodrive.world.simulation import TURN_LATERAL_ACCEL_RANGE, DriverStyle
from prodrive.world.tiles import TILE_SPACING, Tile, build_tile

#: Synthetic filter name -> NAVSIM data split folder.
SYNTHETIC_SPLITS: dict[str, str] = {"synthetic_train": "trainval", "synthetic_test": "test"}
MAP_VERSION_TAG = "9.99.0"
_LOCATION_GRID = {  # UTM CRS and a plausible origin per nuPlan city
    "us-nv-las-vegas-strip": ("EPSG:32611", (664000.0, 3996000.0)),
    "us-ma-boston": ("EPSG:32619", (330000.0, 4690000.0)),
    "us-pa-pittsburgh-hazelwood": ("EPSG:32617", (585000.0, 4477000.0)),
    "sg-one-north": ("EPSG:32648", (365000.0, 143000.0)),
}
SECONDARY_EVENTS = ("jaywalk", "static_objects")
NUM_SCENE_FRAMES = 14


@dataclass(frozen=True)
class LogSpec:
    """Everything that determines one log (so a worker can rebuild it from scratch)."""

    split: str  # synthetic filter name
    index: int
    log_name: str
    family: str
    events: tuple[str, ...]
    location: str
    tile_index: int
    seed: int
    start_us: int


def _log_name(start_us: int, vehicle: int, index: int) -> str:
    t = dt.datetime.fromtimestamp(start_us / 1e6, tz=dt.timezone.utc)
    return f"{t:%Y.%m.%d.%H.%M.%S}_veh-{vehicle:02d}_{index * 100:05d}_{index * 100 + 99:05d}"


def plan_logs(cfg: WorldConfig, seed: int) -> list[LogSpec]:
    """Deterministic list of logs: families round-robin in a shuffled order, events per family, cities round-robin."""
    rng = np.random.default_rng([seed, 0])
    names, weights = zip(*cfg.family_weights)
    weights = np.asarray(weights) / np.sum(weights)
    specs = []
    tile_counter = Counter()
    for split_idx, (split, n) in enumerate(
        (("synthetic_train", cfg.num_train_logs), ("synthetic_test", cfg.num_test_logs))
    ):
        # stratified: each family gets round(n * w) logs (at least one when n >= number of families of weight > 0;
        # a family of weight 0 gets none)
        counts = np.floor(weights * n).astype(int)
        if n >= np.count_nonzero(weights):
            counts = np.maximum(counts, weights > 0)
        while counts.sum() < n:
            counts[int(np.argmax(weights * n - counts))] += 1
        while counts.sum() > n:
            counts[int(np.argmax(counts))] -= 1
        families = [f for f, c in zip(names, counts) for _ in range(c)]
        families = [families[i] for i in rng.permutation(len(families))]
        seen = Counter()
        for i, family in enumerate(families):
            options = FAMILY_EVENTS[family]
            events = [options[(seen[family] + split_idx) % len(options)]]  # each family cycles through its events
            seen[family] += 1
            if family in ("straight", "curve") and rng.random() < cfg.secondary_event_prob:
                extra = str(rng.choice([e for e in SECONDARY_EVENTS if e not in events]))
                events.append(extra)
            location = MAP_LOCATIONS[(i + 2 * split_idx) % len(MAP_LOCATIONS)]
            start_us = (
                1_620_000_000_000_000 + (split_idx * 2_000 + i) * 3_600_000_000 + int(rng.integers(0, 3_000_000_000))
            )
            specs.append(
                LogSpec(
                    split,
                    i,
                    _log_name(start_us, int(rng.integers(10, 50)), i),
                    family,
                    tuple(events),
                    location,
                    tile_counter[location],
                    int(rng.integers(0, 2**31 - 1)),
                    start_us,
                )
            )
            tile_counter[location] += 1
    return specs


def build_spec_tile(spec: LogSpec, cfg: WorldConfig, variant: int = 0) -> Tile:
    """The log's map tile; ``variant`` > 0 is a regenerated map (another geometry and lane width at the same place),
    used when the expert cannot be made clean on the first one (:func:`generate_log`). A regenerated map of a
    ``varied`` world takes the ``arcs`` shapes (one arc per curve, right-angled junctions): navsim's straight-line TTC
    projection faults a careful driver in some S-bends whatever the traffic (docs/world.md, "Road shapes")."""
    crs, (ox, oy) = _LOCATION_GRID[spec.location]
    k = spec.tile_index
    origin = np.array([ox + (k % 10) * TILE_SPACING, oy + (k // 10) * TILE_SPACING])
    rng = np.random.default_rng([spec.seed, 1] if variant == 0 else [spec.seed, 1, variant])
    length = cfg.frames_per_log * 0.5 * 16.0 + 40.0
    shapes = cfg.road_shapes if variant == 0 else "arcs"
    return build_tile(
        rng,
        spec.family,
        origin,
        (k + 1) * 100_000,
        length,
        crs,
        road_shapes=shapes,
        junction_size=cfg.junction_size,
        turn_share=cfg.junction_turn_share,
    )


EMPTY_BAY_ROUNDS = 2  # re-simulations of the best attempt with the parked cars its faults involve left out


class _Attempt(NamedTuple):
    """One simulated attempt of a log, ranked by (collided, faulted scenes or collision steps)."""

    rank: tuple[int, int]
    attempt: int
    world: object  # LogWorld
    frames: list[dict] | None  # None when the expert collided (frames are built only for the kept attempt then)
    collisions: list
    verdict: dict | None
    variant: int  # map variant
    tile: Tile
    inside: bool  # the expert drove the line through bends


def generate_log(args: tuple) -> dict:
    """Worker: simulate (re-trying while the expert collides or the judge faults it), write the pickle and the sensor
    blobs of one log.

    ``args`` is (spec, cfg, out) or (spec, cfg, out, judge). ``judge(frames, map_api) -> {"ok", "score", ...}`` scores
    an attempt (lower score is better); the first accepted attempt is kept, else the best one. Every rejected attempt
    is recorded under ``repairs`` in the returned row (world.json). The first half of the attempts re-simulate the
    traffic on the log's map; if none is accepted, the second half run on a regenerated map (another junction or curve
    geometry and lane width, ``map_variant`` 1 in the row; the world's maps are written from the kept variant). If
    still none is accepted, ``cfg.repair_attempts`` more run on the best attempt's map with the expert on the line
    through bends (``expert_curve_inside``; the tracked replay of a lane-centred path runs wide in a narrow bend,
    which costs DAC at a kerb): the row's ``expert_curve_inside`` says whether the kept attempt drove it. Last, if the
    best attempt's faults involve parked cars (navsim's straight-line TTC projection meets a car parked on the outside
    of a bend), that attempt is re-simulated with those bays empty, up to EMPTY_BAY_ROUNDS times (``empty_bays`` in
    the row: the parked cars left out). In a world of ``expert_style`` "varied" the log's driver is drawn once and
    drives every attempt (``driver`` in the row).
    """
    spec, cfg, out = args[:3]
    judge = args[3] if len(args) > 3 else None
    import cv2

    cv2.setNumThreads(1)
    variant = 0
    tile = build_spec_tile(spec, cfg, variant)
    # the log's driver: its own stream, so the map, the events and the traffic draws stay those of a uniform world
    style = DriverStyle.draw(np.random.default_rng([spec.seed, 5])) if cfg.expert_style == "varied" else DriverStyle()
    if cfg.junction_turn_speed == "varied":
        a_turn = float(np.random.default_rng([spec.seed, 6]).uniform(*TURN_LATERAL_ACCEL_RANGE))
        style = replace(style, turn_lateral_accel=a_turn)
    api = MapAPI.from_layers(spec.location, tile.layers)
    rig = build_camera_rig(cfg.camera_width, cfg.camera_height)

    def make_frames(world):
        return build_frames(
            np.random.default_rng([spec.seed, 3]),
            world,
            spec.log_name,
            spec.location,
            spec.start_us,
            rig,
            vehicle_name=f"veh-{spec.index % 50:02d}",
        )

    best: _Attempt | None = None
    repairs: list[dict] = []
    tried = 0
    inside = cfg.expert_curve_inside
    for attempt in range(cfg.max_attempts + (0 if inside or judge is None else cfg.repair_attempts)):
        tried = attempt + 1
        if attempt == max(1, cfg.max_attempts // 2) and variant == 0:
            variant = 1  # no clean attempt on this map: regenerate it
            tile = build_spec_tile(spec, cfg, variant)
            api = MapAPI.from_layers(spec.location, tile.layers)
            repairs.append({"attempt": attempt, "reason": "map regenerated (variant 1)"})
        if attempt == cfg.max_attempts:  # no clean attempt on either map: the line through bends on the map of the best
            inside, variant, tile = True, best.variant, best.tile
            api = MapAPI.from_layers(spec.location, tile.layers)
            repairs.append({"attempt": attempt, "reason": f"expert on the line through bends (map variant {variant})"})
        rng = np.random.default_rng([spec.seed, 2, attempt])
        world = build_log_world(
            rng,
            tile,
            api,
            cfg.frames_per_log,
            list(spec.events),
            curve_inside=inside,
            anticipation=cfg.expert_anticipation,
            style=style,
            leader_braking=cfg.leader_braking,
        )
        collisions = expert_collisions(world)
        if collisions:
            repairs.append({"attempt": attempt, "reason": f"expert collision on {len(collisions)} steps"})
            rank = (1, len(collisions))
            if best is None or rank < best.rank:
                best = _Attempt(rank, attempt, world, None, collisions, None, variant, tile, inside)
            continue
        frames = make_frames(world)
        verdict = judge(frames, api) if judge is not None else {"ok": True, "score": 0}
        rank = (0, verdict["score"])
        if best is None or rank < best.rank:
            best = _Attempt(rank, attempt, world, frames, collisions, verdict, variant, tile, inside)
        if verdict["ok"]:
            break
        repairs.append(
            {
                "attempt": attempt,
                "reason": f"scorer faults the human on {verdict['score']} scenes",
                "faults": dict(list(verdict.get("faults", {}).items())[:5]),
            }
        )
    empty: frozenset[str] = frozenset()
    for _ in range(EMPTY_BAY_ROUNDS if judge is not None else 0):
        if best.verdict is None or best.verdict["ok"]:
            break
        parked = {t.token for t in best.world.tracks if t.parked}
        involved = {tok for objs in best.verdict.get("partners", {}).values() for tok in objs} & parked
        if not involved:
            break
        empty = empty | involved
        rng = np.random.default_rng([spec.seed, 2, best.attempt])
        api = MapAPI.from_layers(spec.location, best.tile.layers)
        world = build_log_world(
            rng,
            best.tile,
            api,
            cfg.frames_per_log,
            list(spec.events),
            curve_inside=best.inside,
            empty_bays=empty,
            anticipation=cfg.expert_anticipation,
            style=style,
            leader_braking=cfg.leader_braking,
        )
        collisions = expert_collisions(world)
        if collisions:
            break
        frames = make_frames(world)
        verdict = judge(frames, api)
        repairs.append(
            {
                "attempt": best.attempt,
                "reason": f"{len(empty)} parked car(s) the faults involve left out: the scorer faults the human on "
                f"{verdict['score']} scenes",
            }
        )
        if verdict["score"] >= best.verdict["score"]:
            break
        best = best._replace(rank=(0, verdict["score"]), world=world, frames=frames, verdict=verdict)
    _, attempt, world, frames, collisions, verdict, variant, tile, inside = best
    if frames is None:  # every attempt collided: the least-colliding one is written (and reported)
        frames = make_frames(world)
    data_split = SYNTHETIC_SPLITS[spec.split]
    root = Path(out)
    render_sensors(
        np.random.default_rng([spec.seed, 4]), world, frames, root / "sensor_blobs" / data_split, rig, cfg.lidar
    )
    write_log(root / "navsim_logs" / data_split, spec.log_name, frames)
    row = {
        "log_name": spec.log_name,
        "split": spec.split,
        "family": spec.family,
        "map_variant": variant,
        "lane_width": round(tile.lane_width, 3),
        "events": list(spec.events),
        "location": spec.location,
        "num_frames": len(frames),
        "num_scenes": max(0, len(frames) - NUM_SCENE_FRAMES + 1),
        "attempts": tried,
        "kept_attempt": attempt,
        "expert_curve_inside": inside,
        "expert_collision_steps": len(collisions),
        "expert_check": None
        if judge is None or verdict is None
        else {
            "accepted": bool(verdict["ok"]),
            **{k: v for k, v in verdict.items() if k not in ("ok", "score", "partners")},
        },
        "empty_bays": sorted(t for t in empty if t not in {r.token for r in world.tracks}),
        "repairs": repairs,
        "num_agents": int(sum(t.valid.any() for t in world.tracks)),
        "parked_vehicles": int(sum(1 for t in world.tracks if t.parked)),
        "roadside": tile.roadside.counts() | {"styles": list(tile.roadside.styles), "parking_bays": len(tile.bays)},
        "focus_time": round(float(world.info.get("focus_time", 0.0)), 1),
    }
    if cfg.expert_style == "varied":
        row["driver"] = style.record()
    if cfg.junction_turn_speed == "varied":
        row["turn_lateral_accel"] = round(style.turn_lateral_accel, 3)
    return row


#: The generator's content revision, recorded in world.json and in the resume plan: bumped whenever the same config
#: and seed would write other logs (a resume across revisions would mix two worlds). 2: walkers beside the road no
#: longer hold the expert and traffic up (world/simulation.py, ``walkers_on_road``), and the expert check's last
#: repair leaves out the parked cars a faulted attempt's faults involve (``generate_log``).
GENERATOR_REVISION = 2


def _start_or_resume(out: Path, cfg: WorldConfig, seed: int, judged: bool) -> Path:
    """The folder of finished-log rows (``OUT/.generation``); a rerun with the same plan resumes from it, one with
    another config, seed or generator version is refused (it would mix two worlds)."""
    from prodrive.errors import ConfigError

    progress_dir = out / ".generation"
    plan = {
        "generator": __version__,
        "revision": GENERATOR_REVISION,
        "seed": seed,
        "config": config_record(cfg),
        "expert_check": judged,
    }
    plan_path = progress_dir / "plan.json"
    text = json.dumps(plan, indent=1, sort_keys=True, default=str) + "\n"
    if plan_path.is_file():
        if plan_path.read_text() != text:
            raise ConfigError(
                f"{plan_path}: {out} was started with another config, seed or generator version; "
                "use a fresh --out (or delete the folder)"
            )
    else:
        progress_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(plan_path, text)
    return progress_dir


def generate_world(
    cfg: WorldConfig, out: str | Path, seed: int = 0, workers: int | None = None, progress: bool = True, judge=None
) -> dict:
    """Generate the whole dataset under ``out``; returns the manifest (also written as ``world.json``).

    ``judge``: an optional picklable ``judge(frames, map_api)`` that accepts or rejects each simulated attempt of a
    log (see :func:`generate_log`); ``prodrive world`` passes the scorer's expert check.

    Resumable: each finished log's row is kept in ``OUT/.generation``; rerunning the same command skips those logs
    (generation is deterministic per log, so the result is the same as one uninterrupted run).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    specs = plan_logs(cfg, seed)
    progress_dir = _start_or_resume(out, cfg, seed, judge is not None)
    results: list[dict] = []
    for spec in specs:  # logs finished by an earlier, interrupted run: their row is written after their files
        row = progress_dir / f"{spec.log_name}.json"
        if row.is_file():
            results.append(json.loads(row.read_text()))
    finished = {r["log_name"] for r in results}
    jobs = [(s, cfg, str(out)) + ((judge,) if judge is not None else ()) for s in specs if s.log_name not in finished]
    workers = workers or min(max(len(jobs), 1), os.cpu_count() or 1)
    bar = tqdm(total=len(specs), initial=len(finished), desc="generating logs", unit="log", disable=not progress)

    def record(r: dict) -> None:
        atomic_write_text(progress_dir / f"{r['log_name']}.json", json.dumps(r, sort_keys=True, default=str) + "\n")
        results.append(r)
        bar.update()

    if workers > 1:
        for r in imap_unordered(generate_log, jobs, workers):
            record(r)
    else:
        for job in jobs:
            record(generate_log(job))
    bar.close()
    results.sort(key=lambda r: (r["split"], r["log_name"]))
    # Maps, written from each log's kept map variant: every tile of a location goes into that location's GPKG; each
    # city needs at least one connector.
    variants = {r["log_name"]: r["map_variant"] for r in results}
    maps: dict[str, MapLayers] = {}
    for spec in specs:
        tile = build_spec_tile(spec, cfg, variants[spec.log_name])
        maps.setdefault(spec.location, MapLayers(crs=tile.layers.crs)).extend(tile.layers)
    depot_index = 90
    for loc in MAP_LOCATIONS:
        if loc not in maps or not maps[loc].layers["lane_connectors"]:
            depot = LogSpec("synthetic_train", -1, "depot", "cross_junction", (), loc, depot_index, seed + 7, 0)
            tile = build_spec_tile(depot, cfg)
            maps.setdefault(loc, MapLayers(crs=tile.layers.crs)).extend(tile.layers)
    write_maps_root(out / "maps", maps, version=MAP_VERSION_TAG)
    for split, data_split in SYNTHETIC_SPLITS.items():
        logs = [r["log_name"] for r in results if r["split"] == split]
        save_scene_filter(out / "scene_filters" / f"{split}.yaml", SceneFilter(frame_interval=1, log_names=tuple(logs)))
    manifest = {
        "format": "navsim-v1.1",
        "generator": f"prodrive {__version__}",
        "generator_revision": GENERATOR_REVISION,
        "preset": cfg.preset,
        "seed": seed,
        "config": config_record(cfg),
        "camera": {"width": cfg.camera_width, "height": cfg.camera_height},
        "map_version": MAP_VERSION_TAG,
        "splits": {
            split: {
                "data_split": ds,
                "scene_filter": f"scene_filters/{split}.yaml",
                "num_logs": sum(r["split"] == split for r in results),
                "num_scenes": sum(r["num_scenes"] for r in results if r["split"] == split),
            }
            for split, ds in SYNTHETIC_SPLITS.items()
        },
        "mix": {
            split: {
                "families": dict(sorted(Counter(r["family"] for r in results if r["split"] == split).items())),
                "events": dict(sorted(Counter(e for r in results if r["split"] == split for e in r["events"]).items())),
            }
            for split in SYNTHETIC_SPLITS
        },
        "logs": {r["log_name"]: r for r in results},
    }
    atomic_write_text(out / "world.json", json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n")
    return manifest


__all__ = ["SYNTHETIC_SPLITS", "generate_world", "plan_logs"]
