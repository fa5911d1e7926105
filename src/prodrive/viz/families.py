"""One picture per scenario family of a synthetic world (for the README)."""

from __future__ import annotations

import json
from pathlib import Path

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.datatypes.sensors import SensorConfig
from prodrive.viz.scene import save_scene_png


def save_family_pictures(data_root: Path, out_dir: Path, split: str = "synthetic_train") -> list[Path]:
    """For each family in ``world.json``, render the middle scene of its first log; returns the written files."""
    manifest = json.loads((data_root / "world.json").read_text())
    paths, filter_yaml = data_paths(data_root, split)
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(filter_yaml),
                         SensorConfig.build_all_sensors([3]), maps_root=paths.maps_root)
    per_log = loader.get_tokens_list_per_log()
    written, seen = [], set()
    for name, info in sorted(manifest["logs"].items()):
        key = (info["family"], tuple(info["events"]))
        if info["split"] != split or key in seen or name not in per_log:
            continue
        seen.add(key)
        toks = per_log[name]
        scene = loader.get_scene_from_token(toks[len(toks) // 2])
        title = f"{info['family']} - {', '.join(info['events'])}   ({name})"
        written.append(save_scene_png(scene, out_dir / f"{info['family']}__{'_'.join(info['events'])}.png", title))
    return written
