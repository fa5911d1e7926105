"""The PDM sub-metrics (…/pdm_planner/scoring/pdm_scorer.py@v1.1), vectorised over proposals and objects.

Every metric here is computed for one scene's K proposals at a time. NC and TTC keep navsim's per-proposal,
permanent ignore lists; because a token enters a list at its first not-at-fault (resp. non-violating) contact,
the first contact of each (proposal, token) pair decides its whole effect, which makes both metrics dense
tensor operations without a Python loop over proposals, objects or time.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from prodrive.scoring.config import BBCoordsIndex, EgoAreaIndex, MapType, PDMScorerConfig, StateIndex
from prodrive.scoring.geometry import boxes_hit_objects, convex_intersects, is_agent_ahead, is_agent_behind, points_in_polygons, project_on_linestring, quad_centroid

TTC_OFFSETS = (0, 3, 6, 9)  # [steps of 0.1 s], hard-coded in navsim
EGO_STOPPED_SPEED = 5e-2  # [m/s] collision classification (<=)
DRIVABLE_TYPES = (MapType.ROADBLOCK, MapType.INTERSECTION, MapType.DRIVABLE_AREA, MapType.CARPARK_AREA)
LANE_TYPES = (MapType.LANE, MapType.LANE_CONNECTOR)


@dataclass
class SceneTensors:
    """One scene's slice of a :class:`~prodrive.scoring.scene.SceneBatch`."""

    centerline: torch.Tensor  # (N, 2)
    map_edges: torch.Tensor  # (M, E, 2, 2)
    map_edge_valid: torch.Tensor  # (M, E)
    map_types: torch.Tensor  # (M,)
    map_on_route: torch.Tensor  # (M,)
    obs_corners: torch.Tensor  # (51, A, 4, 2)
    obs_valid: torch.Tensor  # (51, A)
    obs_stopped: torch.Tensor  # (A,)
    obs_red_light: torch.Tensor  # (A,)
    obs_collision_score: torch.Tensor  # (A,)
    polygon_index: object = None  # PolygonIndex of the map polygons
    obs_centroid: torch.Tensor | None = None  # (51, A, 2) GEOS centroids of obs_corners

    def centroids(self) -> torch.Tensor:
        if self.obs_centroid is None:
            self.obs_centroid = quad_centroid(self.obs_corners)
        return self.obs_centroid


def _isin(types: torch.Tensor, wanted: tuple) -> torch.Tensor:
    out = torch.zeros_like(types, dtype=torch.bool)
    for w in wanted:
        out |= types == int(w)
    return out


def ego_areas(coords: torch.Tensor, states: torch.Tensor, scene: SceneTensors) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-step ego-area flags and whether the rear axle lies in an intersection.

    Args:
        coords: (K, T, 5, 2) ego corners + centre. states: (K, T, 11).

    Returns:
        areas (K, T, 3) bool (``EgoAreaIndex``), rear_axle_in_intersection (K, T) bool.
    """
    k, t = coords.shape[:2]
    pts = torch.cat([coords, states[..., None, : StateIndex.HEADING]], dim=-2)  # (K, T, 6, 2): 4 corners, centre, rear axle
    lanes = _isin(scene.map_types, LANE_TYPES)
    drivable = _isin(scene.map_types, DRIVABLE_TYPES)
    is_inter = scene.map_types == int(MapType.INTERSECTION)
    m = scene.map_types.shape[0]
    if scene.polygon_index is not None:
        idx = scene.polygon_index
        pad = m - idx.num_polygons

        # one pass over the polygons: corners against lanes and drivable areas, the centre against on-route lanes,
        # the rear axle against intersections
        groups = torch.stack([lanes | drivable] * 4 + [scene.map_on_route, is_inter])[:, : idx.num_polygons]  # (6, M)
        mask = groups[None, None].expand(k, t, -1, -1).reshape(-1, groups.shape[-1])
        r = idx.contains(pts.reshape(-1, 2), mask)
        if pad > 0:  # batch padding polygons contain nothing
            r = torch.cat([r, torch.zeros((r.shape[0], pad), dtype=torch.bool, device=r.device)], 1)
        r = r.reshape(k, t, 6, m)
        corners, center, rear_in = r[:, :, :4], r[:, :, 4], r[:, :, 5]
        inside = None
    else:
        inside = points_in_polygons(pts.reshape(-1, 2), scene.map_edges, scene.map_edge_valid).reshape(k, t, 6, -1)
        corners, center, rear_in = inside[:, :, :4], inside[:, :, 4], inside[:, :, 5]
    lane_counts = (corners & lanes).sum(-2)  # (K, T, M) corners inside each lane
    multiple = ((lane_counts > 0).sum(-1) > 1) & ~((lane_counts == 4) & lanes).any(-1)
    non_drivable = ~((corners & drivable).any(-1)).all(-1)
    oncoming = ~(center & scene.map_on_route).any(-1)
    in_intersection = (rear_in & is_inter).any(-1)
    return torch.stack([multiple, non_drivable, oncoming], dim=-1), in_intersection


def _first_true(mask: torch.Tensor, dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(any, index of the first True) along ``dim``."""
    anyv = mask.any(dim)
    idx = torch.argmax(mask.to(torch.uint8), dim=dim)
    return anyv, idx


def no_at_fault_collisions(coords, states, areas, scene: SceneTensors) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """NC in {0, 0.5, 1} per proposal, the first at-fault step and that object's index (-1 if none).

    Args:
        coords: (K, T, 5, 2). states: (K, T, 11). areas: (K, T, 3).
    """
    k, t = coords.shape[:2]
    ego = coords[:, :, :4]  # (K, T, 4, 2)
    obj = scene.obs_corners[:t]  # (T, A, 4, 2)
    valid = scene.obs_valid[:t] & ~scene.obs_red_light[None]  # (T, A)
    hits = boxes_hit_objects(ego, obj, valid)  # (K, T, A)
    has, first = _first_true(hits, dim=1)  # (K, A) the first contact decides (ignore lists are permanent)
    kk = torch.arange(k, device=coords.device)[:, None].expand_as(first)
    aa = torch.arange(obj.shape[1], device=coords.device)[None].expand_as(first)
    st = states[kk, first]  # (K, A, 11) ego state at the first contact
    ob = obj[first, aa]  # (K, A, 4, 2) object polygon then
    ego_stopped = torch.hypot(st[..., StateIndex.VELOCITY_X], st[..., StateIndex.VELOCITY_Y]) <= EGO_STOPPED_SPEED
    behind = is_agent_behind(st[..., :3], scene.centroids()[first, aa])
    cf = coords[kk, first]  # (K, A, 5, 2)
    front = convex_intersects(torch.stack([cf[..., BBCoordsIndex.FRONT_LEFT, :], cf[..., BBCoordsIndex.FRONT_RIGHT, :]], -2), ob)
    track_stopped = scene.obs_stopped[None].expand_as(first)
    ar = areas[kk, first]  # (K, A, 3)
    lateral_fault = ar[..., EgoAreaIndex.MULTIPLE_LANES] | ar[..., EgoAreaIndex.NON_DRIVABLE_AREA]
    active = ~ego_stopped & ~track_stopped & ~behind
    at_fault = ~ego_stopped & (track_stopped | (active & front) | (active & ~front & lateral_fault))
    counted = has & at_fault
    score = torch.where(counted, scene.obs_collision_score[None], torch.ones_like(counted, dtype=coords.dtype))
    nc = score.amin(-1)
    t_first, agent = _first_event(counted, first)
    return nc, t_first, agent


def _first_event(counted: torch.Tensor, step: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Earliest step over counted tokens and that token's index, (K,) each; -1 where no token counts."""
    big = torch.full_like(step, 2**30)
    t = torch.where(counted, step, big)
    t_min, agent = t.min(-1)
    none = t_min >= 2**30
    return torch.where(none, -torch.ones_like(t_min), t_min), torch.where(none, -torch.ones_like(agent), agent)


def drivable_area_compliance(areas: torch.Tensor) -> torch.Tensor:
    return (~areas[..., EgoAreaIndex.NON_DRIVABLE_AREA].any(-1)).to(torch.float64)


def driving_direction_compliance(coords: torch.Tensor, areas: torch.Tensor, config: PDMScorerConfig, interval: float) -> torch.Tensor:
    c = coords[:, :, BBCoordsIndex.CENTER]
    step = torch.zeros(c.shape[:2], dtype=c.dtype, device=c.device)
    d = c[:, 1:] - c[:, :-1]
    step[:, 1:] = torch.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
    step = torch.where(areas[..., EgoAreaIndex.ONCOMING_TRAFFIC], step, torch.zeros_like(step))
    horizon = int(config.driving_direction_horizon / interval)
    t = step.shape[1]
    sums = torch.stack([step[:, max(0, i - horizon) : i + 1].sum(-1) for i in range(t)], dim=-1)
    m = sums.amax(-1)
    one, half, zero = torch.ones_like(m), torch.full_like(m, 0.5), torch.zeros_like(m)
    return torch.where(m < config.driving_direction_compliance_threshold, one,
                       torch.where(m < config.driving_direction_violation_threshold, half, zero))


def ego_progress_raw(coords: torch.Tensor, centerline: torch.Tensor) -> torch.Tensor:
    """Progress [m] of the ego centre along the centreline from t = 0 to the last step, clipped at 0."""
    c = coords[:, [0, -1], BBCoordsIndex.CENTER]  # (K, 2, 2)
    s = project_on_linestring(c, centerline)
    return torch.clamp(s[:, 1] - s[:, 0], min=0.0)


def time_to_collision(coords, states, areas, in_intersection, scene: SceneTensors, config: PDMScorerConfig,
                      interval: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """TTC in {0, 1} per proposal, the first violating step and that object's index (-1 if none)."""
    k, t = coords.shape[:2]
    speed = torch.hypot(states[..., StateIndex.VELOCITY_X], states[..., StateIndex.VELOCITY_Y])  # (K, T)
    dxy = torch.stack([torch.cos(states[..., StateIndex.HEADING]) * speed, torch.sin(states[..., StateIndex.HEADING]) * speed], -1)
    ego = coords[:, :, :4]
    rear = states[..., :3]
    fault_area = (areas[..., EgoAreaIndex.MULTIPLE_LANES] | areas[..., EgoAreaIndex.NON_DRIVABLE_AREA] | in_intersection)
    n_off = len(TTC_OFFSETS)
    offs = torch.as_tensor(TTC_OFFSETS, device=coords.device)
    dts = torch.as_tensor([float(o) * interval for o in TTC_OFFSETS], dtype=coords.dtype, device=coords.device)
    # all (t, offset) pairs in one batch, time-major as navsim loops: index t * 4 + offset
    proj = ego[:, :, None] + dxy[:, :, None, None, :] * dts[None, None, :, None, None]  # (K, T, 4, 4, 2)
    frames = (torch.arange(t, device=coords.device)[:, None] + offs[None]).reshape(-1)  # (T*4,)
    obj = scene.obs_corners[frames]  # (T*4, A, 4, 2)
    valid = scene.obs_valid[frames] & ~scene.obs_red_light[None]
    hits = boxes_hit_objects(proj.reshape(k, t * n_off, 4, 2), obj, valid)  # (K, T*4, A)
    moving = (speed >= config.stopped_speed_threshold).repeat_interleave(n_off, dim=1)  # (K, T*4)
    hits = hits & moving[..., None]
    has, first = _first_true(hits, dim=1)  # (K, A)
    step = torch.div(first, n_off, rounding_mode="floor")
    off_idx = torch.as_tensor(TTC_OFFSETS, device=coords.device)[first % n_off]
    aa = torch.arange(hits.shape[-1], device=coords.device)[None].expand_as(first)
    kk = torch.arange(k, device=coords.device)[:, None].expand_as(first)
    centroid = scene.centroids()[step + off_idx, aa]  # (K, A, 2) object at t + offset
    r = rear[kk, step]  # (K, A, 3) ego rear axle at t
    viol = is_agent_ahead(r, centroid) | (fault_area[kk, step] & ~is_agent_behind(r, centroid))
    counted = has & viol
    ttc = (~counted.any(-1)).to(coords.dtype)
    t_first, agent = _first_event(counted, step)
    return ttc, t_first, agent
