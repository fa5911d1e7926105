"""Road-network construction: multi-lane roads and signalised junctions written as nuPlan map layers.

Conventions: right-hand traffic; a road's lanes of one direction lie to the right of its directed reference line;
lane index 0 is the leftmost lane of a direction (next to the centre line). All geometry is in the global map frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from prodrive.maps.schema import MapLayers

LANE_WIDTH = 3.5  # [m] the default; each generated tile draws its own (LANE_WIDTH_RANGE)
LANE_WIDTH_RANGE = (3.0, 3.9)  # [m] nuPlan's urban lanes are roughly 3.0-3.9 m wide
SIDEWALK_WIDTH = 3.0  # [m]
BAY_WIDTH = 2.5  # [m] kerbside parking bay


#: [m/s] speed limit of turning lane connectors (18 km/h): the speed the expert turns at (``world.simulation``
#: ``turn_speed_caps``), so PDM-Closed, which drives at the limit, makes the same progress through a turn.
TURN_SPEED_LIMIT = 5.0


def offset_polyline(xy: np.ndarray, offset: float) -> np.ndarray:
    """Shift a polyline ``offset`` metres to its left (negative: right), per-vertex normals.

    Args:
        xy: (P, 2) points [m].

    Returns:
        (P, 2) shifted points.
    """
    t = np.gradient(xy, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    normal = np.stack([-t[:, 1], t[:, 0]], axis=1)
    return xy + offset * normal


def strip_polygon(left: np.ndarray, right: np.ndarray) -> Polygon:
    """Polygon between two roughly parallel polylines of the same direction."""
    poly = Polygon(np.concatenate([left, right[::-1]]))
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
        if poly.geom_type != "Polygon":
            poly = max(getattr(poly, "geoms", [poly]), key=lambda g: g.area)
    return poly


def bezier(p0: np.ndarray, h0: float, p3: np.ndarray, h3: float, num: int = 16) -> np.ndarray:
    """Cubic Bezier from ``p0`` (heading ``h0``) to ``p3`` (heading ``h3``): (num, 2) points."""
    d = np.linalg.norm(p3 - p0) * 0.42
    p1 = p0 + d * np.array([np.cos(h0), np.sin(h0)])
    p2 = p3 - d * np.array([np.cos(h3), np.sin(h3)])
    t = np.linspace(0.0, 1.0, num)[:, None]
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3


@dataclass
class Direction:
    """One travel direction of a road: a roadblock with ``n`` lanes (index 0 leftmost)."""

    roadblock_id: int
    lane_ids: list[int]
    centerlines: list[np.ndarray]  # per lane (P, 2), direction of travel
    boundaries: list[np.ndarray]  # n + 1 lines, boundary k left of lane k
    speed_limit: float

    @property
    def num_lanes(self) -> int:
        return len(self.lane_ids)


@dataclass
class Road:
    """A two-way (or one-way) road along a reference polyline."""

    reference: np.ndarray  # (P, 2)
    forward: Direction | None
    backward: Direction | None


@dataclass
class NetworkBuilder:
    """Accumulates map rows for one tile; every fid comes from one counter, so ids are unique across layers."""

    layers: MapLayers
    next_fid: int
    speed_limit: float = 13.4
    lights: dict[int, int] = field(default_factory=dict)  # lane connector id -> signal group
    connector_turn: dict[int, str] = field(default_factory=dict)  # lane connector id -> straight/left/right
    bays: list[np.ndarray] = field(default_factory=list)  # centre lines (P, 2) of kerbside parking bays
    lane_width: float = LANE_WIDTH  # [m] every lane and connector of this builder

    def fid(self) -> int:
        self.next_fid += 1
        return self.next_fid

    def _boundary(self, xy: np.ndarray, kind: int) -> int:
        return self.layers.add("boundaries", fid=self.fid(), geometry=LineString(xy), boundary_type_fid=kind)

    def add_direction(
        self, ref: np.ndarray, num_lanes: int, speed_limit: float, start_offset: float = 0.0
    ) -> Direction:
        """Add a roadblock whose lanes lie to the right of the directed polyline ``ref``."""
        rb = self.fid()
        bounds = [offset_polyline(ref, start_offset - k * self.lane_width) for k in range(num_lanes + 1)]
        bids = [self._boundary(b, 2 if k in (0, num_lanes) else 1) for k, b in enumerate(bounds)]
        lane_ids, centers = [], []
        for k in range(num_lanes):
            lid = self.fid()
            center = offset_polyline(ref, start_offset - (k + 0.5) * self.lane_width)
            self.layers.add(
                "lanes_polygons",
                fid=lid,
                geometry=strip_polygon(bounds[k], bounds[k + 1]),
                lane_fid=lid,
                lane_group_fid=rb,
                lane_index=k,
                left_boundary_fid=bids[k],
                right_boundary_fid=bids[k + 1],
                speed_limit_mps=speed_limit,
            )
            self.layers.add(
                "baseline_paths", fid=self.fid(), geometry=LineString(center), lane_fid=lid, lane_connector_fid=None
            )
            lane_ids.append(lid)
            centers.append(center)
        self.layers.add(
            "lane_groups_polygons",
            fid=rb,
            geometry=strip_polygon(bounds[0], bounds[-1]),
            from_edge_fid=None,
            to_edge_fid=None,
        )
        return Direction(rb, lane_ids, centers, bounds, speed_limit)

    def add_road(self, ref: np.ndarray, num_forward: int, num_backward: int, speed_limit: float) -> Road:
        fwd = self.add_direction(ref, num_forward, speed_limit) if num_forward else None
        bwd = self.add_direction(ref[::-1].copy(), num_backward, speed_limit) if num_backward else None
        return Road(ref, fwd, bwd)

    def add_sidewalks(self, road: Road, bays: tuple[bool, bool] = (False, False)) -> list[np.ndarray]:
        """Walkway strips along both outer road edges; returns the kerb lines, each with its walkway on its right.

        ``bays`` (forward, backward): put a kerbside parking bay (a car-park strip of :data:`BAY_WIDTH`, drivable in
        navsim's sense) between that direction's road edge and its walkway; its centre line goes to ``self.bays``.
        """
        kerbs = []
        for d, bay in zip((road.forward, road.backward), bays):
            if d is None:
                continue
            edge = d.boundaries[-1]
            if bay:
                outer_bay = offset_polyline(edge, -BAY_WIDTH)
                self.layers.add("carpark_areas", fid=self.fid(), geometry=strip_polygon(edge, outer_bay))
                self.bays.append(offset_polyline(edge, -BAY_WIDTH / 2))
                edge = outer_bay
            outer = offset_polyline(edge, -SIDEWALK_WIDTH)
            self.layers.add("walkways", fid=self.fid(), geometry=strip_polygon(edge, outer))
            kerbs.append(edge)
        return kerbs

    def connect(
        self,
        src: Direction,
        dst: Direction,
        pairs: list[tuple[int, int]],
        intersection_id: int | None,
        turn: str,
        signal_group: int | None,
        stop_line_ids: dict[int, int],
    ) -> int:
        """Add a roadblock connector from ``src`` to ``dst`` with lane connectors for (src lane idx, dst lane idx)
        pairs.
        """
        rbc = self.fid()
        polys = []
        for i, j in pairs:
            a, b = src.centerlines[i], dst.centerlines[j]
            h0 = float(np.arctan2(*(a[-1] - a[-2])[::-1]))
            h3 = float(np.arctan2(*(b[1] - b[0])[::-1]))
            center = bezier(a[-1], h0, b[0], h3)
            left = offset_polyline(center, self.lane_width / 2)
            right = offset_polyline(center, -self.lane_width / 2)
            poly = strip_polygon(left, right)
            polys.append(poly)
            cid = self.fid()
            stop = stop_line_ids.get(src.lane_ids[i])
            self.layers.add(
                "lane_connectors",
                fid=cid,
                geometry=LineString(center),
                exit_lane_fid=src.lane_ids[i],
                entry_lane_fid=dst.lane_ids[j],
                lane_group_connector_fid=rbc,
                speed_limit_mps=min(src.speed_limit, TURN_SPEED_LIMIT if turn != "straight" else src.speed_limit),
                traffic_light_stop_line_fids="" if stop is None else str(stop),
            )
            self.layers.add(
                "gen_lane_connectors_scaled_width_polygons",
                fid=self.fid(),
                geometry=poly,
                lane_connector_fid=cid,
                left_boundary_fid=self._boundary(left, 1),
                right_boundary_fid=self._boundary(right, 1),
            )
            self.layers.add(
                "baseline_paths", fid=self.fid(), geometry=LineString(center), lane_fid=None, lane_connector_fid=cid
            )
            if signal_group is not None:
                self.lights[cid] = signal_group
            self.connector_turn[cid] = turn
        union = shapely.unary_union(polys)
        if union.geom_type != "Polygon":
            union = union.convex_hull
        self.layers.add(
            "lane_group_connectors",
            fid=rbc,
            geometry=union,
            from_lane_group_fid=src.roadblock_id,
            to_lane_group_fid=dst.roadblock_id,
            intersection_fid=intersection_id,
        )
        return rbc


@dataclass
class Junction:
    """A junction: arms (roads pointing away from the centre), its intersection polygon and signal groups."""

    center: np.ndarray
    arms: list[Road]
    arm_angles: list[float]
    intersection_id: int
    signalised: bool
    crosswalks: list[Polygon]
    crosswalk_axes: list[tuple[np.ndarray, np.ndarray]]  # kerb-to-kerb end points per crosswalk
    movements: dict[tuple[int, int], int]  # (arm in, arm out) -> roadblock connector id


def build_junction(
    b: NetworkBuilder,
    center: np.ndarray,
    angles: list[float],
    lanes: list[tuple[int, int]],
    arm_length: float,
    radius: float,
    signalised: bool,
    speed_limit: float,
) -> Junction:
    """Arms at ``angles`` [rad] with (outgoing, incoming) lane counts; connectors for straight/left/right movements."""
    arms: list[Road] = []
    for ang, (n_out, n_in) in zip(angles, lanes):
        u = np.array([np.cos(ang), np.sin(ang)])
        ref = center + np.linspace(radius, radius + arm_length, max(3, int(arm_length / 5) + 1))[:, None] * u
        arms.append(b.add_road(ref, n_out, n_in, speed_limit))
    inter_id = b.fid()
    # Stop lines at the end of each incoming lane, and crosswalks across each arm just outside the junction.
    stop_ids: dict[int, int] = {}
    crosswalks, axes = [], []
    for arm in arms:
        inc = arm.backward
        if inc is not None and signalised:
            for k, lid in enumerate(inc.lane_ids):
                c = inc.centerlines[k]
                end, h = c[-1], np.arctan2(*(c[-1] - c[-2])[::-1])
                back = end - 0.5 * np.array([np.cos(h), np.sin(h)])  # stop line at the junction mouth
                stop = _oriented_rect(back, h, 0.6, b.lane_width)
                stop_ids[lid] = b.layers.add("stop_polygons", fid=b.fid(), geometry=stop, stop_polygon_type_fid=2)
        edges = []
        if arm.forward is not None:
            edges.append(arm.forward.boundaries[-1])
        if arm.backward is not None:
            edges.append(arm.backward.boundaries[-1][::-1])
        if len(edges) == 2:
            # both edges run outward from the junction; the crosswalk lies just inside the mouth, past the stop line
            p_r = edges[0][0] - (edges[0][1] - edges[0][0]) / np.linalg.norm(edges[0][1] - edges[0][0]) * 2.75
            p_l = edges[1][0] - (edges[1][1] - edges[1][0]) / np.linalg.norm(edges[1][1] - edges[1][0]) * 2.75
            mid, across = (p_r + p_l) / 2, p_l - p_r
            ang_across = float(np.arctan2(across[1], across[0]))
            poly = _oriented_rect(mid, ang_across, float(np.linalg.norm(across)), 3.5)
            crosswalks.append(poly)
            b.layers.add("crosswalks", fid=b.fid(), geometry=poly)
            axes.append((p_r, p_l))
    movements: dict[tuple[int, int], int] = {}
    for i, arm_in in enumerate(arms):
        if arm_in.backward is None:
            continue
        h_in = angles[i] + np.pi
        for j, arm_out in enumerate(arms):
            if i == j or arm_out.forward is None:
                continue
            delta = float(np.arctan2(np.sin(angles[j] - h_in), np.cos(angles[j] - h_in)))
            n_in, n_out = arm_in.backward.num_lanes, arm_out.forward.num_lanes
            if abs(delta) < np.pi / 4:
                turn, pairs = "straight", [(k, k) for k in range(min(n_in, n_out))]
            elif delta > 0:
                turn, pairs = "left", [(0, 0)]
            else:
                turn, pairs = "right", [(n_in - 1, n_out - 1)]
            movements[(i, j)] = b.connect(
                arm_in.backward, arm_out.forward, pairs, inter_id, turn, i if signalised else None, stop_ids
            )
    # Intersection polygon: hull of the arm mouths and every connector of this junction.
    pts = []
    for arm in arms:
        for d in (arm.forward, arm.backward):
            if d is not None:
                for bd in d.boundaries:
                    pts.extend([bd[0], bd[-1]] if d is arm.forward else [bd[-1]])
    mouths = [p for p in pts if np.linalg.norm(p - center) < radius + 1.0]
    conn_polys = [r["geometry"] for r in b.layers.layers["lane_group_connectors"] if r["intersection_fid"] == inter_id]
    hull = shapely.unary_union([shapely.MultiPoint(mouths)] + conn_polys).convex_hull
    b.layers.add("intersections", fid=inter_id, geometry=hull, intersection_type_fid=1 if signalised else 2)
    return Junction(center, arms, list(angles), inter_id, signalised, crosswalks, axes, movements)


def _oriented_rect(center: np.ndarray, heading: float, length: float, width: float) -> Polygon:
    c, s = np.cos(heading), np.sin(heading)
    hl, hw = length / 2, width / 2
    corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
    return Polygon([(center[0] + c * x - s * y, center[1] + s * x + c * y) for x, y in corners])


def arc_reference(
    start: np.ndarray, heading: float, segments: list[tuple[float, float]], step: float = 2.0
) -> np.ndarray:
    """A reference polyline from (length [m], curvature [1/m]) segments, starting at ``start`` with ``heading``."""
    pts = [np.asarray(start, dtype=np.float64)]
    h = heading
    for length, kappa in segments:
        n = max(1, int(np.ceil(length / step)))
        ds = length / n
        for _ in range(n):
            h_mid = h + 0.5 * kappa * ds
            pts.append(pts[-1] + ds * np.array([np.cos(h_mid), np.sin(h_mid)]))
            h += kappa * ds
    return np.stack(pts)
