"""What the sensors see: map surfaces, lane markings, signal heads and participant boxes, per frame in the ego frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.strtree import STRtree

from prodrive.geometry.se2 import transform_points_to_frame
from prodrive.world.agents import IND_HAZARD, IND_LEFT, IND_RIGHT
from prodrive.world.tiles import Tile

ASPHALT = (66, 66, 70)
WALKWAY = (160, 156, 148)
CARPARK = (98, 98, 104)
WHITE = (235, 235, 235)
YELLOW = (230, 190, 40)
KERB = (182, 178, 170)

#: Drawing order of ground surfaces (later ones over earlier ones).
SURFACE_ORDER = ("walkway", "carpark", "kerb", "road", "marking")


@dataclass(frozen=True)
class Surface:
    """A flat ground polygon: ``kind`` (one of SURFACE_ORDER), global polygon, RGB colour, LiDAR intensity."""

    kind: str
    polygon: Polygon
    color: tuple[int, int, int]
    intensity: float


@dataclass(frozen=True)
class RenderBox:
    """A box to draw, ego frame.

    Attributes:
        center: (3,) box centre [m] (z = centre height). heading [rad]. size: (length, width, height) [m].
        kind: vehicle, pedestrian, traffic_cone, barrier, generic_object, signal.
        color: body RGB. braking: brake lights lit. indicator: IND_* code. lamp: lit RGB of a signal head.
    """

    center: np.ndarray
    heading: float
    size: tuple[float, float, float]
    kind: str
    color: tuple[int, int, int]
    braking: bool = False
    indicator: int = 0
    lamp: tuple[int, int, int] | None = None


def _strip(line: np.ndarray, half_width: float) -> Polygon:
    return LineString(line).buffer(half_width, cap_style="flat")


def _dashes(line: np.ndarray, on: float = 3.0, off: float = 6.0) -> list[np.ndarray]:
    ls = LineString(line)
    out, s = [], 0.0
    while s < ls.length:
        seg = shapely.ops.substring(ls, s, min(s + on, ls.length))
        if seg.length > 0.1:
            out.append(np.asarray(seg.coords))
        s += on + off
    return out


def _kerb_surfaces(tile: Tile) -> list[Surface]:
    """The raised kerbs as seen from above: one strip per kerb piece run, from the tile's roadside boxes."""
    rs = tile.roadside
    sel = np.nonzero(rs.kind == "kerb")[0]
    if not len(sel):
        return []
    merged = shapely.unary_union(shapely.polygons(rs.footprints[sel]))
    parts = getattr(merged, "geoms", [merged])
    return [
        Surface("kerb", shapely.Polygon(p.exterior), KERB, 45.0)
        for p in parts
        if p.geom_type == "Polygon" and p.area > 0.05
    ]


class Scenery:
    """The static scene of one tile (surfaces and signal heads) with a spatial index for per-frame culling."""

    def __init__(self, tile: Tile) -> None:
        import shapely.ops  # noqa: F401  (substring)

        L = tile.layers.layers
        surf: list[Surface] = []
        surf += [Surface("walkway", r["geometry"], WALKWAY, 20.0) for r in L["walkways"]]
        surf += [Surface("carpark", r["geometry"], CARPARK, 12.0) for r in L["carpark_areas"]]
        surf += _kerb_surfaces(tile)
        surf += [Surface("road", r["geometry"], ASPHALT, 8.0) for r in L["lane_groups_polygons"]]
        surf += [Surface("road", r["geometry"], ASPHALT, 8.0) for r in L["intersections"]]
        surf += [Surface("road", r["geometry"], ASPHALT, 8.0) for r in L["gen_lane_connectors_scaled_width_polygons"]]
        bounds = {r["fid"]: np.asarray(r["geometry"].coords) for r in L["boundaries"]}
        lane_bounds: dict[int, tuple[str, int]] = {}
        for r in L["lanes_polygons"]:
            n_in_group = sum(1 for q in L["lanes_polygons"] if q["lane_group_fid"] == r["lane_group_fid"])
            left = "center" if r["lane_index"] == 0 else "inner"
            lane_bounds.setdefault(r["left_boundary_fid"], (left, r["lane_index"]))
            if r["lane_index"] == n_in_group - 1:
                lane_bounds[r["right_boundary_fid"]] = ("edge", r["lane_index"])
        for fid, (kind, _) in lane_bounds.items():
            line = bounds[fid]
            if kind == "center":
                surf.append(Surface("marking", _strip(line, 0.09), YELLOW, 60.0))
            elif kind == "edge":
                surf.append(Surface("marking", _strip(line, 0.08), WHITE, 60.0))
            else:
                surf += [Surface("marking", _strip(d, 0.07), WHITE, 60.0) for d in _dashes(line)]
        for r in L["stop_polygons"]:
            surf.append(Surface("marking", r["geometry"], WHITE, 60.0))
        if tile.junction is not None:
            for p_r, p_l in tile.junction.crosswalk_axes:
                across = p_l - p_r
                length = float(np.linalg.norm(across))
                u = across / length
                n = np.array([-u[1], u[0]])
                for k in range(int(length // 1.0)):
                    c = p_r + u * (k + 0.5)
                    bar = Polygon(
                        [c - 0.25 * u - 1.6 * n, c + 0.25 * u - 1.6 * n, c + 0.25 * u + 1.6 * n, c - 0.25 * u + 1.6 * n]
                    )
                    surf.append(Surface("marking", bar, WHITE, 60.0))
        order = {k: i for i, k in enumerate(SURFACE_ORDER)}
        # a buffered dash over a kink of its boundary can come out in two parts: every part is its own surface
        surf = [
            Surface(s.kind, part, s.color, s.intensity) if part is not s.polygon else s
            for s in surf
            for part in (getattr(s.polygon, "geoms", None) or [s.polygon])
            if not part.is_empty
        ]
        self.surfaces = sorted(surf, key=lambda s: order[s.kind])
        self._tree = STRtree([s.polygon for s in self.surfaces])
        self.road_union = shapely.unary_union([s.polygon for s in self.surfaces if s.kind == "road"])
        # Signal heads: one per signalised incoming lane group, on the right kerb near the stop line.
        self.signals: list[tuple[np.ndarray, float, list[int]]] = []
        if tile.junction is not None and tile.num_signal_groups:
            conns_by_lane: dict[int, list[int]] = {}
            for r in L["lane_connectors"]:
                conns_by_lane.setdefault(int(r["exit_lane_fid"]), []).append(int(r["fid"]))
            for arm in tile.junction.arms:
                d = arm.backward
                if d is None:
                    continue
                edge = d.boundaries[-1]
                h = float(np.arctan2(*(edge[-1] - edge[-2])[::-1]))
                pos = edge[-1] - 5.0 * np.array([np.cos(h), np.sin(h)]) + 0.8 * np.array([np.sin(h), -np.cos(h)])
                conns = [c for lid in d.lane_ids for c in conns_by_lane.get(lid, [])]
                self.signals.append((pos, h, conns))

    def visible_surfaces(self, center: np.ndarray, radius: float) -> list[Surface]:
        """Surfaces intersecting a square of half-size ``radius`` around the global point ``center``, in draw order."""
        idx = self._tree.query(
            shapely.box(center[0] - radius, center[1] - radius, center[0] + radius, center[1] + radius)
        )
        return [self.surfaces[i] for i in sorted(idx)]

    def signal_boxes(self, tile: Tile, ego_pose: np.ndarray, t: float) -> list[RenderBox]:
        """Poles and lit heads of the signals in the ego frame at time ``t``."""
        out = []
        for pos, h, conns in self.signals:
            if np.hypot(*(pos - ego_pose[:2])) > 90.0 or not conns:
                continue
            red = tile.is_red(conns[0], t)
            local = transform_points_to_frame(ego_pose, pos[None])[0]
            yaw = float(h - ego_pose[2])
            out.append(RenderBox(np.array([local[0], local[1], 1.6]), yaw, (0.15, 0.15, 3.2), "pole", (60, 60, 60)))
            out.append(
                RenderBox(
                    np.array([local[0], local[1], 3.6]),
                    yaw + np.pi,
                    (0.35, 0.45, 0.9),
                    "signal",
                    (25, 25, 25),
                    lamp=(255, 30, 30) if red else (40, 255, 90),
                )
            )
        return out


def indicator_code(ind: int) -> tuple[bool, bool]:
    """(left lit, right lit) for an IND_* code."""
    return ind in (IND_LEFT, IND_HAZARD), ind in (IND_RIGHT, IND_HAZARD)
