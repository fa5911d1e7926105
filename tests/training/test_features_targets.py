import numpy as np
import torch

from prodrive.agents.features import camera_feature, lidar_feature, status_feature
from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.datatypes import SensorConfig
from prodrive.training.targets import agent_targets, bev_semantic_target, trajectory_target


def _scene(ci_world):
    paths, yaml_path = data_paths(ci_world, "synthetic_test")
    loader = SceneLoader(
        paths.navsim_logs,
        paths.sensor_blobs,
        load_scene_filter(yaml_path),
        SensorConfig.build_all_sensors([3]),
        maps_root=paths.maps_root,
    )
    return loader.get_scene_from_token(loader.tokens[5])


def test_transfuser_features_have_navsim_shapes_and_ranges(ci_world):
    scene = _scene(ci_world)
    ai = scene.get_agent_input()
    cam = camera_feature(ai)
    assert (
        cam.shape == (3, 256, 1024)
        and cam.dtype == torch.float32
        and 0.0 <= float(cam.min())
        and float(cam.max()) <= 1.0
    )
    lid = lidar_feature(ai)
    assert lid.shape == (1, 256, 256) and float(lid.max()) <= 1.0 and float(lid.sum()) > 0
    st = status_feature(ai)
    assert st.shape == (8,) and st[:4].sum() == 1.0
    np.testing.assert_allclose(status_feature(ai, "ego_mlp")[4:].numpy(), st[:4].numpy())


def test_targets_follow_the_transfuser_conventions(ci_world):
    scene = _scene(ci_world)
    traj = trajectory_target(scene)
    assert traj.shape == (8, 3)
    states, labels = agent_targets(scene)
    assert states.shape == (30, 5) and labels.shape == (30,)
    d = torch.hypot(states[labels, 0], states[labels, 1])
    assert torch.all(d[1:] >= d[:-1]) and torch.all(states[~labels] == 0)
    bev = bev_semantic_target(scene)
    assert bev.shape == (128, 256) and int(bev.max()) <= 6 and (bev == 1).any()
