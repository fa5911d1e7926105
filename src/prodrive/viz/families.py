"""One picture per scenario family of a synthetic world (for the README)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.datatypes.sensors import SensorConfig
from prodrive.viz.scene import save_scene_png


def save_family_pictures(
    data_root: Path, out_dir: Path, split: str = "synthetic_train", dpi: int = 90, per_family: bool = False
) -> list[Path]:
    """For each family in ``world.json``, render the middle scene of its first log; returns the written files."""
    manifest = json.loads((data_root / "world.json").read_text())
    paths, filter_yaml = data_paths(data_root, split)
    loader = SceneLoader(
        paths.navsim_logs,
        paths.sensor_blobs,
        load_scene_filter(filter_yaml),
        SensorConfig.build_all_sensors([3]),
        maps_root=paths.maps_root,
    )
    per_log = loader.get_tokens_list_per_log()
    written, seen = [], set()
    for name, info in sorted(manifest["logs"].items()):
        key = info["family"] if per_family else (info["family"], tuple(info["events"]))
        if info["split"] != split or key in seen or name not in per_log:
            continue
        seen.add(key)
        toks = per_log[name]
        # the scene whose current frame is at the event (current frame = window start + 3, frame_interval 1)
        current = int(round(info.get("focus_time", 0.0) / 0.5))
        scene = loader.get_scene_from_token(toks[int(np.clip(current - 3, 0, len(toks) - 1))])
        title = f"{info['family']} - {', '.join(info['events'])}   ({name})"
        stem = f"{info['family']}__{'_'.join(info['events'])}"
        written.append(save_scene_png(scene, out_dir / f"{stem}.png", title, dpi=dpi))
    return written
