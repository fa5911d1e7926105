import shutil

import numpy as np
import pytest

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import SceneFilter, load_scene_filter
from prodrive.datatypes.sensors import SensorConfig
from prodrive.errors import DataFormatError, SceneNotFoundError


def _loader(root, split, sensors=None, **kw):
    paths, yaml_path = data_paths(root, split)
    sf = load_scene_filter(yaml_path) if not kw else SceneFilter(**kw)
    return SceneLoader(paths.navsim_logs, paths.sensor_blobs, sf, sensors, maps_root=paths.maps_root)


@pytest.mark.parametrize("split,minimum", [("synthetic_train", 40), ("synthetic_test", 20)])
def test_every_scene_of_the_synthetic_splits_builds(ci_world, split, minimum):
    loader = _loader(ci_world, split)
    assert len(loader) >= minimum
    for token in loader.tokens:
        scene = loader.get_scene_from_token(token)
        assert scene.scene_metadata.initial_token == token == scene.frames[3].token
        assert len(scene.frames) == 14 and scene.map_api is not None
        fut = scene.get_future_trajectory(8)
        assert fut.poses.shape == (8, 3) and np.all(np.isfinite(fut.poses))
        ai = loader.get_agent_input_from_token(token)
        np.testing.assert_allclose(ai.ego_statuses[-1].ego_pose, 0.0, atol=1e-6)
        assert len(ai.ego_statuses) == 4 and ai.cameras[3].cam_f0.image is None


def test_future_trajectory_is_in_the_current_rear_axle_frame(ci_world):
    loader = _loader(ci_world, "synthetic_train")
    scene = loader.get_scene_from_token(loader.tokens[0])
    fut = scene.get_future_trajectory(8).poses
    v = float(scene.frames[3].ego_status.ego_velocity[0])
    # the expert drives forward along its lane: progress is positive and about speed * time when moving
    assert fut[-1, 0] >= 0.0 and abs(fut[0, 1]) < 1.0
    if v > 3.0:
        assert 0.25 * v < fut[0, 0] < 0.5 * v + 2.0


def test_sensors_load_only_for_requested_frames(ci_world):
    loader = _loader(ci_world, "synthetic_test", SensorConfig.build_all_sensors([3]))
    scene = loader.get_scene_from_token(loader.tokens[0])
    assert scene.frames[3].cameras.cam_f0.image.ndim == 3 and scene.frames[3].lidar.lidar_pc.shape[0] == 6
    assert scene.frames[2].cameras.cam_f0.image is None and scene.frames[2].lidar.lidar_pc is None


def test_a_subset_loader_holds_only_its_tokens_and_reads_the_same_scenes(ci_world):
    import pickle

    loader = _loader(ci_world, "synthetic_test")
    log, toks = next(iter(loader.get_tokens_list_per_log().items()))
    sub = loader.subset(toks[:2], SensorConfig.build_all_sensors([3]))
    assert sub.tokens == toks[:2] and not loader.sensor_config.cam_f0  # the original keeps its sensors
    with pytest.raises(SceneNotFoundError):
        sub.get_scene_from_token(toks[2])
    scene = sub.get_scene_from_token(toks[0])
    assert scene.frames[3].cameras.cam_f0.image.ndim == 3 and scene.scene_metadata.log_name == log
    assert 2 * len(pickle.dumps(sub)) < len(pickle.dumps(loader))  # what a worker is sent (one of two logs)


def test_missing_sensor_file_raises_naming_it(ci_world, tmp_path):
    root = tmp_path / "w"
    shutil.copytree(ci_world, root)
    loader = _loader(root, "synthetic_test", SensorConfig.from_names(["cam_f0"], [3]))
    token = loader.tokens[0]
    rel = loader._window(token)[3]["cams"]["CAM_F0"]["data_path"]
    (loader.sensor_blobs_path / rel).unlink()
    with pytest.raises(FileNotFoundError, match=rel.split("/")[-1]):
        loader.get_agent_input_from_token(token)


def test_unknown_camera_corrupt_pickle_and_stray_files_are_errors(ci_world, tmp_path):
    import pickle

    root = tmp_path / "w"
    shutil.copytree(ci_world, root)
    logs = sorted((root / "navsim_logs" / "test").glob("*.pkl"))
    frames = pickle.loads(logs[0].read_bytes())
    for f in frames:
        f["cams"]["CAM_X9"] = f["cams"]["CAM_F0"]
    logs[0].write_bytes(pickle.dumps(frames))
    loader = _loader(root, "synthetic_test")
    tok = next(t for t in loader.tokens if loader.source_of(t) == logs[0])
    with pytest.raises(DataFormatError, match="unknown camera 'CAM_X9'"):
        loader.get_agent_input_from_token(tok)
    logs[1].write_bytes(logs[1].read_bytes()[:100])
    with pytest.raises(DataFormatError, match=logs[1].name):
        _loader(root, "synthetic_test")
    (root / "navsim_logs" / "test" / "README.txt").write_text("hi")
    with pytest.raises(DataFormatError, match="only .pkl"):
        _loader(root, "synthetic_test")


def test_filter_tokens_log_names_and_max_scenes(ci_world):
    full = _loader(ci_world, "synthetic_train")
    some = full.tokens[3:7]
    assert _loader(ci_world, "synthetic_train", tokens=some, frame_interval=1).tokens == some
    assert len(_loader(ci_world, "synthetic_train", frame_interval=1, max_scenes=5)) == 5
    assert len(_loader(ci_world, "synthetic_train")) > len(_loader(ci_world, "synthetic_train", frame_interval=None))
    with pytest.raises(SceneNotFoundError, match="not scenes"):
        _loader(ci_world, "synthetic_train", tokens=("ffffffffffffffff",), frame_interval=1)
    with pytest.raises(SceneNotFoundError, match="without a pickle"):
        _loader(ci_world, "synthetic_train", log_names=("no_such_log",))
    with pytest.raises(SceneNotFoundError):
        full.get_scene_from_token("0000000000000000")
    per_log = full.get_tokens_list_per_log()
    assert sum(len(v) for v in per_log.values()) == len(full)
