"""Dataset locations: the NAVSIM layout under a data root, resolved from options or navsim's environment variables."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from prodrive.data.scene_filter import NAVSIM_DATA_SPLITS
from prodrive.errors import ConfigError


@dataclass(frozen=True)
class DataPaths:
    """Folders of one split of a NAVSIM-layout dataset.

    Attributes:
        data_root: ``$OPENSCENE_DATA_ROOT``. maps_root: ``$NUPLAN_MAPS_ROOT`` (default ``<data_root>/maps``).
        data_split: the folder name under navsim_logs/ and sensor_blobs/ (trainval, test, mini, ...).
    """

    data_root: Path
    maps_root: Path
    data_split: str

    @property
    def navsim_logs(self) -> Path:
        return self.data_root / "navsim_logs" / self.data_split

    @property
    def sensor_blobs(self) -> Path:
        return self.data_root / "sensor_blobs" / self.data_split


def resolve_data_root(data_root: str | Path | None) -> Path:
    """``data_root`` if given, else ``$OPENSCENE_DATA_ROOT``; raises ConfigError when neither is set."""
    root = data_root or os.environ.get("OPENSCENE_DATA_ROOT")
    if not root:
        raise ConfigError("no dataset root: pass --data DIR or set OPENSCENE_DATA_ROOT")
    return Path(root).expanduser()


def resolve_maps_root(data_root: Path, maps_root: str | Path | None = None) -> Path:
    root = maps_root or os.environ.get("NUPLAN_MAPS_ROOT") or (data_root / "maps")
    return Path(root).expanduser()


def split_mapping(data_root: Path) -> dict[str, str]:
    """Filter / train_test_split name -> data split folder: navsim's table plus the dataset's ``world.json``."""
    mapping = dict(NAVSIM_DATA_SPLITS)
    manifest = data_root / "world.json"
    if manifest.is_file():
        for name, entry in json.loads(manifest.read_text()).get("splits", {}).items():
            mapping[name] = entry["data_split"]
    return mapping


def resolve_split(data_root: Path, split: str) -> tuple[str, Path | None]:
    """(data split folder, scene-filter YAML if the dataset ships one) for a split name.

    A name that is a folder under navsim_logs/ is taken as the data split itself (all scenes).
    """
    mapping = split_mapping(data_root)
    yaml_path = data_root / "scene_filters" / f"{split}.yaml"
    if split in mapping:
        return mapping[split], (yaml_path if yaml_path.is_file() else None)
    if (data_root / "navsim_logs" / split).is_dir():
        return split, None
    raise ConfigError(
        f"unknown split {split!r}: not in {sorted(mapping)} and no folder navsim_logs/{split} under {data_root}"
    )


def data_paths(
    data_root: str | Path | None, split: str, maps_root: str | Path | None = None
) -> tuple[DataPaths, Path | None]:
    root = resolve_data_root(data_root)
    data_split, filter_yaml = resolve_split(root, split)
    return DataPaths(root, resolve_maps_root(root, maps_root), data_split), filter_yaml
