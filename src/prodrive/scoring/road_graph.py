"""The lane and roadblock graph PDM-Closed and metric caching need, from a map API or a golden scene file.

Objects keep the order nuPlan returns them in (GPKG feature order), because several navsim steps break ties by
order. Lane headings follow nuPlan's discrete paths: atan2 to the successor, the last vertex repeats the previous.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.strtree import STRtree


def discrete_headings(xy: np.ndarray) -> np.ndarray:
    d = np.diff(xy, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    return np.concatenate([h, h[-1:]])


@dataclass
class GraphLane:
    """A lane or lane connector: polygon, baseline (P, 2) with headings (P,), speed limit [m/s] or None."""

    id: str
    roadblock_id: str
    polygon: Polygon
    xy: np.ndarray
    headings: np.ndarray
    speed_limit: float | None
    incoming: list[str]
    outgoing: list[str]
    is_connector: bool

    @property
    def length(self) -> float:
        return float(np.hypot(*np.diff(self.xy, axis=0).T).sum()) if len(self.xy) > 1 else 0.0


@dataclass
class GraphBlock:
    """A roadblock or roadblock connector: polygon, interior lane ids, neighbouring block ids."""

    id: str
    polygon: Polygon
    lane_ids: list[str]
    incoming: list[str]
    outgoing: list[str]
    is_connector: bool


@dataclass
class RoadGraph:
    """Lanes, roadblocks (and connectors), intersections and car parks of one map area, global frame."""

    lanes: dict[str, GraphLane]
    blocks: dict[str, GraphBlock]
    intersections: list[tuple[str, Polygon]] = field(default_factory=list)
    carparks: list[tuple[str, Polygon]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._rb = [b for b in self.blocks.values() if not b.is_connector]
        self._rbc = [b for b in self.blocks.values() if b.is_connector]
        self._trees = {}
        for name, geoms in (
            ("rb", [b.polygon for b in self._rb]),
            ("rbc", [b.polygon for b in self._rbc]),
            ("inter", [p for _, p in self.intersections]),
            ("car", [p for _, p in self.carparks]),
        ):
            self._trees[name] = STRtree(geoms) if geoms else None

    def _query(self, name: str, geom) -> list[int]:
        tree = self._trees[name]
        return [] if tree is None else sorted(int(i) for i in tree.query(geom, predicate="intersects"))

    def proximal_blocks(self, point: tuple[float, float], radius: float) -> tuple[list[GraphBlock], list[GraphBlock]]:
        """Roadblocks and roadblock connectors intersecting the square of half-size ``radius`` (feature order)."""
        patch = shapely.box(point[0] - radius, point[1] - radius, point[0] + radius, point[1] + radius)
        return [self._rb[i] for i in self._query("rb", patch)], [self._rbc[i] for i in self._query("rbc", patch)]

    def proximal_areas(self, point: tuple[float, float], radius: float) -> tuple[list, list]:
        patch = shapely.box(point[0] - radius, point[1] - radius, point[0] + radius, point[1] + radius)
        return (
            [self.intersections[i] for i in self._query("inter", patch)],
            [self.carparks[i] for i in self._query("car", patch)],
        )

    def nearest_block(self, point: tuple[float, float], connector: bool) -> GraphBlock | None:
        items = self._rbc if connector else self._rb
        if not items:
            return None
        pt = shapely.Point(point)
        d = [b.polygon.distance(pt) for b in items]
        return items[int(np.argmin(d))]

    @classmethod
    def from_map_api(cls, api) -> "RoadGraph":
        """From a :class:`prodrive.maps.MapAPI` (ids are GPKG fids as strings)."""
        from prodrive.maps.schema import SemanticMapLayer

        lanes = {}
        for obj in list(api.lanes.values()) + list(api.lane_connectors.values()):
            sl = obj.speed_limit_mps
            lanes[obj.id] = GraphLane(
                obj.id,
                obj.roadblock_id,
                obj.polygon,
                obj.baseline,
                discrete_headings(obj.baseline),
                None if not np.isfinite(sl) else float(sl),
                list(obj.incoming_ids),
                list(obj.outgoing_ids),
                obj.is_connector,
            )
        blocks = {}
        for b in sorted(api.roadblocks.values(), key=lambda b: int(b.id)):
            blocks[b.id] = GraphBlock(
                b.id, b.polygon, list(b.interior_ids), list(b.incoming_ids), list(b.outgoing_ids), False
            )
        for b in sorted(api.roadblock_connectors.values(), key=lambda b: int(b.id)):
            blocks[b.id] = GraphBlock(
                b.id, b.polygon, list(b.interior_ids), list(b.incoming_ids), list(b.outgoing_ids), True
            )
        inter = sorted(api.polygons[SemanticMapLayer.INTERSECTION].items(), key=lambda kv: int(kv[0]))
        car = sorted(api.polygons[SemanticMapLayer.CARPARK_AREA].items(), key=lambda kv: int(kv[0]))
        return cls(lanes, blocks, list(inter), list(car))

    @classmethod
    def from_golden_map(cls, m: dict) -> "RoadGraph":
        """From the ``map`` block of a golden ``scenes/<name>.json`` (docs/scoring.md)."""
        lanes, blocks = {}, {}
        for rb in m["roadblocks"]:
            conn = rb["type"] == "roadblock_connector"
            ids = []
            for ln in rb["lanes"]:
                xy = np.asarray(ln["centerline"], dtype=np.float64)[:, :2]
                sl = ln.get("speed_limit_mps")
                lanes[ln["id"]] = GraphLane(
                    str(ln["id"]),
                    str(rb["id"]),
                    Polygon(ln["polygon"]),
                    xy,
                    discrete_headings(xy),
                    None if sl is None or not np.isfinite(float(sl)) else float(sl),
                    [str(x) for x in ln.get("incoming", [])],
                    [str(x) for x in ln.get("outgoing", [])],
                    conn,
                )
                ids.append(str(ln["id"]))
            blocks[str(rb["id"])] = GraphBlock(
                str(rb["id"]),
                Polygon(rb["polygon"]),
                ids,
                [str(x) for x in rb.get("incoming", [])],
                [str(x) for x in rb.get("outgoing", [])],
                conn,
            )
        inter = [(str(x["id"]), Polygon(x["polygon"])) for x in m.get("intersections", [])]
        car = [(str(x["id"]), Polygon(x["polygon"])) for x in m.get("carparks", [])]
        return cls(lanes, blocks, inter, car)
