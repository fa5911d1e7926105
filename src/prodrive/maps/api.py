"""The map API: nuPlan map objects over :class:`MapLayers`, spatial queries and route helpers.

Semantics follow nuplan-devkit ``NuPlanMap`` as navsim v1.1 uses it (docs/data.md): ids are strings of
GPKG fids; a lane's incoming edges are connectors with ``entry_lane_fid == lane``, its outgoing edges connectors
with ``exit_lane_fid == lane``; roadblocks are lane groups; roadblock connectors are lane-group connectors.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.strtree import STRtree

from prodrive.errors import MapError
from prodrive.maps.gpkg import map_gpkg_path, read_gpkg, read_maps_index
from prodrive.maps.schema import MapLayers, SemanticMapLayer


@dataclass(frozen=True)
class LaneObject:
    """A lane or a lane connector.

    Attributes:
        id: fid as string. roadblock_id: parent lane group / lane-group connector id.
        polygon: lane area (global frame). baseline: (P, 2) centreline in the direction of travel [m].
        incoming_ids / outgoing_ids: ids of predecessor / successor lanes or connectors.
        speed_limit_mps: NaN when unknown. is_connector: True for lane connectors.
        stop_line_ids: traffic-light stop-line ids (connectors only).
    """

    id: str
    roadblock_id: str
    polygon: Polygon
    baseline: np.ndarray
    incoming_ids: tuple[str, ...]
    outgoing_ids: tuple[str, ...]
    speed_limit_mps: float
    is_connector: bool
    lane_index: int = -1
    left_boundary_id: str = ""
    right_boundary_id: str = ""
    stop_line_ids: tuple[str, ...] = ()

    @property
    def baseline_headings(self) -> np.ndarray:
        """(P,) heading at each baseline vertex (atan2 to the successor; last repeats)."""
        d = np.diff(self.baseline, axis=0)
        h = np.arctan2(d[:, 1], d[:, 0])
        return np.concatenate([h, h[-1:]])


@dataclass(frozen=True)
class RoadblockObject:
    """A roadblock (lane group) or roadblock connector (lane-group connector)."""

    id: str
    polygon: Polygon
    interior_ids: tuple[str, ...]
    incoming_ids: tuple[str, ...]
    outgoing_ids: tuple[str, ...]
    is_connector: bool
    intersection_id: str | None = None


@dataclass
class MapAPI:
    """In-memory map of one location with STRtree spatial queries.

    Build with :meth:`from_layers` or :func:`load_map_api`.
    """

    map_name: str
    layers: MapLayers
    lanes: dict[str, LaneObject] = field(default_factory=dict)
    lane_connectors: dict[str, LaneObject] = field(default_factory=dict)
    roadblocks: dict[str, RoadblockObject] = field(default_factory=dict)
    roadblock_connectors: dict[str, RoadblockObject] = field(default_factory=dict)
    polygons: dict[SemanticMapLayer, dict[str, Polygon]] = field(default_factory=dict)
    _trees: dict[SemanticMapLayer, tuple[STRtree, list[str]]] = field(default_factory=dict, repr=False)

    @classmethod
    def from_layers(cls, map_name: str, layers: MapLayers) -> "MapAPI":
        api = cls(map_name=map_name, layers=layers)
        api._build()
        return api

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        L = self.layers.layers
        baselines_lane: dict[int, np.ndarray] = {}
        baselines_conn: dict[int, np.ndarray] = {}
        for r in L["baseline_paths"]:
            xy = np.asarray(r["geometry"].coords, dtype=np.float64)[:, :2]
            if r.get("lane_fid") is not None:
                baselines_lane[int(r["lane_fid"])] = xy
            elif r.get("lane_connector_fid") is not None:
                baselines_conn[int(r["lane_connector_fid"])] = xy
        conn_poly = {int(r["lane_connector_fid"]): r for r in L["gen_lane_connectors_scaled_width_polygons"]}
        incoming: dict[int, list[str]] = {}
        outgoing: dict[int, list[str]] = {}
        for c in L["lane_connectors"]:
            incoming.setdefault(int(c["entry_lane_fid"]), []).append(str(c["fid"]))
            outgoing.setdefault(int(c["exit_lane_fid"]), []).append(str(c["fid"]))
        for r in L["lanes_polygons"]:
            fid = int(r["fid"])
            if int(r["lane_fid"]) != fid or fid not in baselines_lane:
                continue  # nuPlan returns None for such lanes; validate() reports them
            self.lanes[str(fid)] = LaneObject(
                id=str(fid),
                roadblock_id=str(r["lane_group_fid"]),
                polygon=r["geometry"],
                baseline=baselines_lane[fid],
                incoming_ids=tuple(incoming.get(fid, [])),
                outgoing_ids=tuple(outgoing.get(fid, [])),
                speed_limit_mps=float("nan") if r.get("speed_limit_mps") is None else float(r["speed_limit_mps"]),
                is_connector=False,
                lane_index=int(r["lane_index"]),
                left_boundary_id=str(r["left_boundary_fid"]),
                right_boundary_id=str(r["right_boundary_fid"]),
            )
        for c in L["lane_connectors"]:
            fid = int(c["fid"])
            if fid not in baselines_conn or fid not in conn_poly:
                continue
            tl = str(c.get("traffic_light_stop_line_fids") or "")
            self.lane_connectors[str(fid)] = LaneObject(
                id=str(fid),
                roadblock_id=str(c["lane_group_connector_fid"]),
                polygon=conn_poly[fid]["geometry"],
                baseline=baselines_conn[fid],
                incoming_ids=(str(c["exit_lane_fid"]),),
                outgoing_ids=(str(c["entry_lane_fid"]),),
                speed_limit_mps=float("nan") if c.get("speed_limit_mps") is None else float(c["speed_limit_mps"]),
                is_connector=True,
                left_boundary_id=str(conn_poly[fid]["left_boundary_fid"]),
                right_boundary_id=str(conn_poly[fid]["right_boundary_fid"]),
                stop_line_ids=tuple(s for s in tl.replace(" ", "").split(",") if s),
            )
        lanes_of: dict[str, list[str]] = {}
        for lane in self.lanes.values():
            lanes_of.setdefault(lane.roadblock_id, []).append(lane.id)
        conns_of: dict[str, list[str]] = {}
        for conn in self.lane_connectors.values():
            conns_of.setdefault(conn.roadblock_id, []).append(conn.id)
        rb_in: dict[int, list[str]] = {}
        rb_out: dict[int, list[str]] = {}
        for r in L["lane_group_connectors"]:
            rb_out.setdefault(int(r["from_lane_group_fid"]), []).append(str(r["fid"]))
            rb_in.setdefault(int(r["to_lane_group_fid"]), []).append(str(r["fid"]))
        for r in L["lane_groups_polygons"]:
            fid = int(r["fid"])
            self.roadblocks[str(fid)] = RoadblockObject(
                id=str(fid),
                polygon=r["geometry"],
                interior_ids=tuple(sorted(lanes_of.get(str(fid), []), key=lambda i: self.lanes[i].lane_index)),
                incoming_ids=tuple(rb_in.get(fid, [])),
                outgoing_ids=tuple(rb_out.get(fid, [])),
                is_connector=False,
            )
        for r in L["lane_group_connectors"]:
            fid = int(r["fid"])
            self.roadblock_connectors[str(fid)] = RoadblockObject(
                id=str(fid),
                polygon=r["geometry"],
                interior_ids=tuple(conns_of.get(str(fid), [])),
                incoming_ids=(str(r["from_lane_group_fid"]),),
                outgoing_ids=(str(r["to_lane_group_fid"]),),
                is_connector=True,
                intersection_id=None if r.get("intersection_fid") is None else str(r["intersection_fid"]),
            )
        for layer in (
            SemanticMapLayer.INTERSECTION,
            SemanticMapLayer.STOP_LINE,
            SemanticMapLayer.CROSSWALK,
            SemanticMapLayer.WALKWAYS,
            SemanticMapLayer.CARPARK_AREA,
        ):
            self.polygons[layer] = {str(r["fid"]): r["geometry"] for r in L[layer.value]}

    # ------------------------------------------------------------------ lookups
    def _objects(self, layer: SemanticMapLayer) -> dict[str, object]:
        if layer == SemanticMapLayer.LANE:
            return self.lanes
        if layer == SemanticMapLayer.LANE_CONNECTOR:
            return self.lane_connectors
        if layer == SemanticMapLayer.ROADBLOCK:
            return self.roadblocks
        if layer == SemanticMapLayer.ROADBLOCK_CONNECTOR:
            return self.roadblock_connectors
        if layer in self.polygons:
            return self.polygons[layer]
        raise MapError(f"layer {layer} is not queryable")

    @staticmethod
    def _geometry(obj: object) -> shapely.Geometry:
        return obj.polygon if hasattr(obj, "polygon") else obj  # type: ignore[attr-defined]

    def get_map_object(self, object_id: str, layer: SemanticMapLayer) -> object | None:
        """The object with ``object_id`` in ``layer``, or None (nuPlan semantics)."""
        return self._objects(layer).get(str(object_id))

    def _tree(self, layer: SemanticMapLayer) -> tuple[STRtree, list[str]]:
        if layer not in self._trees:
            objs = self._objects(layer)
            ids = list(objs)
            self._trees[layer] = (STRtree([self._geometry(objs[i]) for i in ids], node_capacity=10), ids)
        return self._trees[layer]

    def query_ids(
        self, geometry: shapely.Geometry, layer: SemanticMapLayer, predicate: str = "intersects"
    ) -> list[str]:
        """Ids of ``layer`` objects whose geometry satisfies ``predicate`` with ``geometry`` (sorted by id)."""
        tree, ids = self._tree(layer)
        if not ids:
            return []
        return sorted((ids[i] for i in tree.query(geometry, predicate=predicate)), key=int)

    def get_proximal_map_objects(
        self, point: tuple[float, float], radius: float, layers: list[SemanticMapLayer]
    ) -> dict[SemanticMapLayer, list[object]]:
        """Objects intersecting the axis-aligned square of half-size ``radius`` [m] around ``point``."""
        patch = shapely.box(point[0] - radius, point[1] - radius, point[0] + radius, point[1] + radius)
        return {layer: [self._objects(layer)[i] for i in self.query_ids(patch, layer)] for layer in layers}

    def nearest_id(self, point: tuple[float, float], layer: SemanticMapLayer) -> tuple[str, float]:
        """Id of the nearest object of ``layer`` and its distance [m]."""
        tree, ids = self._tree(layer)
        if not ids:
            raise MapError(f"{self.map_name}: layer {layer.name} is empty")
        idx = tree.nearest(shapely.Point(point))
        geom = self._geometry(self._objects(layer)[ids[idx]])
        return ids[idx], float(geom.distance(shapely.Point(point)))

    def roadblock_or_connector(self, object_id: str) -> RoadblockObject | None:
        """Route ids are looked up as ROADBLOCK first, then ROADBLOCK_CONNECTOR (as nuPlan does)."""
        return self.roadblocks.get(str(object_id)) or self.roadblock_connectors.get(str(object_id))

    def route_lane_ids(self, roadblock_ids: list[str]) -> list[str]:
        """All interior lane / lane-connector ids of the route's roadblocks, in route order."""
        out: list[str] = []
        for rid in dict.fromkeys(str(r) for r in roadblock_ids):
            rb = self.roadblock_or_connector(rid)
            if rb is None:
                raise MapError(f"{self.map_name}: route roadblock id {rid} is neither a roadblock nor a connector")
            out.extend(rb.interior_ids)
        return out

    def lane_or_connector(self, object_id: str) -> LaneObject | None:
        return self.lanes.get(str(object_id)) or self.lane_connectors.get(str(object_id))

    def drivable_polygons(self) -> list[Polygon]:
        """Roadblock, intersection and car-park polygons (the PDM drivable set)."""
        return (
            [rb.polygon for rb in self.roadblocks.values()]
            + list(self.polygons[SemanticMapLayer.INTERSECTION].values())
            + list(self.polygons[SemanticMapLayer.CARPARK_AREA].values())
        )


@functools.lru_cache(maxsize=8)
def _load_cached(maps_root: str, location: str) -> MapAPI:
    versions = read_maps_index(maps_root)
    if location not in versions:
        raise MapError(f"{maps_root}: maps index has no entry for location {location!r}")
    path = map_gpkg_path(maps_root, location, versions[location])
    return MapAPI.from_layers(location, read_gpkg(path))


def load_map_api(maps_root: str | Path, location: str) -> MapAPI:
    """Load (and cache per process) the map of ``location`` under ``maps_root``."""
    return _load_cached(str(Path(maps_root).resolve()), location)
