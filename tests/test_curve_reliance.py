"""benchmarks/curve_reliance.py: where a planner takes a curve from (its sensors or the ego's lateral acceleration)."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import curve_reliance  # noqa: E402
from prodrive.datatypes import AgentInput, EgoStatus, SensorConfig  # noqa: E402


def test_hiding_the_lateral_acceleration_changes_nothing_else():
    past = EgoStatus(np.zeros(3), np.ones(2, np.float32), np.full(2, 0.5, np.float32), np.array([0, 1, 0, 0]))
    now = EgoStatus(np.zeros(3), np.array([8.0, 0.1], np.float32), np.array([0.3, 1.7], np.float32), np.eye(4)[0])
    ai = AgentInput([past, now], [], [])
    hidden = curve_reliance.without_lateral_acceleration(ai)
    assert hidden.ego_statuses[-1].ego_acceleration.tolist() == [np.float32(0.3), 0.0]
    assert hidden.ego_statuses[-1].ego_acceleration.dtype == np.float32
    assert np.array_equal(hidden.ego_statuses[-1].ego_velocity, now.ego_velocity)
    assert hidden.ego_statuses[0] is past and ai.ego_statuses[-1].ego_acceleration[1] == np.float32(1.7)


def test_reliance_measures_the_share_of_the_offset_that_comes_from_the_acceleration():
    human = np.array([4.0, -6.0, 2.0])
    r = curve_reliance.reliance(human.copy(), np.zeros(3), human)  # follows the human, only through a_y
    assert (r.slope_on_human, r.abs_error, r.share_from_ay, r.abs_y_without_ay) == (1.0, 0.0, 1.0, 0.0)
    r = curve_reliance.reliance(0.5 * human, 0.5 * human, human)  # half way round, none of it from a_y
    assert (r.slope_on_human, r.share_from_ay, r.abs_y) == (0.5, 0.0, 2.0)


def test_one_loader_reads_every_sensor_any_agent_needs():
    merged = curve_reliance.merged_sensors(
        [SensorConfig(), SensorConfig(cam_f0=(3,), lidar_pc=(3,)), SensorConfig(cam_f0=(2,), cam_b0=True)]
    )
    assert (merged.cam_f0, merged.lidar_pc, merged.cam_b0, merged.cam_l0) == ((2, 3), (3,), True, False)
