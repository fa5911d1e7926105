"""Shared CLI helpers: dataset options (with navsim's environment variables) and scene loading."""

from __future__ import annotations

import argparse
from pathlib import Path

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import DataPaths, data_paths
from prodrive.data.scene_filter import SceneFilter, load_scene_filter
from prodrive.datatypes.sensors import SensorConfig


def add_data_args(p: argparse.ArgumentParser, split_default: str | None = None) -> None:
    p.add_argument("--data", help="dataset root (default: $OPENSCENE_DATA_ROOT)")
    p.add_argument("--maps-root", help="nuPlan maps root (default: $NUPLAN_MAPS_ROOT, else DATA/maps)")
    p.add_argument(
        "--split",
        default=split_default,
        required=split_default is None,
        help="split / scene-filter name (synthetic_train, synthetic_test, navtest, ...) or a data-split folder",
    )
    p.add_argument(
        "--scene-filter",
        help="scene-filter YAML (default: DATA/scene_filters/<split>.yaml if present, else all scenes)",
    )


def resolve_data(args: argparse.Namespace) -> tuple[DataPaths, SceneFilter]:
    paths, filter_yaml = data_paths(args.data, args.split, args.maps_root)
    yaml_path = Path(args.scene_filter) if getattr(args, "scene_filter", None) else filter_yaml
    scene_filter = load_scene_filter(yaml_path) if yaml_path is not None else SceneFilter()
    return paths, scene_filter


def scene_loader(args: argparse.Namespace, sensor_config: SensorConfig | None = None) -> SceneLoader:
    paths, scene_filter = resolve_data(args)
    return SceneLoader(paths.navsim_logs, paths.sensor_blobs, scene_filter, sensor_config, maps_root=paths.maps_root)
