"""Build a scene's metric cache (navsim ``MetricCacheProcessor.compute_metric_cache``) as a :class:`ScoringScene`.

Inputs are plain: the ego state, the annotated objects of the current and 10 future frames (global box centres),
the road graph, the route roadblock ids and the traffic lights. Output: the scene for the scorer plus its
interchange block (which is what ``prodrive cache-metrics`` stores).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from prodrive.scoring.config import PACIFICA, PDMScorerConfig
from prodrive.scoring.gc_pause import cyclic_gc_paused
from prodrive.scoring.interpolate import resample_states
from prodrive.scoring.observation import TrackedBox, forecast_objects, interpolate_gt
from prodrive.scoring.pdm_closed import (
    PROPOSALS_PER_SCENE,
    DiscretePath,
    ForecastWorld,
    Unroll,
    UnrollScene,
    extend_best,
    footprint,
    red_light_polygons,
    select_proposals,
    unroll_proposals,
)
from prodrive.scoring.road_graph import RoadGraph
from prodrive.scoring.route import (
    centerline_points,
    correct_route,
    drivable_area,
    route_lane_dict,
    starting_lane,
    tokens_intersecting,
)
from prodrive.scoring.scene import ScoringScene
from prodrive.scoring.simulate import simulate


@dataclass(frozen=True)
class EgoInput:
    """The ego at the current frame: rear-axle pose (global), ego-frame velocity / acceleration, time [us]."""

    x: float
    y: float
    heading: float
    vx: float
    vy: float
    ax: float
    ay: float
    time_us: int

    @property
    def state_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.heading, self.vx, self.vy, self.ax, self.ay, 0.0, 0.0, 0.0, 0.0])

    @property
    def center(self) -> np.ndarray:
        d = PACIFICA.rear_axle_to_center
        return np.array([self.x + d * np.cos(self.heading), self.y + d * np.sin(self.heading)])


def _forecast_scene(world: ForecastWorld, polygons, route_ids, centerline_xy, ego: EgoInput) -> ScoringScene:
    """The forecast world as a scoring scene (red lights and objects touching the ego are on the ignore list).

    Frame t holds map t // 2 of the forecast (as navsim's PDM observation); every kept object is in every frame.
    """
    keep = [t for t in world.tokens if t in world.objects and t not in world.collided]
    cols = [world.index[t] for t in keep]
    corners = world.object_corners[np.arange(51) // 2][:, cols]  # (51, A, 4, 2)
    objs = [world.objects[t] for t in keep]
    return ScoringScene.from_arrays(
        ego_state=ego.state_array,
        time_us=ego.time_us,
        pdm_closed_reference=np.zeros((41, 3)),
        centerline=centerline_xy,
        polygons=polygons,
        route_lane_ids=route_ids,
        obs_tokens=keep,
        obs_corners=corners,
        obs_valid=np.ones((51, len(keep)), dtype=bool),
        obs_is_agent=np.array([o.is_agent for o in objs], dtype=bool),
        obs_speed=np.array([float(np.hypot(o.speed, 0.0)) if o.is_agent else 0.0 for o in objs]),
        obs_static_type=np.array([not o.is_agent for o in objs], dtype=bool),  # "vehicle" or "generic_object"
    )


def metric_cache_block(
    ego: EgoInput,
    frames: list[list[TrackedBox]],
    graph: RoadGraph,
    route_roadblock_ids: list[str],
    traffic_lights: list[tuple[str, bool]],
    config: PDMScorerConfig = PDMScorerConfig(),
) -> dict:
    """Run route correction, PDM-Closed and the GT interpolation for one scene: its interchange block
    (docs/scoring.md), what ``prodrive cache-metrics`` writes.

    Args:
        frames: objects of the current frame and the 10 future frames (11 lists), global.
        traffic_lights: (lane connector id, is_red) of the current frame.
    """
    return metric_cache_blocks([(ego, frames, graph, route_roadblock_ids, traffic_lights)], config)[0]


def metric_cache_blocks(scenes: list[tuple], config: PDMScorerConfig = PDMScorerConfig()) -> list[dict]:
    """:func:`metric_cache_block` of several scenes (each an ``(ego, frames, graph, route ids, traffic lights)``
    tuple), their PDM-Closed proposals simulated and scored in one batch.

    Every block is bit for bit the block of its scene alone: the batch only shares the calls (the tracker and the
    scorer are elementwise per proposal and per scene; the tracker's one position-dependent operation, atan2, is
    computed per scene, :func:`~prodrive.scoring.geometry.atan2_rows`). An error in any scene raises (callers that
    must attribute it run the scenes one by one).
    """
    return [block for block, _ in _metric_caches(scenes, config)]


def build_metric_cache(*inputs, config: PDMScorerConfig = PDMScorerConfig()) -> tuple[ScoringScene, dict]:
    """(scene for the scorer, interchange block) of one scene; ``inputs`` as :func:`metric_cache_block`'s."""
    return build_metric_caches([inputs], config)[0]


def build_metric_caches(
    scenes: list[tuple], config: PDMScorerConfig = PDMScorerConfig()
) -> list[tuple[ScoringScene, dict]]:
    """:func:`build_metric_cache` of several scenes in one batch (as :func:`metric_cache_blocks`; the same results)."""
    return [(ScoringScene.build(**args), block) for block, args in _metric_caches(scenes, config)]


@dataclass
class _Planned:
    """One scene after route correction, its centreline and forecast world built (what the unroll needs)."""

    ego: EgoInput
    frames: list[list[TrackedBox]]
    route_ids: list[str]
    lanes: dict
    polygons: list
    lane_id: str
    unroll: UnrollScene  # rear-axle pose, speed, centreline, speed limit, forecast world


def _plan(ego, frames, graph, route_roadblock_ids, traffic_lights) -> _Planned:
    if len(frames) != 11:
        raise ValueError(f"metric caching needs the current and 10 future frames, got {len(frames)}")
    rear = np.array([ego.x, ego.y, ego.heading])
    route_ids = correct_route(rear, graph, [str(r) for r in route_roadblock_ids])
    lanes = route_lane_dict(graph, route_ids)
    if not lanes:
        raise ValueError("the route has no lanes (route roadblock ids not on the map?)")
    drivable = drivable_area(graph, ego.center, 100.0)
    polygons = [
        (tok, typ, [np.asarray(p.exterior.coords)[:-1]] + [np.asarray(h.coords)[:-1] for h in p.interiors])
        for tok, typ, p in drivable
    ]
    ego_poly = footprint(rear)
    lane = starting_lane(rear, ego.center, ego_poly, lanes, tokens_intersecting(drivable, rear))
    centerline = DiscretePath(centerline_points(lane, graph, route_ids, lanes))
    objects_t0 = forecast_objects(frames[0], ego.center)
    world = ForecastWorld.build(objects_t0, red_light_polygons(traffic_lights, lanes), ego_poly)
    unroll = UnrollScene(rear, ego.vx, centerline, lane.speed_limit, world)
    return _Planned(ego, frames, route_ids, lanes, polygons, lane.id, unroll)


def _select(planned: list[_Planned], unroll: Unroll, config: PDMScorerConfig) -> list[int]:
    """Each scene's best proposal: all scenes' proposals tracked in one simulation and scored in one call."""
    from prodrive.scoring.scene import SceneBatch

    n = PROPOSALS_PER_SCENE
    ref = torch.as_tensor(unroll.state[:, :41, :3], dtype=torch.float64)  # (S * 15, 41, 3)
    init = torch.as_tensor(np.repeat(np.stack([p.ego.state_array for p in planned]), n, axis=0), dtype=torch.float64)
    sim = simulate(ref, init, config.mode, PACIFICA, config.lstsq_solver, row_group=n)  # (S * 15, 41, 11)
    fscenes = [
        _forecast_scene(p.unroll.world, p.polygons, list(p.lanes), p.unroll.centerline.states[:, :2], p.ego)
        for p in planned
    ]
    best, _ = select_proposals(sim.view(len(planned), n, *sim.shape[1:]), SceneBatch.collate(fscenes), config)
    return best.tolist()


def _finish(p: _Planned, best: int, traj: np.ndarray) -> tuple[dict, dict]:
    """(interchange block, :meth:`ScoringScene.build` arguments) of a planned scene, its chosen proposal and that
    proposal's (51, 11) unrolled states (path poses, velocities 0)."""
    ego = p.ego
    knots = ego.time_us + 100_000 * np.arange(51, dtype=np.int64)
    pdm_ref = resample_states(torch.as_tensor(traj[:, :3], dtype=torch.float64), knots, ego.time_us).numpy()
    pdm_states = np.zeros((41, 11))
    pdm_states[:, :3] = pdm_ref
    observation = interpolate_gt(p.frames)
    block = {
        "time_us": int(ego.time_us),
        "ego_state_array": ego.state_array.tolist(),
        "pdm_closed_states_10hz": pdm_states.tolist(),
        "centerline": p.unroll.centerline.states.tolist(),
        "route_lane_ids": list(p.lanes),
        "drivable_area_map": [
            {"token": tok, "type": typ, "polygon": rings[0].tolist()} for tok, typ, rings in p.polygons
        ],
        "observation_10hz": observation,
        "pdm_closed": {"proposal": int(best), "route_roadblock_ids": p.route_ids, "starting_lane": p.lane_id},
    }
    scene_args = dict(
        ego_state=ego.state_array,
        time_us=ego.time_us,
        pdm_closed_reference=pdm_ref,
        centerline=p.unroll.centerline.states[:, :2],
        polygons=p.polygons,
        route_lane_ids=list(p.lanes),
        observation=observation,
    )
    return block, scene_args


def _metric_caches(scenes: list[tuple], config: PDMScorerConfig) -> list[tuple[dict, dict]]:
    """(interchange block, :meth:`ScoringScene.build` arguments) of each scene."""
    if not scenes:
        return []
    with cyclic_gc_paused():
        planned = [_plan(*inputs) for inputs in scenes]
        unroll = unroll_proposals([p.unroll for p in planned])
        best = _select(planned, unroll, config)
        return [_finish(p, b, traj) for p, b, traj in zip(planned, best, extend_best(unroll, best))]


def golden_scene_inputs(
    data: dict,
) -> tuple[EgoInput, list[list[TrackedBox]], RoadGraph, list[str], list[tuple[str, bool]]]:
    """The inputs of :func:`build_metric_cache` from a golden ``scenes/<name>.json``."""
    e = data["ego"]
    ego = EgoInput(e["x"], e["y"], e["heading"], e["vx"], e["vy"], e["ax"], e["ay"], int(e.get("time_us", 0)))
    frames: list[list[TrackedBox]] = [[] for _ in range(11)]
    for a in data["agents"]:
        for f, st in enumerate(a["states"][:11]):
            if st is None:
                continue
            frames[f].append(
                TrackedBox(
                    str(a["token"]),
                    str(a["type"]),
                    st[0],
                    st[1],
                    st[2],
                    a["length"],
                    a["width"],
                    a["height"],
                    st[3],
                    st[4],
                )
            )
    lights = [(str(t["lane_connector_id"]), bool(t["red"])) for t in data.get("traffic_lights", [])]
    return ego, frames, RoadGraph.from_golden_map(data["map"]), [str(r) for r in data["route_roadblock_ids"]], lights
