import numpy as np
import pytest
import shapely

from prodrive.maps.api import MapAPI, load_map_api
from prodrive.maps.gpkg import read_gpkg, write_gpkg
from prodrive.maps.raster import BEV_CLASSES, bev_semantic_map
from prodrive.maps.schema import MapLayers, SemanticMapLayer
from prodrive.maps.validate import validate_map_layers
from prodrive.world.tiles import build_tile


@pytest.fixture(scope="module")
def junction_layers() -> MapLayers:
    return build_tile(
        np.random.default_rng(3), "cross_junction", np.array([5000.0, 7000.0]), 100_000, 200.0, "EPSG:32611"
    ).layers


def test_gpkg_round_trip_keeps_fids_columns_and_geometry(junction_layers, tmp_path):
    write_gpkg(tmp_path / "m.gpkg", junction_layers)
    back = read_gpkg(tmp_path / "m.gpkg")
    assert back.crs == "EPSG:32611"
    for name, rows in junction_layers.layers.items():
        a = sorted(rows, key=lambda r: r["fid"])
        b = back.layers[name]
        assert [r["fid"] for r in a] == [r["fid"] for r in b], name
        for ra, rb in zip(a, b):
            assert shapely.equals_exact(ra["geometry"], rb["geometry"], 1e-9)
            for k, v in ra.items():
                if k not in ("fid", "geometry"):
                    assert rb[k] == v or (v is None and rb[k] is None), (name, k)


def test_gpkg_writes_are_byte_identical(junction_layers, tmp_path):
    write_gpkg(tmp_path / "a.gpkg", junction_layers)
    write_gpkg(tmp_path / "b.gpkg", junction_layers)
    assert (tmp_path / "a.gpkg").read_bytes() == (tmp_path / "b.gpkg").read_bytes()


def test_generated_map_passes_strict_validation_and_a_broken_one_does_not(junction_layers):
    assert validate_map_layers(junction_layers) == []
    broken = MapLayers(
        crs=junction_layers.crs, layers={k: [dict(r) for r in v] for k, v in junction_layers.layers.items()}
    )
    broken.layers["lanes_polygons"][0]["lane_group_fid"] = 999_999_999
    broken.layers["lane_connectors"][0]["traffic_light_stop_line_fids"] = None
    problems = validate_map_layers(broken)
    assert any("999999999 not found" in p for p in problems)
    assert any("traffic_light_stop_line_fids is NULL" in p for p in problems)


def test_topology_routes_and_proximity_queries(junction_layers):
    api = MapAPI.from_layers("x", junction_layers)
    conn = next(iter(api.lane_connectors.values()))
    src, dst = api.lanes[conn.incoming_ids[0]], api.lanes[conn.outgoing_ids[0]]
    assert conn.id in src.outgoing_ids and conn.id in dst.incoming_ids
    rbc = api.roadblock_connectors[conn.roadblock_id]
    assert conn.id in rbc.interior_ids and rbc.incoming_ids == (src.roadblock_id,)
    assert conn.roadblock_id in api.roadblocks[src.roadblock_id].outgoing_ids
    lanes = api.route_lane_ids([src.roadblock_id, rbc.id, dst.roadblock_id])
    assert conn.id in lanes and src.id in lanes
    near = api.get_proximal_map_objects(
        tuple(src.baseline[-1]), 5.0, [SemanticMapLayer.LANE, SemanticMapLayer.INTERSECTION]
    )
    assert src.id in [o.id for o in near[SemanticMapLayer.LANE]] and len(near[SemanticMapLayer.INTERSECTION]) == 1
    with pytest.raises(Exception, match="neither"):
        api.route_lane_ids(["123"])


def test_bev_semantic_map_has_navsim_geometry(junction_layers):
    api = MapAPI.from_layers("x", junction_layers)
    lane = next(iter(api.lanes.values()))
    p0, p1 = lane.baseline[0], lane.baseline[1]
    pose = np.array([p0[0], p0[1], np.arctan2(*(p1 - p0)[::-1])])
    boxes = np.array([[10.0, 0.0, 0.8, 4.5, 2.0, 1.6, 0.0], [5.0, 6.0, 0.9, 0.6, 0.6, 1.8, 0.0]])
    bev = bev_semantic_map(api, pose, boxes, ["vehicle", "pedestrian"])
    assert bev.shape == (128, 256) and len(BEV_CLASSES) == 7
    assert bev[int(10 / 0.25), 128] == 5  # vehicle 10 m ahead, on the centreline row
    assert bev[int(5 / 0.25), 128 + int(6 / 0.25)] == 6  # pedestrian 6 m to the left
    assert bev[2, 128] in (1, 3)  # the ego stands on its lane centreline


def test_load_map_api_reads_a_generated_maps_root(ci_world):
    api = load_map_api(ci_world / "maps", "us-nv-las-vegas-strip")
    assert api.lanes and api.roadblocks
