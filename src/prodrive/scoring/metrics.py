"""The PDM sub-metrics (…/pdm_planner/scoring/pdm_scorer.py@v1.1), vectorised over scenes, proposals and objects.

Every metric takes B scenes' N simulated proposals at once (states (B, N, 41, 11), the scenes as a padded
:class:`~prodrive.scoring.scene.SceneBatch`; padding objects are never valid and padding polygons have no type,
so they match nothing). NC and TTC keep navsim's per-proposal, permanent ignore lists; because a token enters a
list at its first not-at-fault (resp. non-violating) contact, the first contact of each (proposal, token) pair
decides its whole effect: contacts are found as a sparse list, the first one per (scene, proposal, object) is a
scatter-min, and only touching triples are classified, without a Python loop over scenes, proposals, objects or time.
Only the point-in-polygon test runs per scene (each scene has its own polygon index).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from prodrive.scoring.config import BBCoordsIndex, EgoAreaIndex, MapType, PDMScorerConfig, StateIndex
from prodrive.scoring.geometry import (
    convex_intersects,
    corner_box,
    first_contacts,
    heading_cos_sin_of,
    is_agent_ahead,
    is_agent_behind,
    project_on_linestring,
)
from prodrive.scoring.polygon_index import GridBatch
from prodrive.scoring.scene import SceneBatch
from prodrive.scoring.sparse import nonzero

TTC_OFFSETS = (0, 3, 6, 9)  # [steps of 0.1 s], hard-coded in navsim
EGO_STOPPED_SPEED = 5e-2  # [m/s] collision classification (<=)
DRIVABLE_TYPES = (MapType.ROADBLOCK, MapType.INTERSECTION, MapType.DRIVABLE_AREA, MapType.CARPARK_AREA)
LANE_TYPES = (MapType.LANE, MapType.LANE_CONNECTOR)


def _isin(types: torch.Tensor, wanted: tuple) -> torch.Tensor:
    out = torch.zeros_like(types, dtype=torch.bool)
    for w in wanted:
        out |= types == int(w)
    return out


def ego_areas(coords: torch.Tensor, states: torch.Tensor, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-step ego-area flags and whether the rear axle lies in an intersection.

    Args:
        coords: (B, N, T, 5, 2) ego corners + centre. states: (B, N, T, 11).

    Returns:
        areas (B, N, T, 3) bool (``EgoAreaIndex``), rear_axle_in_intersection (B, N, T) bool.
    """
    b, n, t = coords.shape[:3]
    dev = coords.device
    s_all = n * t  # ego states of a scene
    pts = torch.cat([coords, states[..., None, : StateIndex.HEADING]], dim=-2).reshape(
        b, s_all * 6, 2
    )  # (B, S * 6, 2): per state its corners, centre, rear axle
    types = batch.map_types  # (B, M), -1 = padding
    lanes, drivable = _isin(types, LANE_TYPES), _isin(types, DRIVABLE_TYPES)
    is_inter, on_route = types == int(MapType.INTERSECTION), batch.map_on_route
    m = types.shape[1]
    corner_drivable = torch.zeros((b, s_all, 4), dtype=torch.bool, device=dev)
    center_route = torch.zeros((b, s_all), dtype=torch.bool, device=dev)
    rear_inter = torch.zeros((b, s_all), dtype=torch.bool, device=dev)
    lane_hits = []  # (batch state, corner, lane) of every scene
    on_grid = [i for i, idx in enumerate(batch.polygon_indices) if idx.uses_grid(6 * s_all)]
    if on_grid:
        # the scenes whose cell grids answer: one pass over all of them through the per-quadrant tables ("some
        # drivable area holds the corner", "some on-route lane the centre", "some intersection the rear axle", the
        # lanes holding each corner), one exact test for all of them
        grids = _grid_batch(batch, on_grid, torch.stack([drivable, lanes, on_route, is_inter], 1))
        rows = torch.arange(6 * s_all, device=dev).view(s_all, 6)
        corners = rows[:, :4].reshape(-1)  # (4 S,) state-major
        sel = torch.tensor(on_grid, device=dev)
        drv, (gs, corner_row, lane), route, inter = grids.answer(
            pts.index_select(0, sel), [corners, corners, rows[:, 4], rows[:, 5]]
        )
        corner_drivable[sel] = drv.view(-1, s_all, 4)
        center_route[sel], rear_inter[sel] = route, inter
        lane_hits.append((sel[gs] * s_all + torch.div(corner_row, 4, rounding_mode="floor"), corner_row % 4, lane))
    for i, idx in enumerate(batch.polygon_indices):
        if i in on_grid:
            continue
        # few queries so far: one slab pass as a sparse list of (point, polygon) hits, corners against lanes and
        # drivable areas, the centre against on-route lanes, the rear axle against intersections
        groups = torch.stack([lanes[i] | drivable[i]] * 4 + [on_route[i], is_inter[i]])  # (6, M)
        qi, pi = idx.contains_pairs(pts[i], group_mask=groups[:, : idx.num_polygons], use_grid=False)
        si, slot = torch.div(qi, 6, rounding_mode="floor"), qi % 6
        corner = slot < 4
        hit = corner & drivable[i, pi]
        corner_drivable[i, si[hit], slot[hit]] = True
        center_route[i, si[slot == 4]] = True  # group masks: slot 4 only meets on-route lanes, slot 5 intersections
        rear_inter[i, si[slot == 5]] = True
        lane_hit = corner & lanes[i, pi]
        lane_hits.append((i * s_all + si[lane_hit], slot[lane_hit], pi[lane_hit]))
    state, corner, lane = (torch.cat(c) for c in zip(*lane_hits))
    multiple = _multiple_lanes(state, corner, lane, b * s_all, m).view(b, s_all)
    areas = torch.stack([multiple, ~corner_drivable.all(-1), ~center_route], dim=-1).reshape(b, n, t, 3)
    return areas, rear_inter.reshape(b, n, t)


def _grid_batch(batch: SceneBatch, scenes: list[int], masks: torch.Tensor) -> GridBatch:
    """The :class:`GridBatch` of ``scenes`` of the batch for the (B, 4, M) ego-area polygon sets, kept on the batch
    (its masks are the batch's own)."""
    cache = batch.__dict__.setdefault("_grid_batches", {})
    key = tuple(scenes)
    if key not in cache:
        centres = [tuple(batch.ego_state[i, :2].tolist()) for i in scenes]  # grid windows: the ego start
        cache[key] = GridBatch(
            [batch.polygon_indices[i] for i in scenes], centres, masks[scenes], (True, False, True, True)
        )
    return cache[key]


def _multiple_lanes(state: torch.Tensor, corner: torch.Tensor, lane: torch.Tensor, num_states: int, m: int):
    """navsim's "ego in multiple lanes" flag from the sparse (state, corner, lane) containment hits, (H,) each (a
    hit is listed once): corners in more than one lane and no lane holding all four. -> (num_states,) bool.

    The lanes' corner sets are bit masks (bit c: corner c), summed per (state, lane) key (distinct bits: an OR);
    each key is counted once, at its hit of the lowest set bit, so no dense (states, lanes) reduction is needed.
    """
    key = state * m + lane  # (H,)
    bit = (1 << corner).to(torch.uint8)
    bits = torch.zeros(num_states * m, dtype=torch.uint8, device=key.device).scatter_add_(0, key, bit)[key]  # (H,)
    once = (bits & -bits) == bit  # uint8 two's complement: bits & -bits is the lowest set bit
    some_corner = torch.bincount(state[once], minlength=num_states)  # lanes holding at least one corner
    all_corners = torch.zeros(num_states, dtype=torch.bool, device=key.device)
    all_corners[state[once & (bits == 15)]] = True  # a lane holds the whole footprint
    return (some_corner > 1) & ~all_corners


def _object_validity(batch: SceneBatch) -> torch.Tensor:
    """(B, 51, A) objects present in a frame; red-light stop lines never count as collisions or TTC violations."""
    return batch.obs_valid & ~batch.obs_red_light[:, None]


def no_at_fault_collisions(coords, states, areas, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """NC in {0, 0.5, 1} per proposal, the first at-fault step and that object's index (-1 if none).

    Args:
        coords: (B, N, T, 5, 2). states: (B, N, T, 11). areas: (B, N, T, 3).

    Returns:
        nc (B, N), step (B, N), object (B, N).
    """
    b, n, t = coords.shape[:3]
    obj = batch.obs_corners  # (B, 51, A, 4, 2)
    # (B, N, A) the first contact decides (ignore lists are permanent)
    has, first = first_contacts(
        coords[..., :4, :], obj, _object_validity(batch), obj_box=(batch.obs_box_min, batch.obs_box_max)
    )
    # classify only the (scene, proposal, object) triples that touch: (P,) each
    bi, ni, ai = nonzero(has)
    fi = first[bi, ni, ai]
    st = states[bi, ni, fi]  # (P, 11) ego state at the first contact
    ego_stopped = torch.hypot(st[:, StateIndex.VELOCITY_X], st[:, StateIndex.VELOCITY_Y]) <= EGO_STOPPED_SPEED
    behind = is_agent_behind(st[:, :3], batch.obs_centroids[bi, fi, ai])
    cf = coords[bi, ni, fi]  # (P, 5, 2)
    front_edge = torch.stack([cf[:, BBCoordsIndex.FRONT_LEFT], cf[:, BBCoordsIndex.FRONT_RIGHT]], -2)  # (P, 2, 2)
    front = convex_intersects(front_edge, obj[bi, fi, ai])
    track_stopped = batch.obs_stopped[bi, ai]
    ar = areas[bi, ni, fi]  # (P, 3)
    lateral_fault = ar[:, EgoAreaIndex.MULTIPLE_LANES] | ar[:, EgoAreaIndex.NON_DRIVABLE_AREA]
    active = ~ego_stopped & ~track_stopped & ~behind
    at_fault = ~ego_stopped & (track_stopped | (active & front) | (active & ~front & lateral_fault))
    counted = torch.zeros_like(has)
    counted[bi, ni, ai] = at_fault
    score = torch.where(counted, batch.obs_collision_score[:, None], torch.ones_like(counted, dtype=coords.dtype))
    nc = score.amin(-1)
    t_first, agent = _first_event(counted, first)
    return nc, t_first, agent


def _first_event(counted: torch.Tensor, step: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Earliest step over counted tokens (last dim) and that token's index; -1 where no token counts."""
    big = torch.full_like(step, 2**30)
    t = torch.where(counted, step, big)
    t_min, agent = t.min(-1)
    none = t_min >= 2**30
    return torch.where(none, -torch.ones_like(t_min), t_min), torch.where(none, -torch.ones_like(agent), agent)


def drivable_area_compliance(areas: torch.Tensor) -> torch.Tensor:
    """(..., T, 3) ego areas -> (...,) 1 if no step has a corner set outside the drivable area."""
    return (~areas[..., EgoAreaIndex.NON_DRIVABLE_AREA].any(-1)).to(torch.float64)


def driving_direction_compliance(
    coords: torch.Tensor, areas: torch.Tensor, config: PDMScorerConfig, interval: float
) -> torch.Tensor:
    """(..., T, 5, 2) coords, (..., T, 3) areas -> (...,) DDC in {0, 0.5, 1}.

    The largest centre distance driven against traffic within any window of ``driving_direction_horizon``.
    """
    c = coords[..., BBCoordsIndex.CENTER, :]  # (..., T, 2)
    step = torch.zeros(c.shape[:-1], dtype=c.dtype, device=c.device)
    d = c[..., 1:, :] - c[..., :-1, :]
    step[..., 1:] = torch.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
    step = torch.where(areas[..., EgoAreaIndex.ONCOMING_TRAFFIC], step, torch.zeros_like(step))
    horizon = int(config.driving_direction_horizon / interval)
    sums = F.pad(step, (horizon, 0)).unfold(-1, horizon + 1, 1).sum(-1)  # (..., T) sum of steps max(0, i - h) .. i
    m = sums.amax(-1)
    one, half, zero = torch.ones_like(m), torch.full_like(m, 0.5), torch.zeros_like(m)
    return torch.where(
        m < config.driving_direction_compliance_threshold,
        one,
        torch.where(m < config.driving_direction_violation_threshold, half, zero),
    )


def ego_progress_raw(coords: torch.Tensor, centerline: torch.Tensor) -> torch.Tensor:
    """Progress [m] of the ego centre along the centreline from t = 0 to the last step, clipped at 0.

    Args:
        coords: (B, N, T, 5, 2); the proposals of a scene share their initial state (as :func:`simulate` makes them).
        centerline: (B, L, 2) (padded by repeating the last vertex).
    """
    b, n = coords.shape[:2]
    # every proposal starts from the same initial state, so the start is projected once per scene
    c = torch.cat(
        [coords[:, :1, 0, BBCoordsIndex.CENTER], coords[:, :, -1, BBCoordsIndex.CENTER]], dim=1
    )  # (B, 1 + N, 2)
    s = project_on_linestring(c, centerline)  # (B, 1 + N)
    return torch.clamp(s[:, 1:] - s[:, :1], min=0.0)


def time_to_collision(
    coords,
    states,
    areas,
    in_intersection,
    batch: SceneBatch,
    config: PDMScorerConfig,
    interval: float,
    heading_cos_sin: tuple | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """TTC in {0, 1} per proposal, the first violating step and that object's index (-1 if none); (B, N) each.

    ``heading_cos_sin``: :func:`~prodrive.scoring.geometry.heading_cos_sin_of` of ``states`` if the caller has it.
    """
    b, n, t = coords.shape[:3]
    speed = torch.hypot(states[..., StateIndex.VELOCITY_X], states[..., StateIndex.VELOCITY_Y])  # (B, N, T)
    cos_h, sin_h = heading_cos_sin_of(states) if heading_cos_sin is None else heading_cos_sin
    dxy = torch.stack([cos_h * speed, sin_h * speed], -1)
    ego = coords[..., :4, :]
    rear = states[..., :3]
    fault_area = areas[..., EgoAreaIndex.MULTIPLE_LANES] | areas[..., EgoAreaIndex.NON_DRIVABLE_AREA] | in_intersection
    n_off = len(TTC_OFFSETS)
    offs = torch.as_tensor(TTC_OFFSETS, device=coords.device)
    dts = torch.as_tensor([float(o) * interval for o in TTC_OFFSETS], dtype=coords.dtype, device=coords.device)
    # all (t, offset) pairs in one batch, time-major as navsim loops: index t * 4 + offset; the projected boxes
    # ego + dxy * dt are built only for the candidate pairs, (P, 4, 2)
    ego_flat, dxy_flat = ego.reshape(-1, 4, 2), dxy.reshape(-1, 2)  # (B * N * T, ...) rows of (scene, proposal, step)

    def projected(bi: torch.Tensor, ki: torch.Tensor, ti: torch.Tensor) -> torch.Tensor:
        row = (bi * n + ki) * t + torch.div(ti, n_off, rounding_mode="floor")
        return (
            ego_flat.index_select(0, row) + dxy_flat.index_select(0, row)[:, None, :] * dts[ti % n_off][:, None, None]
        )

    frames = (torch.arange(t, device=coords.device)[:, None] + offs[None]).reshape(-1)  # (T*4,)
    # bounds of the projected boxes = the ego bounds shifted (rounding is monotone, so this is exact), (B, N, T, 4, 2)
    emin, emax = corner_box(ego)  # (B, N, T, 2)
    pmin, pmax = (torch.stack([e + dxy * dt for dt in dts.tolist()], -2) for e in (emin, emax))
    # only steps where the ego moves can violate; (B, N, A) first contact at step index t * 4 + offset
    moving = (speed >= config.stopped_speed_threshold)[..., None].expand(b, n, t, n_off).reshape(b, n, t * n_off)
    has, first = first_contacts(
        projected,
        batch.obs_corners,
        _object_validity(batch),
        frames,
        ego_box=(pmin.reshape(b, n, t * n_off, 2), pmax.reshape(b, n, t * n_off, 2)),
        obj_box=(batch.obs_box_min, batch.obs_box_max),
        step_mask=moving,
    )
    step = torch.div(first, n_off, rounding_mode="floor")  # (B, N, A)
    bi, ni, ai = nonzero(has)  # triples with a contact while moving: (P,) each
    fi, si = first[bi, ni, ai], step[bi, ni, ai]
    centroid = batch.obs_centroids[bi, si + offs[fi % n_off], ai]  # (P, 2) object at t + offset
    r = rear[bi, ni, si]  # (P, 3) ego rear axle at t
    viol = is_agent_ahead(r, centroid) | (fault_area[bi, ni, si] & ~is_agent_behind(r, centroid))
    counted = torch.zeros_like(has)
    counted[bi, ni, ai] = viol
    ttc = (~counted.any(-1)).to(coords.dtype)
    t_first, agent = _first_event(counted, step)
    return ttc, t_first, agent
