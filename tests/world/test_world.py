import filecmp
from collections import Counter

import numpy as np
import pytest

from prodrive.world.calibration import LidarConfig, build_camera_rig
from prodrive.world.camera_render import clip_near, render_camera
from prodrive.world.config import world_config
from prodrive.world.generator import generate_world, plan_logs
from prodrive.world.lidar_sim import simulate_lidar
from prodrive.world.scenery import RenderBox


def _tree_identical(a, b) -> bool:
    cmp = filecmp.dircmp(a, b)
    if cmp.left_only or cmp.right_only or cmp.diff_files or cmp.funny_files:
        return False
    same, diff, err = filecmp.cmpfiles(a, b, cmp.common_files, shallow=False)
    return not diff and not err and all(_tree_identical(a / d, b / d) for d in cmp.common_dirs)


def test_same_preset_and_seed_give_byte_identical_files(tmp_path):
    cfg = world_config("ci", num_train_logs=1, num_test_logs=1, frames_per_log=16)
    generate_world(cfg, tmp_path / "a", seed=5, workers=1, progress=False)
    generate_world(cfg, tmp_path / "b", seed=5, workers=2, progress=False)
    assert _tree_identical(tmp_path / "a", tmp_path / "b")
    generate_world(cfg, tmp_path / "c", seed=6, workers=1, progress=False)
    assert not _tree_identical(tmp_path / "a", tmp_path / "c")


def test_an_interrupted_generation_resumes_to_the_same_world_and_refuses_another_config(tmp_path):
    import shutil

    from prodrive.errors import ConfigError

    cfg = world_config("ci", num_train_logs=2, num_test_logs=0, frames_per_log=16)
    m = generate_world(cfg, tmp_path / "a", seed=5, workers=1, progress=False)
    generate_world(cfg, tmp_path / "b", seed=5, workers=1, progress=False)
    # "kill" b after its first log: the second log's row, pickle and sensors are gone, world.json too
    second = sorted(m["logs"])[1]
    (tmp_path / "b" / ".generation" / f"{second}.json").unlink()
    (tmp_path / "b" / "navsim_logs" / "trainval" / f"{second}.pkl").unlink()
    shutil.rmtree(tmp_path / "b" / "sensor_blobs" / "trainval" / second)
    (tmp_path / "b" / "world.json").unlink()
    first_pkl = tmp_path / "b" / "navsim_logs" / "trainval" / f"{sorted(m['logs'])[0]}.pkl"
    before = first_pkl.stat().st_mtime_ns
    generate_world(cfg, tmp_path / "b", seed=5, workers=1, progress=False)
    assert first_pkl.stat().st_mtime_ns == before  # the finished log was not generated again
    assert _tree_identical(tmp_path / "a", tmp_path / "b")
    with pytest.raises(ConfigError, match="started with another config"):
        generate_world(cfg, tmp_path / "b", seed=6, workers=1, progress=False)


def test_ci_world_meets_its_size_and_has_disjoint_splits(ci_manifest):
    s = ci_manifest["splits"]
    assert s["synthetic_train"]["num_scenes"] >= 40 and s["synthetic_test"]["num_scenes"] >= 20
    train = {n for n, r in ci_manifest["logs"].items() if r["split"] == "synthetic_train"}
    test = {n for n, r in ci_manifest["logs"].items() if r["split"] == "synthetic_test"}
    assert train and test and not train & test
    assert all(r["expert_collision_steps"] == 0 for r in ci_manifest["logs"].values())


def test_plans_cover_every_family_and_report_the_mix():
    specs = plan_logs(world_config("small"), seed=0)
    fam = {s.family for s in specs if s.split == "synthetic_train"}
    assert fam == {"straight", "curve", "t_junction", "cross_junction", "carpark"}
    tiles = {(s.location, s.tile_index) for s in specs}
    assert len(tiles) == len(specs)  # every log has its own map area


def test_family_weights_set_the_plan_and_a_weight_of_zero_leaves_a_family_out():
    from prodrive.world.config import PRESETS, parse_family_weights

    base = PRESETS["medium"].family_weights
    weights = parse_family_weights("curve=0.45,carpark=0", base)
    assert dict(weights) == {"straight": 0.25, "curve": 0.45, "t_junction": 0.2, "cross_junction": 0.2, "carpark": 0}
    cfg = world_config("medium", family_weights=weights)
    train = Counter(s.family for s in plan_logs(cfg, seed=0) if s.split == "synthetic_train")
    assert sum(train.values()) == cfg.num_train_logs and "carpark" not in train
    assert train["curve"] == round(340 * 0.45 / 1.1)
    # the preset's weights plan what they always planned
    default = Counter(s.family for s in plan_logs(world_config("medium"), seed=0) if s.split == "synthetic_train")
    assert default == {"straight": 85, "curve": 68, "t_junction": 68, "cross_junction": 68, "carpark": 51}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("curve", "expected NAME=WEIGHT"),
        ("curve=lots", "expected NAME=WEIGHT"),
        ("roundabout=1", "unknown family 'roundabout'"),
    ],
)
def test_a_malformed_family_weight_is_refused_naming_the_flag(text, match):
    from prodrive.errors import ConfigError
    from prodrive.world.config import PRESETS, parse_family_weights

    with pytest.raises(ConfigError, match=match):
        parse_family_weights(text, PRESETS["ci"].family_weights)


@pytest.mark.parametrize(
    ("weights", "match"),
    [
        ((("curve", -1.0), ("straight", 1.0)), "must be finite"),
        ((("curve", float("nan")),), "must be finite"),
        ((("curve", 0.0), ("straight", 0.0)), "not all 0"),
        ((("curve", 1.0), ("curve", 2.0)), "named twice"),
        ((("spiral", 1.0),), "unknown: \\['spiral'\\]"),
    ],
)
def test_family_weights_are_checked_in_the_config(weights, match):
    from prodrive.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        world_config("ci", family_weights=weights)


def test_near_plane_clipping_keeps_the_visible_part():
    quad = np.array([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 3.0], [-1.0, 0.0, 3.0]])
    out = clip_near(quad, 0.5)
    assert len(out) == 4 and out[:, 2].min() == pytest.approx(0.5)


def test_a_box_ahead_is_drawn_in_the_front_camera_centre():
    cam = build_camera_rig(192, 108)["CAM_F0"]
    box = RenderBox(np.array([12.0, 0.0, 0.8]), 0.0, (4.5, 2.0, 1.6), "vehicle", (250, 0, 250))
    img = render_camera(cam, np.zeros(3), [], [box])
    px = img[54:70, 90:102].reshape(-1, 3).astype(int)
    assert ((px[:, 0] > 100) & (px[:, 2] > 100) & (px[:, 1] < 60)).any()
    behind = render_camera(build_camera_rig(192, 108)["CAM_B0"], np.zeros(3), [], [box])
    assert not ((behind[..., 0] > 200) & (behind[..., 2] > 200) & (behind[..., 1] < 60)).any()


def test_lidar_hits_the_ground_and_a_box_at_the_right_range():
    cfg = LidarConfig(num_azimuths=360)
    box = RenderBox(np.array([10.0, 0.0, 1.0]), 0.0, (4.0, 2.0, 2.0), "vehicle", (0, 0, 0))
    pc = simulate_lidar(np.random.default_rng(0), cfg, np.zeros(3), [], [box])
    assert pc.shape[0] == 6 and pc.dtype == np.float32
    hit = pc[:, (np.abs(pc[1]) < 0.5) & (pc[2] > 0.3)]
    assert hit.shape[1] > 0 and np.median(hit[0]) == pytest.approx(8.0, abs=0.15)  # rear face at x = 8 m
    ground = pc[:, pc[2] < 0.1]
    assert np.abs(ground[2]).max() < 0.2 and np.hypot(ground[0], ground[1]).max() <= cfg.max_range + 0.5


def test_every_ground_surface_is_one_polygon_even_where_a_dash_splits():
    from prodrive.world.config import world_config
    from prodrive.world.generator import build_spec_tile, plan_logs
    from prodrive.world.scenery import Scenery

    cfg = world_config("small", num_train_logs=40, num_test_logs=18, road_shapes="arcs")
    spec = plan_logs(cfg, 0)[6]  # a straight whose dashed lane line has a kink: a buffered dash comes out in two parts
    surfaces = Scenery(build_spec_tile(spec, cfg)).surfaces
    assert surfaces and all(s.polygon.geom_type == "Polygon" and not s.polygon.is_empty for s in surfaces)


def test_an_unknown_road_shape_is_refused_in_the_config():
    from prodrive.errors import ConfigError

    with pytest.raises(ConfigError, match="road_shapes 'spiral'"):
        world_config("ci", road_shapes="spiral")
    assert world_config("ci", road_shapes="varied", expert_curve_inside=True).road_shapes == "varied"
    # the benchmark presets vary their roads; ci (the tests' worlds) keeps single arcs
    assert {p: world_config(p).road_shapes for p in ("ci", "small", "medium", "full")} == {
        "ci": "arcs",
        "small": "varied",
        "medium": "varied",
        "full": "varied",
    }


def test_a_regenerated_map_of_a_varied_world_falls_back_to_one_arc():
    from prodrive.world.generator import build_spec_tile

    cfg = world_config("ci", num_train_logs=12, road_shapes="varied")
    curves = [s for s in plan_logs(cfg, 0) if s.family == "curve"][:3]
    assert curves
    for spec in curves:
        ref = build_spec_tile(spec, cfg, variant=1).roads[0].reference
        d = np.diff(ref, axis=0)
        kappa = np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))) / np.hypot(*d.T)[1:]
        bent = kappa[np.abs(kappa) > 1e-4]
        assert (bent > 0).all() or (bent < 0).all()  # one bend, one way
        plateau = np.round(np.abs(bent), 6)
        assert len({k for k in plateau if (plateau == k).sum() > 5}) == 1  # one radius


def test_the_expert_anticipation_is_checked_and_recorded_only_where_it_is_not_the_default():
    from prodrive.errors import ConfigError
    from prodrive.world.config import config_record

    assert "expert_anticipation" not in config_record(world_config("small"))  # earlier worlds regenerate as they were
    assert config_record(world_config("small", expert_anticipation=1.0))["expert_anticipation"] == 1.0
    for bad in (-0.5, 0.3, 5.5):
        with pytest.raises(ConfigError, match="expert_anticipation"):
            world_config("ci", expert_anticipation=bad)


def test_the_expert_style_is_checked_and_recorded_only_where_it_is_varied():
    from prodrive.errors import ConfigError
    from prodrive.world.config import config_record

    assert "expert_style" not in config_record(world_config("small"))  # earlier worlds regenerate as they were
    assert config_record(world_config("small", expert_style="varied"))["expert_style"] == "varied"
    with pytest.raises(ConfigError, match="expert_style"):
        world_config("ci", expert_style="bold")


def test_the_junction_size_is_checked_and_recorded_only_where_it_is_compact():
    from prodrive.errors import ConfigError
    from prodrive.world.config import config_record

    assert "junction_size" not in config_record(world_config("small"))  # earlier worlds regenerate as they were
    assert config_record(world_config("small", junction_size="compact"))["junction_size"] == "compact"
    with pytest.raises(ConfigError, match="junction_size 'huge'"):
        world_config("ci", junction_size="huge")


def test_a_compact_junction_is_smaller_and_its_corners_are_off_the_road():
    import shapely

    from prodrive.world.tiles import build_tile, drivable_union

    tiles = {
        size: build_tile(
            np.random.default_rng(4), "cross_junction", np.zeros(2), 1000, 500.0, "EPSG:32619", junction_size=size
        )
        for size in ("roomy", "compact")
    }
    lanes = max(arm.forward.num_lanes for arm in tiles["roomy"].roads)
    half = lanes * tiles["roomy"].lane_width  # the widest arm's half-width [m]

    def mouth(t):  # distance of the first arm's first reference point from the centre [m]
        return float(np.linalg.norm(t.roads[0].reference[0] - t.junction.center))

    assert mouth(tiles["roomy"]) == pytest.approx(half + 13.0)
    assert mouth(tiles["compact"]) == pytest.approx(half + 6.0)

    # along the bisector between two arms, the road ends 7 m / sqrt(2) sooner at the compact junction: a right turn
    # cut short lands off the road there, on the roomy junction's intersection polygon still
    def corner(t):  # [m] from the centre to the first point off the drivable area between arms 0 and 1
        a0, a1 = t.junction.arm_angles[0], t.junction.arm_angles[1]
        bis = np.array([np.cos((a0 + a1) / 2), np.sin((a0 + a1) / 2)])
        road = drivable_union(t)
        return next(
            d for d in np.arange(0.0, 60.0, 0.25) if not road.contains(shapely.Point(*(t.junction.center + d * bis)))
        )

    assert corner(tiles["compact"]) < corner(tiles["roomy"]) - 4.5
    # the ego's route still runs through connected lanes
    assert len(tiles["compact"].ego_lane_ids) == 3


def test_a_turn_share_of_one_makes_every_junction_route_turn_and_is_checked():
    from prodrive.errors import ConfigError
    from prodrive.world.config import config_record
    from prodrive.world.tiles import build_tile

    def turns(share):
        out = []
        for seed in range(12):
            t = build_tile(
                np.random.default_rng(seed), "t_junction", np.zeros(2), 1000, 500.0, "EPSG:32619", turn_share=share
            )
            out.append(t.connector_turn[t.ego_lane_ids[1]])
        return out

    assert set(turns(1.0)) <= {"left", "right"} and len(set(turns(1.0))) == 2
    assert set(turns(0.0)) == {"straight"}
    assert "junction_turn_share" not in config_record(world_config("small"))
    assert config_record(world_config("small", junction_turn_share=0.8))["junction_turn_share"] == 0.8
    with pytest.raises(ConfigError, match="junction_turn_share"):
        world_config("ci", junction_turn_share=1.5)


def test_the_junction_turn_speed_is_checked_and_recorded_only_where_it_is_varied():
    from prodrive.errors import ConfigError
    from prodrive.world.config import config_record
    from prodrive.world.simulation import TURN_LATERAL_ACCEL, TURN_LATERAL_ACCEL_RANGE

    assert TURN_LATERAL_ACCEL_RANGE[1] == TURN_LATERAL_ACCEL  # never faster than navsim's tracked replay allows
    assert "junction_turn_speed" not in config_record(world_config("small"))
    assert config_record(world_config("small", junction_turn_speed="varied"))["junction_turn_speed"] == "varied"
    with pytest.raises(ConfigError, match="junction_turn_speed 'fast'"):
        world_config("ci", junction_turn_speed="fast")
