"""Strict map checks: referential integrity and geometry types (docs/data.md, stricter than navsim)."""

from __future__ import annotations

from collections import Counter

from prodrive.maps.schema import LAYER_SCHEMAS, MapLayers


def validate_map_layers(layers: MapLayers) -> list[str]:
    """Return a list of human-readable problems (empty when the map is consistent)."""
    L = layers.layers
    problems: list[str] = []
    fids = {name: {int(r["fid"]) for r in rows} for name, rows in L.items()}

    def fk(layer: str, col: str, target: str, nullable: bool = False) -> None:
        for r in L[layer]:
            v = r.get(col)
            if v is None:
                if not nullable:
                    problems.append(f"{layer} fid {r['fid']}: {col} is NULL")
                continue
            if int(v) not in fids[target]:
                problems.append(f"{layer} fid {r['fid']}: {col}={v} not found in {target}")

    for r in L["lanes_polygons"]:
        if int(r["lane_fid"]) != int(r["fid"]):
            problems.append(f"lanes_polygons fid {r['fid']}: lane_fid {r['lane_fid']} != fid")
    fk("lanes_polygons", "lane_group_fid", "lane_groups_polygons")
    fk("lanes_polygons", "left_boundary_fid", "boundaries")
    fk("lanes_polygons", "right_boundary_fid", "boundaries")
    fk("lane_connectors", "exit_lane_fid", "lanes_polygons")
    fk("lane_connectors", "entry_lane_fid", "lanes_polygons")
    fk("lane_connectors", "lane_group_connector_fid", "lane_group_connectors")
    fk("gen_lane_connectors_scaled_width_polygons", "lane_connector_fid", "lane_connectors")
    fk("lane_group_connectors", "from_lane_group_fid", "lane_groups_polygons")
    fk("lane_group_connectors", "to_lane_group_fid", "lane_groups_polygons")
    fk("lane_group_connectors", "intersection_fid", "intersections", nullable=True)
    fk("baseline_paths", "lane_fid", "lanes_polygons", nullable=True)
    fk("baseline_paths", "lane_connector_fid", "lane_connectors", nullable=True)

    for r in L["baseline_paths"]:
        if (r.get("lane_fid") is None) == (r.get("lane_connector_fid") is None):
            problems.append(f"baseline_paths fid {r['fid']}: exactly one of lane_fid/lane_connector_fid must be set")
    lane_bl = Counter(int(r["lane_fid"]) for r in L["baseline_paths"] if r.get("lane_fid") is not None)
    conn_bl = Counter(
        int(r["lane_connector_fid"]) for r in L["baseline_paths"] if r.get("lane_connector_fid") is not None
    )
    for f in fids["lanes_polygons"]:
        if lane_bl[f] != 1:
            problems.append(f"lane {f} has {lane_bl[f]} baseline paths (expected 1)")
    for f in fids["lane_connectors"]:
        if conn_bl[f] != 1:
            problems.append(f"lane connector {f} has {conn_bl[f]} baseline paths (expected 1)")
    conn_poly = Counter(int(r["lane_connector_fid"]) for r in L["gen_lane_connectors_scaled_width_polygons"])
    for f in fids["lane_connectors"]:
        if conn_poly[f] != 1:
            problems.append(f"lane connector {f} has {conn_poly[f]} connector polygons (expected 1)")
    lanes_per_group = Counter(int(r["lane_group_fid"]) for r in L["lanes_polygons"])
    for f in fids["lane_groups_polygons"]:
        if lanes_per_group[f] == 0:
            problems.append(f"roadblock {f} has no lanes")
    conns_per_group = Counter(int(r["lane_group_connector_fid"]) for r in L["lane_connectors"])
    for f in fids["lane_group_connectors"]:
        if conns_per_group[f] == 0:
            problems.append(f"roadblock connector {f} has no lane connectors")
    idx_per_group = Counter((int(r["lane_group_fid"]), int(r["lane_index"])) for r in L["lanes_polygons"])
    for (g, i), n in idx_per_group.items():
        if n > 1:
            problems.append(f"roadblock {g}: lane_index {i} used {n} times")
    overlap = fids["lane_groups_polygons"] & fids["lane_group_connectors"]
    if overlap:
        problems.append(f"ids used both as roadblock and roadblock connector: {sorted(overlap)[:10]}")
    for r in L["lane_connectors"]:
        s = r.get("traffic_light_stop_line_fids")
        if s is None:
            problems.append(f"lane_connectors fid {r['fid']}: traffic_light_stop_line_fids is NULL (use '')")
            continue
        for sid in (x for x in str(s).split(",") if x.strip()):
            if int(sid) not in fids["stop_polygons"]:
                problems.append(f"lane_connectors fid {r['fid']}: stop line {sid} not in stop_polygons")
    for name, schema in LAYER_SCHEMAS.items():
        for r in L[name]:
            g = r["geometry"]
            if g is None or g.geom_type != schema.geometry_type:
                problems.append(
                    f"{name} fid {r['fid']}: geometry {None if g is None else g.geom_type} != {schema.geometry_type}"
                )
            elif schema.geometry_type == "Polygon" and not g.is_valid:
                problems.append(f"{name} fid {r['fid']}: invalid polygon")
            elif schema.geometry_type == "LineString" and name in ("baseline_paths", "boundaries") and g.length <= 0:
                problems.append(f"{name} fid {r['fid']}: zero-length line")
    return problems
