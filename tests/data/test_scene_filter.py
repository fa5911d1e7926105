import pytest

from prodrive.data.scene_filter import SceneFilter, load_scene_filter, save_scene_filter
from prodrive.errors import ConfigError

NAVTRAIN_LIKE = """_target_: navsim.common.dataloader.SceneFilter
_convert_: 'all'
num_history_frames: 4
num_future_frames: 10
frame_interval: 1
has_route: true
max_scenes: null
log_names:
  - 2021.05.12.22.00.38_veh-35_01008_01518
  - 2021.05.12.22.28.35_veh-35_00620_01164
tokens:
  - 'a1b2c3d4e5f60718'
  - 9f8e7d6c5b4a3921
"""
NAVMINI_LIKE = """_target_: navsim.common.dataloader.SceneFilter
_convert_: 'all'
num_history_frames: 4
num_future_frames: 10
frame_interval: null
has_route: true
max_scenes: null
log_names: null
tokens: null
"""


def test_navsim_filter_yamls_are_read_as_they_are(tmp_path):
    (tmp_path / "navtrain.yaml").write_text(NAVTRAIN_LIKE)
    f = load_scene_filter(tmp_path / "navtrain.yaml")
    assert f.frame_interval == 1 and f.num_frames == 14 and len(f.log_names) == 2 and f.tokens[1] == "9f8e7d6c5b4a3921"
    (tmp_path / "navmini.yaml").write_text(NAVMINI_LIKE)
    assert load_scene_filter(tmp_path / "navmini.yaml").frame_interval == 14


def test_unknown_keys_and_bad_values_are_errors(tmp_path):
    (tmp_path / "a.yaml").write_text(NAVMINI_LIKE + "data_split: test\n")
    with pytest.raises(ConfigError, match="unknown scene-filter keys"):
        load_scene_filter(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("num_history_frames: [4\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_scene_filter(tmp_path / "b.yaml")
    (tmp_path / "c.yaml").write_text("num_history_frames: 0\n")
    with pytest.raises(ConfigError, match=">= 1"):
        load_scene_filter(tmp_path / "c.yaml")
    (tmp_path / "d.yaml").write_text("log_names: abc\n")
    with pytest.raises(ConfigError, match="list"):
        load_scene_filter(tmp_path / "d.yaml")


def test_save_then_load_round_trips(tmp_path):
    f = SceneFilter(frame_interval=1, log_names=("a", "b"), max_scenes=3)
    save_scene_filter(tmp_path / "f.yaml", f)
    assert load_scene_filter(tmp_path / "f.yaml") == f
