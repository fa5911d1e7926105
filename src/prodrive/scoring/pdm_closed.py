"""PDM-Closed, the rule-based reference planner navsim caches per scene (…/pdm_planner/*@v1.1).

Three paths (the route centreline and copies at -1 / +1 m) times five IDM policies give 15 proposals, unrolled
against a constant-velocity forecast of the t = 0 objects and red lights on the route, re-simulated with the
LQR tracker + bicycle, scored by the PDM scorer (EP normalised over all 15) and the best one extended to 5 s.
The arithmetic and the quirks (leading-agent vector shared by a path's proposals, the zero leading state at the
first step) follow navsim's ``PDMGenerator`` and ``BatchIDMPolicy``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops
import torch
from shapely.geometry import LineString, Point, Polygon

from prodrive.scoring.config import PACIFICA, PDMScorerConfig
from prodrive.scoring.observation import ForecastObject, box_corners_array
from prodrive.scoring.road_graph import GraphLane

SPEED_LIMIT_FRACTIONS = (0.2, 0.4, 0.6, 0.8, 1.0)
FALLBACK_TARGET_VELOCITY = 15.0  # [m/s]
MIN_GAP, HEADWAY, ACCEL_MAX, DECEL_MAX = 1.0, 1.5, 1.5, 3.0
_IDM_BRAKE = 2 * np.sqrt(ACCEL_MAX * DECEL_MAX)  # the IDM's 2 sqrt(a b)
LATERAL_OFFSETS = (-1.0, 1.0)  # [m]
TRAJECTORY_POSES, PROPOSAL_POSES, INTERVAL = 50, 40, 0.1
RED_LIGHT = "red_light"


class DiscretePath:
    """navsim ``PDMPath``: unwrapped-heading states, cumulative progress, shapely linestring."""

    def __init__(self, states: np.ndarray):
        self.raw = np.asarray(states, dtype=np.float64)  # (N, 3) with the original headings
        self.states = self.raw.copy()
        self.states[:, 2] = np.unwrap(self.states[:, 2], axis=0)
        d = np.diff(self.raw[:, :2], axis=0)
        self.progress = np.cumsum(np.append(0.0, np.linalg.norm(d.T, axis=0)), dtype=np.float64)
        self.linestring = LineString(self.states[:, :2])

    @property
    def length(self) -> float:
        return float(self.progress[-1])

    def project(self, point) -> float:
        return float(self.linestring.project(point))

    def interpolate(self, distances) -> np.ndarray:
        # np.clip's bits (min of max), without its per-call dispatch (this runs every step of every proposal)
        d = np.minimum(np.maximum(np.asarray(distances, dtype=np.float64), 1e-5), self.length)
        x = self.progress
        idx = np.minimum(np.maximum(np.searchsorted(x, d, side="left"), 1), len(x) - 1)
        return _lerp_poses(self.states[idx - 1], self.states[idx], x[idx - 1], x[idx], d)

    def substring(self, start: float, end: float) -> LineString:
        start, end = np.clip(start, 0.0, self.length), np.clip(end, 0.0, self.length)
        inside = (start <= self.progress) & (self.progress <= end)
        coords = self.states[inside, :2]
        if len(coords) > 1:
            return LineString(coords)
        return shapely.ops.substring(self.linestring, start, end)

    def parallel(self, offset: float) -> "DiscretePath":
        theta = self.raw[:, 2] + np.pi / 2
        return DiscretePath(
            np.stack(
                [self.raw[:, 0] + np.cos(theta) * offset, self.raw[:, 1] + np.sin(theta) * offset, self.raw[:, 2]], 1
            )
        )


def _lerp_poses(s_lo: np.ndarray, s_hi: np.ndarray, x_lo: np.ndarray, x_hi: np.ndarray, d: np.ndarray) -> np.ndarray:
    """navsim ``PDMPath.interpolate``'s linear interpolation between bracketing states (..., 3) at progress d (...),
    heading wrapped, NaN (a zero-length segment) set to 0."""
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (s_hi - s_lo) / (x_hi - x_lo)[..., None]
        out = slope * (d - x_lo)[..., None] + s_lo
    out[..., 2] = np.arctan2(np.sin(out[..., 2]), np.cos(out[..., 2]))
    out[np.isnan(out)] = 0.0
    return out


class PathStack:
    """Paths (the centrelines of several scenes and their parallels) stacked, so one call interpolates a distance
    along each proposal's own path; every element gets the bits of :meth:`DiscretePath.interpolate`.

    Shorter paths are padded to the longest: their last state repeated, progress +inf, so that no distance within a
    path (distances are clipped to its length) selects a padded vertex."""

    def __init__(self, paths: list[DiscretePath]):
        n = max(len(p.progress) for p in paths)
        self.states = np.stack(
            [np.concatenate([p.states, np.repeat(p.states[-1:], n - len(p.states), 0)]) for p in paths]
        )
        self.progress = np.stack([np.concatenate([p.progress, np.full(n - len(p.progress), np.inf)]) for p in paths])
        self.length = np.array([p.length for p in paths])  # (R,) [m]

    def interpolate(self, rows: np.ndarray, distances: np.ndarray) -> np.ndarray:
        """(P,) path index and distance [m] per proposal -> (P, 3) poses."""
        d = np.minimum(np.maximum(np.asarray(distances, dtype=np.float64), 1e-5), self.length[rows])
        x = self.progress[rows]  # (P, N), non-decreasing
        # searchsorted(side="left") per row: the count of progress values below d (at most the path's vertices - 1,
        # as d <= its length, so the clamp of the path's own last vertex never binds and padding is never reached)
        idx = np.minimum(np.maximum((x < d[:, None]).sum(1), 1), x.shape[1] - 1)
        lo = idx - 1
        return _lerp_poses(
            self.states[rows, lo], self.states[rows, idx], x[np.arange(len(d)), lo], x[np.arange(len(d)), idx], d
        )


def footprint(rear: np.ndarray) -> Polygon:
    """nuPlan ``CarFootprint.build_from_rear_axle(...).oriented_box.geometry`` of the Pacifica."""
    return footprints(np.asarray(rear, dtype=np.float64)[None])[0]


def footprints(rear: np.ndarray) -> np.ndarray:
    """:func:`footprint` of (N, 3) rear-axle poses at once: (N,) polygons, the same arithmetic element by element."""
    d = PACIFICA.rear_axle_to_center
    cx, cy = rear[:, 0] + d * np.cos(rear[:, 2]), rear[:, 1] + d * np.sin(rear[:, 2])
    return shapely.polygons(box_corners_array(cx, cy, rear[:, 2], PACIFICA.length, PACIFICA.width))


@dataclass
class ForecastWorld:
    """26 occupancy maps (t = 0, 0.2, ..., 5.0 s) of the forecast; 10 Hz index i uses map i // 2.

    ``object_corners`` (26, A, 4, 2) holds the objects' corners per map (the exact coordinates of their polygons).
    """

    tokens: list[str]
    polygons: list[list[Polygon]]  # [map][object, then red lights]
    trees: list[shapely.STRtree]
    objects: dict[str, ForecastObject]
    collided: frozenset[str]  # objects (and red lights the ego is inside of) touching the ego at t = 0
    object_corners: np.ndarray
    index: dict[str, int]

    @classmethod
    def build(
        cls, objects: list[ForecastObject], red_lights: list[tuple[str, Polygon]], ego_polygon: Polygon
    ) -> "ForecastWorld":
        tokens = [o.token for o in objects] + [t for t, _ in red_lights]
        samples = np.arange(0, TRAJECTORY_POSES + 2, 2)
        corners = np.zeros((len(samples), len(objects), 4, 2))
        if objects:
            c0 = np.stack([o.corners for o in objects])  # (A, 4, 2)
            dxy = np.stack([o.dxy for o in objects])  # (A, 2)
            for k, sample in enumerate(samples):
                corners[k] = c0 + (float(sample) * INTERVAL) * dxy[:, None]  # each as o.corners + dt * o.dxy
        polys = []
        for k in range(len(samples)):
            polys.append(list(shapely.polygons(corners[k])) + [p for _, p in red_lights])
        trees = [shapely.STRtree(p, node_capacity=10) for p in polys]
        collided = []
        for i in trees[0].query(ego_polygon, predicate="intersects"):
            tok = tokens[int(i)]
            if RED_LIGHT in tok and not ego_polygon.within(polys[0][int(i)]):
                continue
            collided.append(tok)
        return cls(
            tokens,
            polys,
            trees,
            {o.token: o for o in objects},
            frozenset(collided),
            corners,
            {t: i for i, t in enumerate(tokens)},
        )

    def intersecting(self, t: int, geom) -> list[str]:
        k = t // 2
        return [self.tokens[int(i)] for i in self.trees[k].query(geom, predicate="intersects")]

    def polygon(self, t: int, token: str) -> Polygon:
        return self.polygons[t // 2][self.index[token]]


def _leading_velocities(ego_heading: np.ndarray, obs: list[ForecastObject | None]) -> np.ndarray:
    """navsim's leading-agent velocity per proposal: the object's speed projected on the ego heading (0 for static
    objects and where there is none); (P,) ego headings [rad] -> (P,) [m/s], elementwise (each entry has the bits of
    the scalar formula ``cos(rel) * speed - sin(rel) * 0 + 0``)."""
    out = np.zeros(len(obs))
    agent = [i for i, ob in enumerate(obs) if ob is not None and ob.is_agent]
    if agent:
        d = np.array([obs[i].heading for i in agent]) - ego_heading[agent]
        rel = np.arctan2(np.sin(d), np.cos(d))
        out[agent] = np.cos(rel) * np.array([obs[i].speed for i in agent]) - np.sin(rel) * 0.0 + 0.0
    return out


PATHS_PER_SCENE = len(LATERAL_OFFSETS) + 1
LONGITUDINAL_POLICIES = len(SPEED_LIMIT_FRACTIONS)
PROPOSALS_PER_SCENE = PATHS_PER_SCENE * LONGITUDINAL_POLICIES  # 15


@dataclass
class UnrollScene:
    """What one scene's IDM unroll needs: rear-axle pose (x, y, heading; global), speed [m/s], the route centreline,
    the starting lane's speed limit [m/s] (None: the fallback) and the forecast world."""

    rear: np.ndarray
    vx: float
    centerline: DiscretePath
    speed_limit: float | None
    world: ForecastWorld


@dataclass
class Unroll:
    """The IDM unrolls of several scenes' proposals (navsim ``PDMGenerator``), scene-major: scene s owns paths
    [3 s, 3 s + 3) (its centreline, then the -1 / +1 m parallels) and proposals [15 s, 15 s + 15), path p the
    proposals [5 p, 5 p + 5) (its five IDM policies)."""

    worlds: list[ForecastWorld]  # per scene
    paths: list[DiscretePath]  # (3 S,)
    stack: PathStack
    target: np.ndarray  # (15 S,) IDM target speed [m/s]
    state: np.ndarray  # (15 S, 51, 11) x, y, heading filled; global
    idm: np.ndarray  # (15 S, 51, 2) progress along the own path [m], speed [m/s]
    lead: np.ndarray  # (15 S, 51, 3) leading agent: progress [m], speed [m/s], length / 2 [m]
    corridors: dict[int, Polygon]  # per path, built at its first leading-agent search

    def corridor(self, path: int) -> Polygon:
        """The path's corridor (ego width) from the start progress over the scene's longest reach in 5 s."""
        if path not in self.corridors:
            first = path * LONGITUDINAL_POLICIES
            start = self.idm[first, 0, 0]
            reach = abs(float(np.max(self.target[first : first + LONGITUDINAL_POLICIES]))) * TRAJECTORY_POSES * INTERVAL
            line = self.paths[path].substring(start, start + reach)
            self.corridors[path] = line.buffer(PACIFICA.width / 2, cap_style="square")
        return self.corridors[path]


def unroll_proposals(scenes: list[UnrollScene]) -> Unroll:
    """IDM unrolling of every scene's 15 proposals to 4 s: :class:`Unroll` (states up to t = 40 filled).

    Proposals are independent of each other, so every step advances all scenes' proposals at once (navsim's
    ``BatchIDMPolicy`` does so within a scene); each path keeps its own leading-agent search and pose interpolation,
    and every operation is elementwise per proposal or per (proposal, object) pair, so each proposal gets the bits of
    an unroll of its scene alone.
    """
    paths, target = [], []
    fr = np.asarray(SPEED_LIMIT_FRACTIONS)
    for sc in scenes:
        paths += [sc.centerline] + [sc.centerline.parallel(o) for o in LATERAL_OFFSETS]
        limit = fr * (sc.speed_limit if sc.speed_limit is not None else FALLBACK_TARGET_VELOCITY)
        target.append(np.tile(limit, PATHS_PER_SCENE))
    n = len(paths) * LONGITUDINAL_POLICIES
    u = Unroll(
        worlds=[sc.world for sc in scenes],
        paths=paths,
        stack=PathStack(paths),
        target=np.concatenate(target),
        state=np.zeros((n, TRAJECTORY_POSES + 1, 11)),
        idm=np.zeros((n, TRAJECTORY_POSES + 1, 2)),
        lead=np.zeros((n, TRAJECTORY_POSES + 1, 3)),
        corridors={},
    )
    groups = []
    for p, path in enumerate(paths):
        sc = scenes[p // PATHS_PER_SCENE]
        idcs = np.arange(p * LONGITUDINAL_POLICIES, (p + 1) * LONGITUDINAL_POLICIES)
        prog = path.project(Point(sc.rear[0], sc.rear[1]))
        u.idm[idcs, 0, 0] = prog
        u.idm[idcs, 0, 1] = sc.vx
        u.state[idcs, 0, :3] = path.interpolate([prog])[0]
        groups.append((p, idcs))
    for t in range(1, PROPOSAL_POSES + 1):
        _step(u, groups, t)
    return u


def _leading(u: Unroll, groups: list[tuple[int, np.ndarray]], t: int) -> None:
    """Leading agents of every path's proposals at an even step t: ``lead[idcs, t]`` (progress, velocity, length / 2).

    Each path has its own search (its corridor, its objects ahead, in its scene's forecast); one tree query per
    scene, then the GEOS calls of all paths together (one centroid per hit, one projection and one distance call over
    all pairs; each is elementwise, so every pair gets the bits of a per-path call). navsim's quirk kept: one vector
    is shared by a path's proposals, filled in turn, so a proposal inherits the velocity (or the end-of-path half
    length) an earlier proposal of its path wrote and it did not overwrite.
    """
    state, idm, lead, paths = u.state, u.idm, u.lead, u.paths
    k = t // 2
    hits: list[list[int]] = [[] for _ in groups]  # per group: the objects its corridor touches, tree order
    by_scene: dict[int, list[int]] = {}
    for gi, (p, _) in enumerate(groups):
        by_scene.setdefault(p // PATHS_PER_SCENE, []).append(gi)
    for s, members in by_scene.items():
        world = u.worlds[s]
        corridors = np.array([u.corridor(groups[gi][0]) for gi in members], dtype=object)
        q_in, q_obj = world.trees[k].query(corridors, predicate="intersects")  # grouped by corridor, tree order
        tokens, collided = world.tokens, world.collided
        for ci, oi in zip(q_in.tolist(), q_obj.tolist()):
            if tokens[oi] not in collided:
                hits[members[ci]].append(oi)
    polys = [u.worlds[p // PATHS_PER_SCENE].polygons[k] for p, _ in groups]  # each group's scene's map k
    pair_polys = [polys[gi][o] for gi, h in enumerate(hits) for o in h]
    progress = np.zeros(0)
    if pair_polys:  # each hit object's progress along its path
        lines = [paths[p].linestring for (p, _), h in zip(groups, hits) for _ in h]
        progress = shapely.line_locate_point(
            np.array(lines, dtype=object), shapely.centroid(np.array(pair_polys, dtype=object))
        )
    # the (proposal, object ahead) pairs of every path, measured in one distance call
    props = np.concatenate([g for _, g in groups])  # (P,) every group's proposals
    pairs, pair_feet, pair_objs, start, first = [], [], [], 0, 0
    for gi, ((_, g), h) in enumerate(zip(groups, hits)):
        ahead = progress[start : start + len(h)][None, :] > idm[g, t - 1, 0][:, None]  # (P, H)
        rows, cols = np.nonzero(ahead)
        pairs.append((ahead, rows, cols))
        pair_feet.append(first + rows)
        pair_objs += [polys[gi][h[c]] for c in cols.tolist()]
        start, first = start + len(h), first + len(g)
    dist = []
    if pair_objs:  # footprints of the proposals with an object ahead only (elementwise: each has its own bits)
        need, which = np.unique(np.concatenate(pair_feet), return_inverse=True)
        feet = footprints(state[props[need], t - 1, :3])
        dist = shapely.distance(feet[which], np.array(pair_objs, dtype=object))
    used = 0
    chosen: list[tuple[np.ndarray, np.ndarray, list]] = []  # per group: nearest object, distances, tokens
    for (p, g), h, (ahead, rows, cols) in zip(groups, hits, pairs):
        dists = np.full(ahead.shape, np.inf)
        dists[rows, cols] = dist[used : used + len(rows)]
        used += len(rows)
        # the first of equal distances, as argmin over the objects ahead
        nearest = np.argmin(dists, axis=1) if h else np.zeros(len(g), dtype=np.int64)
        world = u.worlds[p // PATHS_PER_SCENE]
        toks = [world.tokens[h[j]] if a else None for j, a in zip(nearest.tolist(), ahead.any(axis=1).tolist())]
        chosen.append((nearest, dists, toks))
    # every proposal's leading-object speed in one elementwise call
    objects = [
        u.worlds[p // PATHS_PER_SCENE].objects.get(tk) if tk else None
        for (p, _), c in zip(groups, chosen)
        for tk in c[2]
    ]
    speeds = _leading_velocities(state[props, t - 1, 2], objects)
    first = 0
    for (p, g), (nearest, dists, toks) in zip(groups, chosen):
        cur = idm[g, t - 1, 0]
        vec = np.zeros(3)
        for n, q in enumerate(g.tolist()):
            if toks[n] is not None:
                vec[0] = cur[n] + dists[n, nearest[n]]
                if RED_LIGHT not in toks[n]:
                    vec[1] = speeds[first + n]
            else:
                vec[0] = paths[p].linestring.length
                vec[2] = PACIFICA.length / 2
            lead[q, t] = vec
        first += len(g)


def _step(u: Unroll, groups: list[tuple[int, np.ndarray]], t: int) -> None:
    """One 0.1 s step of the proposals in ``groups`` ((path index, proposal indices) per path)."""
    state, idm, lead = u.state, u.idm, u.lead
    idcs = np.concatenate([g for _, g in groups])
    # the proposals as a slice where they are contiguous (all of them, or one extended): views instead of gathers
    sel = slice(int(idcs[0]), int(idcs[-1]) + 1) if np.array_equal(idcs, np.arange(idcs[0], idcs[-1] + 1)) else idcs
    # 1. leading agents (refreshed on even steps, per path)
    if t % 2 != 0:
        lead[sel, t] = lead[sel, t - 1]
    else:
        _leading(u, groups, t)
    # 2. IDM (exponent 10), explicit Euler; elementwise, so all paths at once give each proposal's bits
    x, v = idm[sel, t - 1, 0], idm[sel, t - 1, 1]
    x_lead, v_lead, l_r = lead[sel, t, 0], lead[sel, t, 1], lead[sel, t, 2]
    v0 = u.target[sel]
    s_star = MIN_GAP + v * HEADWAY + (v * (v - v_lead)) / _IDM_BRAKE
    s_alpha = np.maximum(x_lead - x - l_r, MIN_GAP)
    with np.errstate(invalid="ignore", divide="ignore"):
        v_dot = ACCEL_MAX * (1 - (v / v0) ** 10 - (s_star / s_alpha) ** 2)
    v_dot = np.minimum(np.maximum(v_dot, -DECEL_MAX), ACCEL_MAX)  # np.clip's bits
    idm[sel, t, 0] = x + INTERVAL * v
    idm[sel, t, 1] = v + INTERVAL * v_dot
    # 3. poses on each proposal's own path
    state[sel, t, :3] = u.stack.interpolate(idcs // LONGITUDINAL_POLICIES, idm[sel, t, 0])


def extend_best(u: Unroll, best: list[int]) -> np.ndarray:
    """Unroll each scene's chosen proposal (index within the scene) from 4 s to 5 s; returns their (S, 51, 11)
    states."""
    rows = [s * PROPOSALS_PER_SCENE + b for s, b in enumerate(best)]
    groups = [(r // LONGITUDINAL_POLICIES, np.array([r])) for r in rows]
    for t in range(PROPOSAL_POSES + 1, TRAJECTORY_POSES + 1):
        _step(u, groups, t)
    return u.state[rows]


def select_proposals(states_sim: torch.Tensor, batch, config: PDMScorerConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """navsim ``PDMScorer.score_proposals`` over each scene's proposals (EP normalised by the best of that scene's
    set) and the argmax per scene.

    Args:
        states_sim: (B, K, 41, 11) simulated proposals of B scenes. batch: their
            :class:`~prodrive.scoring.scene.SceneBatch`.

    Returns:
        best (B,) long proposal index, scores (B, K).
    """
    from prodrive.scoring.score import normalised_progress, proposal_metrics, weighted_score

    m = proposal_metrics(states_sim, batch, config, PACIFICA)  # (B, K)
    # each scene's set is scored together: EP relative to the best of it
    best = (m.progress_raw * m.multiplicative).amax(-1, keepdim=True)  # (B, 1)
    scores = weighted_score(m, normalised_progress(m, best, config), config)
    return torch.argmax(scores, -1), scores


def red_light_polygons(
    traffic_lights: list[tuple[str, bool]], route_lanes: dict[str, GraphLane]
) -> list[tuple[str, Polygon]]:
    return [
        (f"{RED_LIGHT}_{cid}", route_lanes[str(cid)].polygon)
        for cid, red in traffic_lights
        if red and str(cid) in route_lanes
    ]


__all__ = [
    "DiscretePath",
    "ForecastWorld",
    "extend_best",
    "footprint",
    "red_light_polygons",
    "select_proposals",
    "Unroll",
    "UnrollScene",
    "unroll_proposals",
]
