"""``prodrive doctor``: check that a NAVSIM-layout dataset is complete and consistent for a split.

Users lose days to partial downloads (navsim#28, #139, #159); this lists every missing or broken piece at once.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import shapely

from prodrive.data.images import read_jpeg
from prodrive.data.loader import list_log_files, scene_windows
from prodrive.data.log_schema import validate_log
from prodrive.data.paths import DataPaths
from prodrive.data.pcd import read_pcd
from prodrive.data.pickle_io import load_pickle
from prodrive.data.scene_filter import SceneFilter
from prodrive.datatypes.enums import CAMERA_NAMES, MAP_LOCATIONS, MAP_VERSION
from prodrive.errors import ProdriveError
from prodrive.maps.schema import SemanticMapLayer

SENSOR_SCOPES = ("none", "current", "history", "all", "logs")
_SCOPE_TEXT = {
    "none": "no sensor files",
    "current": "the current frame of each scene",
    "history": "the agent's history frames of each scene",
    "all": "every frame of each scene (history and future)",
    "logs": "every frame of every log in the folder (whatever the scene filter selects)",
}


@dataclass
class DoctorReport:
    """What ``prodrive doctor`` found: problems make it fail, warnings do not."""

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    checked: list[str] = field(default_factory=list)  # what was checked, in words

    @property
    def ok(self) -> bool:
        return not self.problems

    def format(self, limit: int = 50) -> str:
        lines = [f"{k}: {v}" for k, v in self.counts.items()] + [f"checked: {c}" for c in self.checked]
        if self.warnings:
            lines.append(f"{len(self.warnings)} warning(s):")
            lines += [f"  ! {w}" for w in self.warnings[:limit]]
        if self.problems:
            lines.append(f"{len(self.problems)} problem(s):")
            lines += [f"  x {p}" for p in self.problems[:limit]]
            if len(self.problems) > limit:
                lines.append(f"  ... and {len(self.problems) - limit} more")
        else:
            lines.append("OK: nothing missing or broken in what was checked (above)")
        return "\n".join(lines)


def _check_maps(paths: DataPaths, used_locations: set[str], report: DoctorReport) -> dict:
    from prodrive.maps.api import MapAPI
    from prodrive.maps.gpkg import map_gpkg_path, read_gpkg, read_maps_index
    from prodrive.maps.validate import validate_map_layers

    apis: dict = {}
    try:
        versions = read_maps_index(paths.maps_root)
    except ProdriveError as e:
        report.problems.append(str(e))
        return apis
    for loc in MAP_LOCATIONS:
        if loc not in versions:
            report.problems.append(
                f"{paths.maps_root / (MAP_VERSION + '.json')}: no entry for {loc} (nuPlan needs all four)"
            )
            continue
        gpkg = map_gpkg_path(paths.maps_root, loc, versions[loc])
        if not gpkg.is_file():
            report.problems.append(f"map file missing: {gpkg}")
            continue
        try:
            layers = read_gpkg(gpkg) if loc in used_locations else read_gpkg(gpkg, ("lane_connectors",))
        except ProdriveError as e:
            report.problems.append(str(e))
            continue
        if loc in used_locations:
            report.problems += [f"{gpkg}: {p}" for p in validate_map_layers(layers)]
            apis[loc] = MapAPI.from_layers(loc, layers)
    return apis


def run_doctor(
    paths: DataPaths, scene_filter: SceneFilter, sensors: str = "history", deep: bool = False
) -> DoctorReport:
    """Check logs, scenes, sensor blobs and maps of one split.

    Args:
        paths: dataset folders. scene_filter: the split's scenes. sensors: which frames' blobs must exist:
            none, current (frame index num_history - 1), history (the agent's frames), all (every frame of a scene),
            logs (every frame of every log file, selected by the filter or not).
        deep: also decode every checked JPEG and PCD.
    """
    if sensors not in SENSOR_SCOPES:
        raise ValueError(f"sensors must be one of {SENSOR_SCOPES}, got {sensors!r}")
    report = DoctorReport()
    manifest = paths.data_root / "world.json"
    if manifest.is_file():
        cam = json.loads(manifest.read_text()).get("camera", {})
        report.counts["camera_resolution"] = f"{cam.get('width')}x{cam.get('height')}"  # type: ignore[assignment]
    try:
        files = list_log_files(paths.navsim_logs)
    except (FileNotFoundError, ProdriveError) as e:
        report.problems.append(str(e))
        return report
    report.counts["log_files"] = len(files)
    frames_total = 0
    locations: set[str] = set()
    logs: dict[str, list[dict]] = {}
    for p in files:
        try:
            frames = load_pickle(p)
            validate_log(frames, str(p))
        except ProdriveError as e:
            report.problems.append(str(e))
            continue
        logs[p.stem] = frames
        frames_total += len(frames)
        locations.update(f["map_location"] for f in frames)
    report.counts["frames"] = frames_total
    if scene_filter.log_names is not None:
        missing_logs = sorted(set(scene_filter.log_names) - {p.stem for p in files})
        report.problems += [
            f"scene filter names log {n} but {paths.navsim_logs / (n + '.pkl')} does not exist" for n in missing_logs
        ]
    scenes: dict[str, list[dict]] = {}
    for name, frames in logs.items():
        if scene_filter.log_names is not None and name not in scene_filter.log_names:
            continue
        for token, window in scene_windows(frames, scene_filter, name):
            if scene_filter.tokens is None or token in scene_filter.tokens:
                scenes[token] = window
    if scene_filter.tokens is not None:
        lost = sorted(set(scene_filter.tokens) - set(scenes))
        if lost:
            report.problems.append(f"{len(lost)} scene-filter tokens are not scenes of this split, e.g. {lost[:3]}")
    if scene_filter.max_scenes is not None:
        scenes = dict(list(scenes.items())[: scene_filter.max_scenes])
    report.counts["scenes"] = len(scenes)
    what = "all windows" if scene_filter.tokens is None else f"{len(scene_filter.tokens)} listed tokens"
    report.checked.append(f"{len(logs)} log pickles of {paths.navsim_logs} (every frame's keys, types and shapes)")
    report.checked.append(
        f"{len(scenes)} scenes: {what} of {scene_filter.num_history_frames} + {scene_filter.num_future_frames} "
        f"frames, every {scene_filter.frame_interval} frame(s)"
        + (f", {len(scene_filter.log_names)} named logs" if scene_filter.log_names is not None else "")
    )
    if not scenes:
        report.problems.append(f"the scene filter selects no scene in {paths.navsim_logs}")
    # sensor blobs
    hist = scene_filter.num_history_frames
    idx = {
        "none": [],
        "current": [hist - 1],
        "history": list(range(hist)),
        "all": list(range(scene_filter.num_frames)),
        "logs": [],
    }[sensors]
    needed: dict[str, None] = {}
    chosen = [[w[i] for i in idx] for w in scenes.values()] if sensors != "logs" else list(logs.values())
    for frames in chosen:
        for fr in frames:
            for cam in CAMERA_NAMES:
                needed[fr["cams"][cam]["data_path"]] = None
            needed[fr["lidar_path"]] = None
    missing = [rel for rel in needed if not (paths.sensor_blobs / rel).is_file()]
    report.counts["sensor_files_checked"] = len(needed)
    report.counts["sensor_files_missing"] = len(missing)
    report.problems += [f"sensor file missing: {paths.sensor_blobs / rel}" for rel in missing]
    report.checked.append(
        f"sensor files exist for {_SCOPE_TEXT[sensors]}: {len(needed)} files"
        + (", each decoded" if deep else " (not decoded; --deep decodes them)")
    )
    if deep:
        for rel in needed:
            path = paths.sensor_blobs / rel
            if not path.is_file():
                continue
            try:
                read_pcd(path) if path.suffix == ".pcd" else read_jpeg(path)
            except ProdriveError as e:
                report.problems.append(str(e))
    # maps and route ids
    apis = _check_maps(paths, locations, report)
    report.checked.append(
        f"maps of {sorted(locations)} under {paths.maps_root}; every scene's route ids and ego position on them"
    )
    for token, window in scenes.items():
        cur = window[hist - 1]
        api = apis.get(cur["map_location"])
        if api is None:
            continue
        for rid in cur["roadblock_ids"]:
            if api.roadblock_or_connector(rid) is None:
                report.problems.append(
                    f"scene {token}: route id {rid} is neither a roadblock nor a roadblock connector"
                )
                break
        xy = np.asarray(cur["ego2global_translation"][:2], dtype=np.float64)
        pt = shapely.Point(xy)
        if api.lanes:
            _, d = api.nearest_id((float(xy[0]), float(xy[1])), SemanticMapLayer.LANE)
            if d > 50.0:
                report.problems.append(f"scene {token}: ego is {d:.0f} m from the nearest lane (off the map?)")
        if not any(poly.contains(pt) for poly in api.drivable_polygons()):
            report.warnings.append(
                f"scene {token}: ego rear axle is outside every roadblock, intersection and car park"
            )
    return report
