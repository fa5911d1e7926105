"""Roadside structure: consistent with the map, seen by the LiDAR at the right place, parked cars in their bays."""

import numpy as np
import pytest
import shapely

from prodrive.maps.api import MapAPI
from prodrive.world.calibration import LidarConfig
from prodrive.world.lidar_sim import StaticStructure, simulate_lidar
from prodrive.world.scenario import build_log_world
from prodrive.world.tiles import FAMILIES, JUNCTION_SKEW, build_tile, drivable_union


@pytest.mark.parametrize(
    "family, road_shapes",
    [(f, "arcs") for f in FAMILIES]
    + [(f, "varied") for f in ("curve", "t_junction", "cross_junction")]
    + [("curve", shape) for shape in ("winding", "twisty", "spaced")],
)
def test_roadside_never_stands_on_the_drivable_area(family, road_shapes):
    tile = build_tile(
        np.random.default_rng(3), family, np.array([1000.0, 2000.0]), 10_000, 300.0, "EPSG:32611", road_shapes
    )
    rs = tile.roadside
    counts = rs.counts()
    assert counts.get("kerb", 0) > 50 and counts.get("trunk", 0) + counts.get("pole", 0) > 5
    assert sum(counts.get(k, 0) for k in ("building", "wall", "fence", "hedge")) > 5
    feet = shapely.buffer(shapely.polygons(rs.footprints), -0.05)
    assert not shapely.intersects(feet, drivable_union(tile)).any()
    assert (rs.z[:, 1] > rs.z[:, 0]).all() and (rs.z[:, 0] >= 0).all()


def _wall(x: float, y0: float, y1: float, height: float) -> StaticStructure:
    corners = np.array([[[x + 0.15, y1], [x - 0.15, y1], [x - 0.15, y0], [x + 0.15, y0]]])
    return StaticStructure(corners, np.array([[0.0, height]]), np.array([100.0]))


def test_lidar_sees_a_wall_at_its_range_and_not_above_its_top():
    cfg = LidarConfig(num_azimuths=360)
    pc = simulate_lidar(np.random.default_rng(0), cfg, np.zeros(3), [], [], _wall(15.0, -5.0, 5.0, 2.5))
    on_wall = pc[:, (np.abs(pc[1]) < 4.0) & (pc[2] > 0.2) & (pc[0] > 5.0)]
    assert on_wall.shape[1] > 10
    assert np.median(on_wall[0]) == pytest.approx(14.85, abs=0.2)  # the near face
    assert on_wall[2].max() <= 2.5 + 0.2
    assert np.allclose(on_wall[3], 100.0, atol=10.0)
    # beams that pass over the top reach further; nothing behind the wall below its top
    behind = pc[:, (np.abs(pc[1]) < 4.0) & (pc[0] > 15.5)]
    assert (behind[2] < 0.3).sum() == 0


def test_a_participant_in_front_of_a_wall_hides_it():
    from prodrive.world.scenery import RenderBox

    cfg = LidarConfig(num_azimuths=360)
    car = RenderBox(np.array([8.0, 0.0, 0.8]), 0.0, (4.0, 2.0, 1.6), "vehicle", (0, 0, 0))
    pc = simulate_lidar(np.random.default_rng(0), cfg, np.zeros(3), [], [car], _wall(15.0, -5.0, 5.0, 2.5))
    straight = pc[:, (np.abs(pc[1]) < 0.3) & (pc[2] > 0.2) & (pc[2] < 1.5)]
    assert straight.shape[1] > 0 and straight[0].max() < 10.5  # car's rear face at 6 m, nothing at the wall


def test_parked_cars_stand_in_their_bays_are_vehicles_and_show_no_brake_lights():
    for seed in range(40):
        tile = build_tile(np.random.default_rng(seed), "straight", np.array([0.0, 0.0]), 10_000, 250.0, "EPSG:32611")
        if tile.bays:
            break
    assert tile.bays, "no seed gave a parking bay"
    api = MapAPI.from_layers("us-nv-las-vegas-strip", tile.layers)
    world = build_log_world(np.random.default_rng(0), tile, api, 16, ["lead_brake"])
    bays = shapely.unary_union([r["geometry"] for r in tile.layers.layers["carpark_areas"]])
    parked = [
        t
        for t in world.tracks
        if t.scripted
        and t.category == "vehicle"
        and t.valid.all()
        and not t.xyhv[:, 3].any()
        and bays.contains(shapely.Point(t.xyhv[0, :2]))
    ]
    assert len(parked) >= 2
    from prodrive.geometry.boxes import box_corners

    for t in parked:
        foot = shapely.polygons(box_corners(t.xyhv[0, 0], t.xyhv[0, 1], t.xyhv[0, 2], t.length, t.width))
        assert bays.buffer(0.05).contains(foot)
        assert t.parked and not t.braking.any()  # switched off, unlike a car stopped in traffic
    stopped = [t for t in world.tracks if t.category == "vehicle" and not t.parked and (t.xyhv[:, 3] < 0.3).any()]
    assert all(t.braking[t.xyhv[:, 3] < 0.3].all() for t in stopped)


@pytest.mark.parametrize("family", FAMILIES)
def test_lane_width_varies_between_tiles_and_every_lane_has_its_tiles_width(family):
    from prodrive.world.network import LANE_WIDTH_RANGE

    widths = []
    for seed in range(4):
        tile = build_tile(np.random.default_rng(seed), family, np.array([0.0, 0.0]), 10_000, 250.0, "EPSG:32611")
        lo, hi = LANE_WIDTH_RANGE
        assert lo <= tile.lane_width <= hi
        for row in tile.layers.layers["lanes_polygons"]:  # a straight-ish lane strip: area / length = its width
            center = next(
                r["geometry"] for r in tile.layers.layers["baseline_paths"] if r["lane_fid"] == row["lane_fid"]
            )
            assert row["geometry"].area / center.length == pytest.approx(tile.lane_width, rel=0.03)
        widths.append(tile.lane_width)
    assert max(widths) - min(widths) > 0.1


def _bends(seed: int, road_shapes: str) -> np.ndarray:
    """The constant curvatures [1/m] held over 10 m or more along a curve tile's reference line, in driving order."""
    from prodrive.world.tiles import _curve_segments

    segments = _curve_segments(np.random.default_rng(seed), 500.0, road_shapes)
    held = {}
    for length, kappa in segments:
        if abs(kappa) > 1e-4 and length > 10.0:
            held[round(kappa, 9)] = True
    return np.asarray(list(held))


def test_varied_road_shapes_add_s_bends_compound_curves_and_skewed_junction_arms():
    from prodrive.world.tiles import _junction_angles

    kinds = []
    for seed in range(16):
        assert len(_bends(seed, "arcs")) == 1  # one arc
        bends = _bends(seed, "varied")
        assert 1 <= len(bends) <= 2 and np.abs(bends).max() <= 1 / 45.0 + 1e-9
        kinds.append("arc" if len(bends) == 1 else "s_bend" if bends[0] * bends[1] < 0 else "compound")
    assert {"arc", "s_bend", "compound"} <= set(kinds)

    skews = []
    for seed in range(16):
        for family in ("t_junction", "cross_junction"):
            for shapes in ("arcs", "varied"):
                angles = np.asarray(_junction_angles(np.random.default_rng(seed), family, 0.3, shapes))
                side_arms = angles[[2]] if family == "t_junction" else angles[[1, 3]]
                dev = np.abs(np.abs(np.angle(np.exp(1j * (side_arms - angles[0])))) - np.pi / 2)
                through = angles[1] if family == "t_junction" else angles[2]
                assert np.cos(through - angles[0]) == pytest.approx(-1.0)  # the through road stays straight
                if shapes == "arcs":
                    assert dev.max() < 1e-9
                else:
                    assert dev.max() <= JUNCTION_SKEW + 1e-9
                    skews.extend(dev)
    assert max(skews) > np.deg2rad(10.0)


@pytest.mark.parametrize("shape", ["winding", "twisty", "spaced"])
def test_a_winding_road_bends_again_and_again_each_way_in_turn(shape):
    from prodrive.world.tiles import _BENDS, _winding_segments

    radius, _, gap = _BENDS[shape]
    for seed in range(8):
        segments = _winding_segments(np.random.default_rng(seed), 640.0, shape)
        assert sum(length for length, _ in segments) >= 640.0
        held = [k for length, k in segments if abs(k) > 1e-4 and length > 3.0]  # each bend's constant part
        assert len(held) >= (3 if shape == "spaced" else 4)  # several bends in the 270 m or so a 30 s log drives
        assert (np.sign(held[1:]) != np.sign(held[:-1])).all()  # one way, then the other
        assert (np.abs(held) <= 1 / radius[0] + 1e-9).all() and (np.abs(held) >= 1 / radius[1] - 1e-9).all()
        straights = [length for length, k in segments[1:-1] if k == 0.0]
        assert all(gap[0] <= g <= gap[1] for g in straights)
