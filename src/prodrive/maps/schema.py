"""The nuPlan GPKG map schema that navsim v1.1 reads (docs/data.md), as layer specifications.

A map in memory is a :class:`MapLayers`: for each GPKG layer a list of row dicts holding ``fid`` (int),
``geometry`` (shapely, global frame, metres) and the layer's columns. The same structure is written by
:func:`prodrive.maps.gpkg.write_gpkg` and read back by :func:`prodrive.maps.gpkg.read_gpkg`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

# Column kinds: "int" (never NULL), "int?" (nullable integer), "float" (NaN allowed -> NULL), "str".
ColumnSpec = tuple[str, str]


@dataclass(frozen=True)
class LayerSchema:
    """One GPKG layer: its geometry type (None = attribute table) and columns besides ``fid``."""

    geometry_type: str | None
    columns: tuple[ColumnSpec, ...]


LAYER_SCHEMAS: dict[str, LayerSchema] = {
    "lanes_polygons": LayerSchema(
        "Polygon",
        (
            ("lane_fid", "int"),
            ("lane_group_fid", "int"),
            ("lane_index", "int"),
            ("left_boundary_fid", "int"),
            ("right_boundary_fid", "int"),
            ("speed_limit_mps", "float"),
        ),
    ),
    "lane_connectors": LayerSchema(
        "LineString",
        (
            ("exit_lane_fid", "int"),
            ("entry_lane_fid", "int"),
            ("lane_group_connector_fid", "int"),
            ("speed_limit_mps", "float"),
            ("traffic_light_stop_line_fids", "str"),
        ),
    ),
    "gen_lane_connectors_scaled_width_polygons": LayerSchema(
        "Polygon", (("lane_connector_fid", "int"), ("left_boundary_fid", "int"), ("right_boundary_fid", "int"))
    ),
    "baseline_paths": LayerSchema("LineString", (("lane_fid", "int?"), ("lane_connector_fid", "int?"))),
    "boundaries": LayerSchema("LineString", (("boundary_type_fid", "int"),)),
    "lane_groups_polygons": LayerSchema("Polygon", (("from_edge_fid", "int?"), ("to_edge_fid", "int?"))),
    "lane_group_connectors": LayerSchema(
        "Polygon", (("from_lane_group_fid", "int"), ("to_lane_group_fid", "int"), ("intersection_fid", "int?"))
    ),
    "intersections": LayerSchema("Polygon", (("intersection_type_fid", "int"),)),
    "stop_polygons": LayerSchema("Polygon", (("stop_polygon_type_fid", "int"),)),
    "crosswalks": LayerSchema("Polygon", ()),
    "walkways": LayerSchema("Polygon", ()),
    "carpark_areas": LayerSchema("Polygon", ()),
}
META_LAYER = "meta"
#: Layers navsim needs for caching/scoring, besides ``meta`` (docs/data.md table).
REQUIRED_LAYERS: tuple[str, ...] = (
    "lane_connectors",
    "lanes_polygons",
    "gen_lane_connectors_scaled_width_polygons",
    "baseline_paths",
    "boundaries",
    "stop_polygons",
    "lane_groups_polygons",
    "lane_group_connectors",
    "intersections",
    "carpark_areas",
)


class SemanticMapLayer(str, Enum):
    """nuPlan semantic layers and the GPKG layer behind each (NuPlanMap ``_vector_layer_mapping``)."""

    LANE = "lanes_polygons"
    LANE_CONNECTOR = "lane_connectors"
    BASELINE_PATHS = "baseline_paths"
    BOUNDARIES = "boundaries"
    ROADBLOCK = "lane_groups_polygons"
    ROADBLOCK_CONNECTOR = "lane_group_connectors"
    INTERSECTION = "intersections"
    STOP_LINE = "stop_polygons"
    CROSSWALK = "crosswalks"
    WALKWAYS = "walkways"
    CARPARK_AREA = "carpark_areas"


@dataclass
class MapLayers:
    """All layers of one map location.

    Attributes:
        crs: the projected CRS (``meta.projectedCoordSystem``), e.g. ``"EPSG:32611"``.
        layers: layer name -> rows; each row has ``fid`` (int), ``geometry`` (shapely, global [m]) and the columns.
    """

    crs: str
    layers: dict[str, list[dict[str, Any]]] = field(default_factory=lambda: {name: [] for name in LAYER_SCHEMAS})

    def add(self, layer: str, **row: Any) -> int:
        """Append a row and return its fid."""
        if layer not in LAYER_SCHEMAS:
            raise KeyError(f"unknown map layer {layer!r}")
        if "fid" not in row or "geometry" not in row:
            raise ValueError(f"a {layer} row needs 'fid' and 'geometry'")
        self.layers[layer].append(row)
        return int(row["fid"])

    def extend(self, other: "MapLayers") -> None:
        """Append every row of ``other`` (fids must not collide)."""
        for name, rows in other.layers.items():
            self.layers[name].extend(rows)
