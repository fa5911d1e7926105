import pytest
import torch

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.errors import ConfigError
from prodrive.training.config import ExperimentConfig, apply_overrides


def test_overrides_are_typed_and_unknown_keys_fail():
    cfg = apply_overrides(ExperimentConfig(), ["train.max_epochs=3", "train.lr=0.01", "model.hidden_dim=64"])
    assert cfg.train.max_epochs == 3 and cfg.train.lr == 0.01 and cfg.model.hidden_dim == 64
    with pytest.raises(ConfigError, match="unknown config key"):
        apply_overrides(ExperimentConfig(), ["train.max_epoch=3"])
    with pytest.raises(ConfigError, match="unknown config section"):
        apply_overrides(ExperimentConfig(), ["optim.lr=1"])
    with pytest.raises(ConfigError, match="expected int"):
        apply_overrides(ExperimentConfig(), ["train.max_epochs=three"])


def test_ego_mlp_trains_checkpoints_resumes_and_evaluates(ci_world, tmp_path):
    from prodrive.agents import build_agent
    from prodrive.training.ego_mlp import train_ego_mlp

    paths, yaml_path = data_paths(ci_world, "synthetic_train")
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path))
    cfg = apply_overrides(
        ExperimentConfig(), ["train.max_epochs=2", "train.batch_size=8", "model.hidden_dim=32", "train.lr=1e-3"]
    )
    last = train_ego_mlp(loader, cfg, tmp_path, progress=False)
    ck = torch.load(last, map_location="cpu", weights_only=True)
    assert ck["epoch"] == 1 and ck["hyper_parameters"]["config"]["train"]["max_epochs"] == 2
    cfg3 = apply_overrides(cfg, ["train.max_epochs=3"])
    last = train_ego_mlp(loader, cfg3, tmp_path, progress=False)  # resumes from last.ckpt
    assert torch.load(last, map_location="cpu", weights_only=True)["epoch"] == 2
    agent = build_agent("ego_status_mlp", str(last))
    ai = loader.get_agent_input_from_token(loader.tokens[0])
    traj = agent.compute_trajectory(ai)
    assert traj.poses.shape == (8, 3) and torch.isfinite(torch.as_tensor(traj.poses)).all()


def test_the_status_ablation_is_trained_checkpointed_and_driven(ci_world, tmp_path):
    from prodrive.agents import build_agent
    from prodrive.training.ego_mlp import train_ego_mlp

    paths, yaml_path = data_paths(ci_world, "synthetic_train")
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path))
    cfg = apply_overrides(
        ExperimentConfig(),
        ["train.max_epochs=1", "model.hidden_dim=16", "model.status_inputs=no_acceleration", "data.limit_scenes=16"],
    )
    agent = build_agent("ego_status_mlp", str(train_ego_mlp(loader, cfg, tmp_path, progress=False)))
    agent.initialize()
    assert agent.model.cfg.status_inputs == "no_acceleration"  # rebuilt from the checkpoint
    with pytest.raises(ConfigError, match="status_inputs must be one of"):
        apply_overrides(ExperimentConfig(), ["model.status_inputs=no_speed"])
    with pytest.raises(ConfigError, match="status_inputs"):
        apply_overrides(ExperimentConfig(), ["model=prodrive", "model.status_inputs=no_command"])
