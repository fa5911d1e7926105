"""Map tiles, one per log: a road layout of one scenario family, with the ego's route through it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon

from prodrive.maps.schema import MapLayers
from prodrive.world.network import (
    LANE_WIDTH,
    LANE_WIDTH_RANGE,
    SIDEWALK_WIDTH,
    Junction,
    NetworkBuilder,
    Road,
    _oriented_rect,
    arc_reference,
    build_junction,
    offset_polyline,
)
from prodrive.world.roadside import RoadsideStructure, build_roadside

FAMILIES: tuple[str, ...] = ("straight", "curve", "t_junction", "cross_junction", "carpark")
# ``road_shapes``: "arcs" draws one circular arc per curve tile and junction arms at right angles; "varied" adds the
# shapes nuPlan's cities have beside them: S-bends (two opposite arcs), compound curves (two radii one way) and
# junctions whose side arms meet the through road at 75-105 degrees (docs/world.md, "Road shapes"); "winding" keeps
# varied's junctions and makes every curve tile a road of bend after bend (:func:`_winding_segments`); "twisty" the
# same with tighter bends closer together, "spaced" with long straights between the bends
ROAD_SHAPES: tuple[str, ...] = ("arcs", "varied", "winding", "twisty", "spaced")
# ``junction_size``: how far a junction's arm mouths (its stop lines) lie from its centre, beyond the widest arm's
# half-width (n lanes each way: n lane widths). "roomy" (every world before the field): 10 m plus a walkway's width,
# a junction some 40 m across, in which any path that turns more or less, sooner or later, stays on the
# intersection polygon. "compact": 6 m, the crosswalk (1.0-4.5 m inside the mouth) and 1.5 m clear of the crossing
# lanes, as city junctions are built (a 2 x 2-lane crossing about 26 m across, right turns of 7-8 m radius),
# so that a path turning at the wrong place or by the wrong angle leaves the drivable area; "varied": a margin drawn
# per junction from JUNCTION_MARGIN_RANGE, so that neither the turn's radius nor where it begins is the same in every
# junction (docs/world.md, "Junction size and how often the route turns").
JUNCTION_SIZES: tuple[str, ...] = ("roomy", "compact", "varied")
JUNCTION_MARGIN: dict[str, float] = {"roomy": 10.0 + SIDEWALK_WIDTH, "compact": 6.0}  # [m] mouth beyond the arm
JUNCTION_MARGIN_RANGE = (5.0, 13.0)  # [m] of a "varied" junction
JUNCTION_SKEW = np.deg2rad(15.0)  # [rad] largest deviation of a "varied" junction's side arm from a right angle
TILE_SPACING = 3000.0  # [m] between tile origins; tiles never overlap


@dataclass
class Tile:
    """One log's map area and route.

    Attributes:
        family: the road family (one of :data:`FAMILIES`).
        layers: the map rows of this tile (global frame).
        roads: every road of the tile. junction: the junction, if any.
        kerbs: kerb polylines (P, 2) next to walkways (walkway on the right), for pedestrians and the roadside.
        parking_spots: (x, y, heading) poses of car-park / kerb parking spots.
        ego_lane_ids: ego's lane / connector sequence. route_roadblock_ids: the route.
        signal_groups, green_time, all_red_time, signal_offset: the fixed-time signal plan (one group per arm; the
            scenario shifts the offset so that the ego's green comes as it arrives, ``scenario.phase_ego_green``).
        bays: centre lines (P, 2) of kerbside parking bays. roadside: kerbs, frontages and street furniture.
        lane_width: [m] of every lane and connector (drawn per tile from ``LANE_WIDTH_RANGE``).
    """

    family: str
    layers: MapLayers
    roads: list[Road]
    junction: Junction | None
    kerbs: list[np.ndarray]
    parking_spots: list[tuple[float, float, float]]
    ego_lane_ids: list[int]
    route_roadblock_ids: list[int]
    lights: dict[int, int] = field(default_factory=dict)
    connector_turn: dict[int, str] = field(default_factory=dict)
    num_signal_groups: int = 0
    green_time: float = 8.0  # [s]
    all_red_time: float = 1.0  # [s]
    signal_offset: float = 0.0  # [s]
    bays: list[np.ndarray] = field(default_factory=list)
    lane_width: float = LANE_WIDTH  # [m] of every lane of the tile
    roadside: RoadsideStructure = field(default_factory=RoadsideStructure.empty)

    def is_red(self, connector_id: int, t: float) -> bool:
        """Fixed-time plan: group g is green during its slot of the cycle, red otherwise."""
        if connector_id not in self.lights:
            return False
        slot = self.green_time + self.all_red_time
        phase = ((t + self.signal_offset) % (slot * self.num_signal_groups)) / slot
        g = int(phase)
        return not (g == self.lights[connector_id] and (phase - g) * slot < self.green_time)


def _lane_connector(layers: MapLayers, from_lane: int, rbc: int) -> int:
    for r in layers.layers["lane_connectors"]:
        if r["exit_lane_fid"] == from_lane and r["lane_group_connector_fid"] == rbc:
            return int(r["fid"])
    raise ValueError(f"no connector from lane {from_lane} in roadblock connector {rbc}")


def _curvature_ramp(k0: float, k1: float) -> list[tuple[float, float]]:
    """Clothoid-like transition from curvature ``k0`` to ``k1`` [1/m] over 30 m, as (length, curvature) segments: a
    step in curvature would make any tracked path swing wide where it occurs."""
    if k1 == 0.0 and k0 != 0.0:
        return _curvature_ramp(0.0, k0)[::-1]
    return [(3.0, k0 + (k1 - k0) * (k + 0.5) / 10) for k in range(10)]


def _curve_segments(rng: np.random.Generator, total: float, road_shapes: str) -> list[tuple[float, float]]:
    """(length [m], curvature [1/m]) segments of a curve tile's reference line, ``total`` metres or more.

    "arcs": straight, one arc of radius 45-120 m turning 45-90 degrees, straight. "varied" draws that arc in 40 % of
    the tiles, else an S-bend (two arcs of 60-120 m turning 30-60 degrees each, opposite ways, 0-30 m apart) or a
    compound curve (a 70-120 m arc then a 45-90 m one the same way, 30-55 degrees each).
    """
    kind = "arc" if road_shapes == "arcs" else str(rng.choice(["arc", "s_bend", "compound"], p=[0.4, 0.3, 0.3]))
    if kind == "arc":  # (the draws keep their historical order, so "arcs" worlds stay what they were)
        radius = float(rng.uniform(45.0, 120.0)) * rng.choice([-1, 1])
        arcs = [(float(rng.uniform(np.pi / 4, np.pi / 2)) * abs(radius), 1.0 / radius)]
        gap = 0.0
        pre = float(rng.uniform(40.0, 90.0))
    elif kind == "s_bend":
        sign = float(rng.choice([-1, 1]))
        radii = [sign * float(rng.uniform(60.0, 120.0)), -sign * float(rng.uniform(60.0, 120.0))]
        arcs = [(float(rng.uniform(np.pi / 6, np.pi / 3)) * abs(r), 1.0 / r) for r in radii]
        gap = float(rng.uniform(0.0, 30.0))  # [m] straight between the two arcs
        pre = float(rng.uniform(40.0, 90.0))
    else:
        sign = float(rng.choice([-1, 1]))
        radii = [sign * float(rng.uniform(70.0, 120.0)), sign * float(rng.uniform(45.0, 90.0))]
        arcs = [(float(rng.uniform(np.pi / 6, 0.3 * np.pi)) * abs(r), 1.0 / r) for r in radii]
        gap = 0.0
        pre = float(rng.uniform(40.0, 90.0))
    segments: list[tuple[float, float]] = [(pre, 0.0)]
    kappa = 0.0
    for i, (arc_len, k_arc) in enumerate(arcs):
        if i == 1 and gap > 0.0:  # an S-bend's straight between its two arcs
            segments += [*_curvature_ramp(kappa, 0.0), (gap, 0.0)]
            kappa = 0.0
        segments += [*_curvature_ramp(kappa, k_arc), (arc_len, k_arc)]
        kappa = k_arc
    segments += _curvature_ramp(kappa, 0.0)
    used = sum(length for length, _ in segments)
    # the tail: at least 60 m of straight road past the curve ("arcs" keeps its historical length rule)
    curve_len = used - pre - 60.0 if kind == "arc" else used - pre
    return [*segments, (max(total - pre - curve_len - 60.0, 60.0), 0.0)]


#: A "winding" curve tile: the straight before its first bend [m], each bend's radius [m] and turn [rad], the straight
#: between two bends [m]; bends alternate in direction, so the road keeps its general heading
WINDING_PRE = (15.0, 45.0)
WINDING_RADIUS = (40.0, 120.0)
WINDING_TURN = (np.radians(25.0), np.radians(60.0))
WINDING_GAP = (10.0, 50.0)
#: A "twisty" curve tile: the same, with tighter bends and shorter straights between them, so that the bend the ego is
#: in at a scene's start often reverses within its 4 s (neither a straight line nor the present bend keeps the road)
TWISTY_RADIUS = (25.0, 60.0)
TWISTY_TURN = (np.radians(35.0), np.radians(75.0))
TWISTY_GAP = (0.0, 15.0)
#: A "spaced" curve tile: bends with straights long enough between them (35-70 m, about 4 s) that the ego drives
#: steady before each one, so that more scenes have a bend ahead that the status at their start does not show
SPACED_RADIUS = (40.0, 90.0)
SPACED_TURN = (np.radians(40.0), np.radians(80.0))
SPACED_GAP = (35.0, 70.0)
#: (radius, turn, gap) ranges of each road shape whose curve tiles wind
_BENDS = {
    "winding": (WINDING_RADIUS, WINDING_TURN, WINDING_GAP),
    "twisty": (TWISTY_RADIUS, TWISTY_TURN, TWISTY_GAP),
    "spaced": (SPACED_RADIUS, SPACED_TURN, SPACED_GAP),
}


def _winding_segments(rng: np.random.Generator, total: float, shape: str = "winding") -> list[tuple[float, float]]:
    """(length [m], curvature [1/m]) segments of a winding curve tile, ``total`` metres or more: bend after bend, each
    one way then the other (``shape``'s ranges in :data:`_BENDS`), short straights between, so that a bend begins
    within the 4 s of most scenes and nothing in the ego status at its start says which way or how sharp."""
    radius, turn, gap = _BENDS[shape]
    pre = float(rng.uniform(*WINDING_PRE))
    segments: list[tuple[float, float]] = [(pre, 0.0)]
    sign, used = float(rng.choice([-1, 1])), pre
    while used < total - 60.0:
        k = sign / float(rng.uniform(*radius))
        bend = [*_curvature_ramp(0.0, k), (float(rng.uniform(*turn)) / abs(k), k), *_curvature_ramp(k, 0.0)]
        bend.append((float(rng.uniform(*gap)), 0.0))
        segments += bend
        used += sum(length for length, _ in bend)
        sign = -sign
    return [*segments, (60.0, 0.0)]


def _junction_angles(rng: np.random.Generator, family: str, heading: float, road_shapes: str) -> list[float]:
    """Arm directions [rad]: the through road at ``heading`` and its opposite, side arms at right angles ("arcs") or
    up to :data:`JUNCTION_SKEW` off them ("varied")."""
    if family == "t_junction":
        angles = [heading + np.pi, heading, heading + rng.choice([np.pi / 2, -np.pi / 2])]
    else:
        angles = [heading + k * np.pi / 2 for k in range(4)]
    if road_shapes != "arcs":
        side = [2] if family == "t_junction" else [1, 3]
        for k in side:
            angles[k] = angles[k] + float(rng.uniform(-JUNCTION_SKEW, JUNCTION_SKEW))
    return angles


def _junction_radius(rng: np.random.Generator, half_width: float, junction_size: str) -> float:
    """[m] from a junction's centre to its arm mouths, for arms up to ``half_width`` [m] wide each side."""
    if junction_size == "roomy":  # summed as it always was, so that roomy worlds regenerate bit for bit
        return half_width + 10.0 + SIDEWALK_WIDTH
    if junction_size == "varied":  # (a draw only here: the other sizes keep the tile's draws as they were)
        return half_width + float(rng.uniform(*JUNCTION_MARGIN_RANGE))
    return half_width + JUNCTION_MARGIN[junction_size]


def build_tile(
    rng: np.random.Generator,
    family: str,
    origin: np.ndarray,
    fid_base: int,
    length: float,
    crs: str,
    road_shapes: str = "arcs",
    junction_size: str = "roomy",
    turn_share: float | None = None,
) -> Tile:
    """Build the tile of ``family`` around ``origin``; ``length`` [m] is how far the ego must be able to drive;
    ``road_shapes`` one of :data:`ROAD_SHAPES`, ``junction_size`` one of :data:`JUNCTION_SIZES`. The ego's movement
    through a junction is drawn uniformly from the junction's movements, or, with ``turn_share`` in [0, 1], a left or
    right turn with that probability (uniformly among the turns) and else straight on."""
    if road_shapes not in ROAD_SHAPES:
        raise ValueError(f"road_shapes {road_shapes!r}: choose from {ROAD_SHAPES}")
    if junction_size not in JUNCTION_SIZES:
        raise ValueError(f"junction_size {junction_size!r}: choose from {JUNCTION_SIZES}")
    b = NetworkBuilder(MapLayers(crs=crs), next_fid=fid_base)
    heading = float(rng.uniform(-np.pi, np.pi))
    speed = float(rng.choice([11.1, 13.4, 15.6]))  # 40, 48, 56 km/h
    # the lane width varies between tiles, so a planner has to perceive the road instead of memorising one width
    b.lane_width = float(rng.uniform(*LANE_WIDTH_RANGE))
    kerbs: list[np.ndarray] = []
    spots: list[tuple[float, float, float]] = []
    junction = None
    if family in ("straight", "curve", "carpark"):
        n_fwd = int(rng.choice([1, 2, 2, 3, 4])) if family != "carpark" else int(rng.choice([1, 2]))
        n_bwd = int(rng.choice([1, 1, 2, 3])) if n_fwd > 1 else 1
        total = length + 120.0
        start = origin - 60.0 * np.array([np.cos(heading), np.sin(heading)])
        if family == "curve":
            segments = _winding_segments(rng, total, road_shapes) if road_shapes in _BENDS else None
            ref = arc_reference(start, heading, segments or _curve_segments(rng, total, road_shapes))
        else:
            ref = arc_reference(start, heading, [(total, 0.0)], step=5.0)
        road = b.add_road(ref, n_fwd, n_bwd, speed)
        # kerbside parking bays on some straight and curved roads (parked cars that occlude walkers, as in cities)
        bays = (
            (False, False) if family == "carpark" else (bool(rng.random() < 0.45), bool(n_bwd and rng.random() < 0.3))
        )
        kerbs = b.add_sidewalks(road, bays)
        roads = [road]
        ego_lane = road.forward.lane_ids[int(rng.integers(n_fwd))]
        ego_lanes = [ego_lane]
        route = [road.forward.roadblock_id]
        if family == "carpark":
            # A car park on the right of the forward direction, opening onto the road through a gap in the kerb.
            edge = road.forward.boundaries[-1]
            s0 = int(len(edge) * 0.35)
            a, c = edge[s0], edge[min(s0 + 10, len(edge) - 1)]
            h = float(np.arctan2(*(c - a)[::-1]))
            depth = 20.0
            mid = (a + c) / 2 + (depth / 2 + 0.0) * np.array([np.sin(h), -np.cos(h)])
            lot = _oriented_rect(mid, h, float(np.linalg.norm(c - a)), depth)
            b.layers.add("carpark_areas", fid=b.fid(), geometry=lot)
            for k in range(int(np.linalg.norm(c - a) // 3.0) - 1):
                p = a + (k + 1) * 3.0 * np.array([np.cos(h), np.sin(h)]) + 4.0 * np.array([np.sin(h), -np.cos(h)])
                spots.append((float(p[0]), float(p[1]), h - np.pi / 2))
    else:
        angles = _junction_angles(rng, family, heading, road_shapes)
        lanes = [(int(rng.choice([1, 2, 2, 3])),) * 2 for _ in angles]
        lanes = [(n, n) for (n, _) in lanes]
        max_lanes = max(n for n, _ in lanes)
        radius = _junction_radius(rng, max_lanes * b.lane_width, junction_size)
        if road_shapes != "arcs":
            # arms closer than a right angle get the mouth spacing a right angle would give them
            rel = sorted(float(np.mod(a - angles[0], 2 * np.pi)) for a in angles)
            gap = float(np.min(np.diff([*rel, rel[0] + 2 * np.pi])))
            radius *= max(1.0, float(np.sin(np.pi / 4) / np.sin(min(gap, np.pi / 2) / 2)))
        arm_len = length * 0.6 + 80.0
        junction = build_junction(
            b,
            origin,
            angles,
            lanes,
            arm_len,
            radius,
            signalised=True,
            speed_limit=speed,
        )
        roads = junction.arms
        for arm in roads:
            kerbs.extend(b.add_sidewalks(arm))
        movements = sorted(junction.movements)

        def turn_of(m: tuple[int, int]) -> str:
            return b.connector_turn[next(c for c, _ in _connectors_of(b.layers, junction.movements[m]))]

        if turn_share is not None:  # (a draw of its own: without it the tile's draws stay what they always were)
            wanted = rng.random() < turn_share
            movements = [m for m in movements if (turn_of(m) != "straight") == wanted] or movements
        i, j = movements[int(rng.integers(len(movements)))]
        turn = turn_of((i, j))
        inc = roads[i].backward
        n_in = inc.num_lanes
        k = (
            0
            if turn == "left"
            else (n_in - 1 if turn == "right" else int(rng.integers(min(n_in, roads[j].forward.num_lanes))))
        )
        lane_in = inc.lane_ids[k]
        conn = _lane_connector(b.layers, lane_in, junction.movements[(i, j)])
        lane_out = next(int(r["entry_lane_fid"]) for r in b.layers.layers["lane_connectors"] if r["fid"] == conn)
        ego_lanes = [lane_in, conn, lane_out]
        route = [inc.roadblock_id, junction.movements[(i, j)], roads[j].forward.roadblock_id]
    tile = Tile(
        family=family,
        layers=b.layers,
        roads=roads,
        junction=junction,
        kerbs=kerbs,
        parking_spots=spots,
        ego_lane_ids=ego_lanes,
        route_roadblock_ids=route,
        lights=dict(b.lights),
        connector_turn=dict(b.connector_turn),
        num_signal_groups=len(junction.arms) if junction is not None and junction.signalised else 0,
        green_time=float(rng.uniform(10.0, 16.0)),  # [s] long enough for a queue, a walker and the ego to clear
        signal_offset=float(rng.uniform(0.0, 40.0)),
        bays=list(b.bays),
        lane_width=b.lane_width,
    )
    tile.roadside = build_roadside(
        np.random.default_rng(int(rng.integers(2**62))), kerbs, drivable_union(tile), walkway_union(tile)
    )
    return tile


def _connectors_of(layers: MapLayers, rbc: int) -> list[tuple[int, int]]:
    return [
        (int(r["fid"]), int(r["exit_lane_fid"]))
        for r in layers.layers["lane_connectors"]
        if r["lane_group_connector_fid"] == rbc
    ]


def drivable_union(tile: Tile) -> Polygon:
    """Union of the tile's drivable polygons (navsim's drivable layers: roadblocks, connectors, intersections, car
    parks).
    """
    L = tile.layers.layers
    return shapely.unary_union(
        [
            r["geometry"]
            for key in (
                "lane_groups_polygons",
                "gen_lane_connectors_scaled_width_polygons",
                "intersections",
                "carpark_areas",
            )
            for r in L[key]
        ]
    )


def walkway_union(tile: Tile) -> Polygon:
    return shapely.unary_union([r["geometry"] for r in tile.layers.layers["walkways"]])


__all__ = [
    "FAMILIES",
    "JUNCTION_MARGIN",
    "JUNCTION_MARGIN_RANGE",
    "JUNCTION_SIZES",
    "JUNCTION_SKEW",
    "ROAD_SHAPES",
    "TILE_SPACING",
    "Tile",
    "build_tile",
    "offset_polyline",
    "walkway_union",
]
