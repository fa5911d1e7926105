"""Sanity statistics of a simulated log: expert collisions, clearance and comfort."""

from __future__ import annotations

import numpy as np
import shapely

from prodrive.geometry.boxes import box_corners
from prodrive.world.scenario import LogWorld
from prodrive.world.simulation import EGO_LENGTH, EGO_WIDTH, ego_box_center


def expert_collisions(world: LogWorld) -> list[tuple[int, str, str]]:
    """(step, track token, category) for every step where the ego box overlaps a participant's box."""
    ego_c = ego_box_center(world.ego_states[:, :3])  # (S, 3)
    ego_corners = box_corners(ego_c[:, 0], ego_c[:, 1], ego_c[:, 2], EGO_LENGTH, EGO_WIDTH)  # (S, 4, 2)
    ego_polys = shapely.polygons(ego_corners)
    hits = []
    for tr in world.tracks:
        idx = np.nonzero(tr.valid)[0]
        if not len(idx):
            continue
        near = np.hypot(tr.xyhv[idx, 0] - ego_c[idx, 0], tr.xyhv[idx, 1] - ego_c[idx, 1]) < 12.0
        idx = idx[near]
        if not len(idx):
            continue
        c = box_corners(tr.xyhv[idx, 0], tr.xyhv[idx, 1], tr.xyhv[idx, 2], tr.length, tr.width)
        inter = shapely.intersects(ego_polys[idx], shapely.polygons(c))
        hits.extend((int(n), tr.token, tr.category) for n in idx[inter])
    return sorted(hits)
