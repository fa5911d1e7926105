import numpy as np
import pytest

from prodrive.datatypes import Annotations, SensorConfig, Trajectory, TrajectorySampling


def test_trajectory_sampling_derives_the_missing_field():
    s = TrajectorySampling(time_horizon=4.0, interval_length=0.5)
    assert s.num_poses == 8
    assert TrajectorySampling(num_poses=40, interval_length=0.1).time_horizon == pytest.approx(4.0)
    with pytest.raises(ValueError):
        TrajectorySampling(num_poses=8)


def test_trajectory_rejects_wrong_shapes_and_nan():
    Trajectory(np.zeros((8, 3)))
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        Trajectory(np.zeros((8, 2)))
    with pytest.raises(ValueError, match="expects 8"):
        Trajectory(np.zeros((6, 3)))
    bad = np.zeros((8, 3))
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        Trajectory(bad).validate()


def test_annotations_require_equal_lengths_and_shapes():
    Annotations(np.zeros((0, 7)), [], np.zeros((0, 3)), [], [])
    with pytest.raises(ValueError, match="different lengths"):
        Annotations(np.zeros((2, 7)), ["vehicle"], np.zeros((2, 3)), ["a", "b"], ["a", "b"])
    with pytest.raises(ValueError, match=r"\(N, 7\)"):
        Annotations(np.zeros((0,)), [], np.zeros((0, 3)), [], [])


def test_sensor_config_selects_frames_and_rejects_unknown_names():
    cfg = SensorConfig.build_all_sensors([3])
    assert "cam_f0" in cfg.get_sensors_at_iteration(3)
    assert cfg.get_sensors_at_iteration(2) == []
    assert SensorConfig.build_no_sensors().get_sensors_at_iteration(0) == []
    with pytest.raises(ValueError, match="unknown sensor"):
        SensorConfig.from_names(["cam_x9"])
