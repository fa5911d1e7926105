"""Metric-cache inputs from a NAVSIM :class:`~prodrive.datatypes.Scene` (navsim's NavSimScenario conversions).

Boxes go to the global frame by rotating with the ego heading of their frame and adding its rear axle (heading
wrapped); agent velocities are rotated the same way (navsim/planning/scenario_builder/navsim_scenario_utils.py).
"""

from __future__ import annotations

import numpy as np

from prodrive.datatypes.enums import BoxIndex
from prodrive.datatypes.scene import Scene
from prodrive.scoring.config import AGENT_TYPES
from prodrive.scoring.metric_cache import EgoInput
from prodrive.scoring.observation import TrackedBox
from prodrive.scoring.road_graph import RoadGraph


def frame_boxes_global(scene: Scene, idx: int) -> list[TrackedBox]:
    frame = scene.frames[idx]
    ex, ey, eh = (float(v) for v in frame.ego_status.ego_pose)
    c, s = np.cos(eh), np.sin(eh)
    out = []
    ann = frame.annotations
    for i in range(ann.num_boxes):
        b = ann.boxes[i]
        lx, ly, lh = float(b[BoxIndex.X]), float(b[BoxIndex.Y]), float(b[BoxIndex.HEADING])
        gx = lx * c - ly * s + ex
        gy = lx * s + ly * c + ey
        # navsim rotates (x, y, yaw) by the ego heading (yaw normalised), then normalises again when adding the ego
        h1 = np.arctan2(np.sin(lh + eh), np.cos(lh + eh))
        gh = float(np.arctan2(np.sin(h1), np.cos(h1)))
        name = ann.names[i]
        vx = vy = 0.0
        if name in AGENT_TYPES:
            v = ann.velocity_3d[i]
            vx, vy = float(v[0] * c - v[1] * s), float(v[0] * s + v[1] * c)
        out.append(
            TrackedBox(
                ann.track_tokens[i],
                name,
                gx,
                gy,
                gh,
                float(b[BoxIndex.LENGTH]),
                float(b[BoxIndex.WIDTH]),
                float(b[BoxIndex.HEIGHT]),
                vx,
                vy,
            )
        )
    return out


_GRAPHS: dict[int, tuple[object, RoadGraph]] = {}


def road_graph(map_api) -> RoadGraph:
    """The (per-process cached) road graph of a map API."""
    hit = _GRAPHS.get(id(map_api))
    if hit is None or hit[0] is not map_api:
        if len(_GRAPHS) > 8:
            _GRAPHS.clear()
        hit = _GRAPHS[id(map_api)] = (map_api, RoadGraph.from_map_api(map_api))
    return hit[1]


def metric_cache_inputs(scene: Scene):
    """(ego, frames, graph, route ids, traffic lights) for :func:`~prodrive.scoring.metric_cache.build_metric_cache`.

    Raises:
        ValueError: the scene lacks a map or 10 future frames.
    """
    if scene.map_api is None:
        raise ValueError(f"scene {scene.scene_metadata.initial_token} has no map (load it with maps_root)")
    cur = scene.current_frame_idx
    if len(scene.frames) < cur + 11:
        raise ValueError(f"scene {scene.scene_metadata.initial_token}: metric caching needs 10 future frames")
    fr = scene.frames[cur]
    es = fr.ego_status
    ego = EgoInput(
        float(es.ego_pose[0]),
        float(es.ego_pose[1]),
        float(es.ego_pose[2]),
        float(es.ego_velocity[0]),
        float(es.ego_velocity[1]),
        float(es.ego_acceleration[0]),
        float(es.ego_acceleration[1]),
        int(fr.timestamp),
    )
    frames = [frame_boxes_global(scene, cur + k) for k in range(11)]
    lights = [(str(cid), bool(red)) for cid, red in fr.traffic_lights]
    return ego, frames, road_graph(scene.map_api), [str(r) for r in fr.roadblock_ids], lights
