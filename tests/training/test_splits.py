import dataclasses

import pytest

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import SceneFilter, load_scene_filter, save_scene_filter
from prodrive.errors import ConfigError
from prodrive.training.config import DataConfig
from prodrive.training.splits import split_logs, training_tokens


@pytest.fixture(scope="module")
def train_loader(ci_world):
    paths, yaml_path = data_paths(ci_world, "synthetic_train")
    return SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path))


def test_validation_holds_out_whole_logs(train_loader):
    train, val = split_logs(train_loader, 0.25)
    per_log = train_loader.get_tokens_list_per_log()
    val_logs = {log for log, ts in per_log.items() if set(ts) & set(val)}
    assert val and train and not set(train) & set(val)
    assert all(set(per_log[log]) <= set(val) for log in val_logs)  # a validation log gives all its scenes


def test_train_filter_narrows_training_scenes_and_keeps_validation(train_loader, tmp_path):
    data = DataConfig(val_fraction=0.25)
    train, val = training_tokens(train_loader, data)
    keep = train[::3] + val[:2]  # a filter may list validation tokens too: they stay validation scenes
    path = tmp_path / "curated.yaml"
    save_scene_filter(path, dataclasses.replace(SceneFilter(), tokens=tuple(keep)))
    train_f, val_f = training_tokens(train_loader, dataclasses.replace(data, train_filter=str(path)))
    assert train_f == train[::3] and val_f == val


def test_train_filter_fails_loudly(train_loader, tmp_path):
    with pytest.raises(ConfigError, match="is not a file"):
        training_tokens(train_loader, DataConfig(train_filter=str(tmp_path / "absent.yaml")))
    every = tmp_path / "every.yaml"
    save_scene_filter(every, SceneFilter())
    with pytest.raises(ConfigError, match="lists no tokens"):
        training_tokens(train_loader, DataConfig(train_filter=str(every)))
    other = tmp_path / "other.yaml"
    save_scene_filter(other, dataclasses.replace(SceneFilter(), tokens=("f" * 16,)))
    with pytest.raises(ConfigError, match="no training scene"):
        training_tokens(train_loader, DataConfig(train_filter=str(other)))


def test_limit_scenes_applies_to_every_agent(train_loader):
    train, val = training_tokens(train_loader, DataConfig(limit_scenes=8))
    assert len(train) == 8 and len(val) == 1
