"""The generated files follow docs/data.md, checked with readers independent of ours."""

import json
import pickle
import re

import numpy as np
import pyogrio
import pytest
from pyogrio import raw

CAMS = ["CAM_F0", "CAM_L0", "CAM_L1", "CAM_L2", "CAM_R0", "CAM_R1", "CAM_R2", "CAM_B0"]
READ_KEYS = [
    "token",
    "timestamp",
    "log_name",
    "scene_token",
    "map_location",
    "roadblock_ids",
    "lidar_path",
    "ego2global_translation",
    "ego2global_rotation",
    "ego_dynamic_state",
    "traffic_lights",
    "driving_command",
    "cams",
    "anns",
]
LOCATIONS = ["sg-one-north", "us-ma-boston", "us-nv-las-vegas-strip", "us-pa-pittsburgh-hazelwood"]
CATEGORIES = {"vehicle", "pedestrian", "bicycle", "traffic_cone", "barrier", "czone_sign", "generic_object"}


def _logs(root):
    return sorted((root / "navsim_logs").glob("*/*.pkl"))


def test_log_pickles_load_with_plain_pickle_and_have_every_key(ci_world):
    logs = _logs(ci_world)
    assert len(logs) == 6
    for path in logs:
        frames = pickle.loads(path.read_bytes())  # plain pickle: nothing but builtins and numpy.ndarray
        assert isinstance(frames, list) and len(frames) >= 14
        ts = np.array([f["timestamp"] for f in frames])
        assert all(isinstance(t, int) for t in ts.tolist()) and (np.diff(ts) == 500_000).all()
        for f in frames:
            assert set(READ_KEYS) <= set(f)
            assert re.fullmatch(r"[0-9a-f]{16}", f["token"]) and f["log_name"] == path.stem
            assert f["map_location"] in LOCATIONS
            assert f["roadblock_ids"] and all(isinstance(r, str) for r in f["roadblock_ids"])
            q = np.asarray(f["ego2global_rotation"])
            assert q.shape == (4,) and abs(np.linalg.norm(q) - 1) < 1e-9
            assert np.asarray(f["ego2global_translation"]).shape == (3,)
            assert len(f["ego_dynamic_state"]) == 4
            cmd = np.asarray(f["driving_command"])
            assert cmd.dtype.kind == "i" and sorted(cmd.tolist()) == [0, 0, 0, 1]
            assert all(isinstance(c, int) and isinstance(r, bool) for c, r in f["traffic_lights"])
            assert sorted(f["cams"]) == sorted(CAMS)
            anns = f["anns"]
            n = len(anns["gt_names"])
            assert np.asarray(anns["gt_boxes"]).shape == (n, 7) and np.asarray(anns["gt_velocity_3d"]).shape == (n, 3)
            assert len(anns["instance_tokens"]) == len(anns["track_tokens"]) == n
            assert set(np.asarray(anns["gt_names"]).tolist()) <= CATEGORIES


def test_camera_calibration_is_plausible_and_images_match_world_json(ci_world):
    from PIL import Image

    res = json.loads((ci_world / "world.json").read_text())["camera"]
    frames = pickle.loads(_logs(ci_world)[0].read_bytes())
    split = _logs(ci_world)[0].parent.name
    for name in CAMS:
        c = frames[0]["cams"][name]
        R, K = np.asarray(c["sensor2lidar_rotation"]), np.asarray(c["cam_intrinsic"])
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert K[0, 0] > 0 and K[1, 1] > 0
        assert 0.3 * res["width"] < K[0, 2] < 0.7 * res["width"] and 0.3 * res["height"] < K[1, 2] < 0.7 * res["height"]
        assert np.asarray(c["distortion"]).shape == (5,) and np.asarray(c["sensor2lidar_translation"]).shape == (3,)
        im = Image.open(ci_world / "sensor_blobs" / split / c["data_path"])
        assert im.format == "JPEG" and im.mode == "RGB" and im.size == (res["width"], res["height"])
    # the front camera looks along ego +x: optical axis = third column
    np.testing.assert_allclose(
        np.asarray(frames[0]["cams"]["CAM_F0"]["sensor2lidar_rotation"]),
        [[0, 0, 1], [-1, 0, 0], [0, -1, 0]],
        atol=1e-12,
    )


def test_pcd_files_have_the_nuplan_header_and_ego_frame_points(ci_world):
    path = _logs(ci_world)[0]
    frames = pickle.loads(path.read_bytes())
    data = (ci_world / "sensor_blobs" / path.parent.name / frames[5]["lidar_path"]).read_bytes()
    head, body = data.split(b"DATA binary\n", 1)
    lines = [ln for ln in head.decode().splitlines() if not ln.startswith("#")]
    hdr = {ln.split()[0]: ln.split()[1:] for ln in lines}
    assert set(hdr) == {"VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS"}
    assert hdr["FIELDS"] == ["x", "y", "z", "intensity", "ring", "lidar_info"]
    assert all(v.lstrip("-").isdigit() for v in hdr["VIEWPOINT"])
    n = int(hdr["POINTS"][0])
    pts = np.frombuffer(body, dtype="<f4", count=6 * n).reshape(n, 6).T
    assert n > 1000
    ground = pts[:, pts[2] < 0.1]
    assert ground.shape[1] > n / 3  # most beams hit the ground plane (z = 0 in the rear-axle frame)
    assert np.abs(pts[:2]).max() <= 80.5 and set(np.unique(pts[5])) <= {0, 1, 2, 3, 4}


def test_boxes_are_in_the_ego_frame_consistently_over_frames(ci_world):
    """A track's global position recomputed from two frames' ego poses agrees (moving slowly in 0.5 s)."""
    frames = pickle.loads(_logs(ci_world)[0].read_bytes())

    def global_xy(f, i):
        t = np.asarray(f["ego2global_translation"])
        q = np.asarray(f["ego2global_rotation"])
        yaw = np.arctan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
        b = np.asarray(f["anns"]["gt_boxes"])[i]
        return t[:2] + [np.cos(yaw) * b[0] - np.sin(yaw) * b[1], np.sin(yaw) * b[0] + np.cos(yaw) * b[1]]

    checked = 0
    for a, b in zip(frames[:-1], frames[1:]):
        for i, tok in enumerate(a["anns"]["track_tokens"]):
            if tok in b["anns"]["track_tokens"]:
                j = b["anns"]["track_tokens"].index(tok)
                speed = np.hypot(*np.asarray(a["anns"]["gt_velocity_3d"])[i][:2])
                assert np.hypot(*(global_xy(a, i) - global_xy(b, j))) <= 0.5 * speed + 2.0
                checked += 1
    assert checked > 10


def test_maps_root_has_all_four_locations_and_the_nuplan_layers(ci_world):
    maps = ci_world / "maps"
    index = json.loads((maps / "nuplan-maps-v1.0.json").read_text())
    assert sorted(index) == LOCATIONS and all(v["layers"] == {} for v in index.values())
    need = {
        "meta",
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
        "crosswalks",
        "walkways",
    }
    for loc, v in index.items():
        gpkg = maps / loc / v["version"] / "map.gpkg"
        layers = {str(n) for n, _ in pyogrio.list_layers(gpkg)}
        assert need <= layers, loc
        meta = raw.read(gpkg, layer="meta", read_geometry=False)[3]
        assert list(meta[0]) == ["projectedCoordSystem"] and str(meta[1][0]).startswith("EPSG:")
        info, fids, _, fields = raw.read(gpkg, layer="lanes_polygons", return_fids=True)
        assert info["crs"] is not None and len(fids) > 0
        cols = dict(zip(info["fields"], fields))
        np.testing.assert_array_equal(cols["lane_fid"], fids)  # lane_fid equals the GPKG feature id
        for c in ("lane_group_fid", "lane_index", "left_boundary_fid", "right_boundary_fid"):
            assert info["dtypes"][list(info["fields"]).index(c)].startswith("int"), c  # no NULLs in int FKs
        groups = set(raw.read(gpkg, layer="lane_groups_polygons", return_fids=True)[1])
        assert set(cols["lane_group_fid"]) <= groups
        conns = raw.read(gpkg, layer="lane_connectors", return_fids=True)
        assert len(conns[1]) > 0  # nuPlan's maps DB opens this layer for every location
        tl = dict(zip(conns[0]["fields"], conns[3]))["traffic_light_stop_line_fids"]
        assert all(isinstance(s, str) for s in tl)
