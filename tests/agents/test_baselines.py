import numpy as np
import pytest

from prodrive.agents import AGENTS, ConstantVelocityAgent, build_agent
from prodrive.datatypes import EgoStatus
from prodrive.datatypes.scene import AgentInput
from prodrive.errors import ConfigError


def test_constant_velocity_drives_straight_at_current_speed():
    st = EgoStatus(
        np.zeros(3, np.float32), np.array([3.0, 4.0], np.float32), np.zeros(2, np.float32), np.array([0, 1, 0, 0])
    )
    traj = ConstantVelocityAgent().compute_trajectory(AgentInput([st] * 4, [None] * 4, [None] * 4))
    np.testing.assert_allclose(traj.poses[:, 0], 5.0 * 0.5 * np.arange(1, 9))
    assert np.all(traj.poses[:, 1:] == 0)


def test_registry_rejects_unknown_agents():
    assert set(AGENTS) >= {"constant_velocity", "human", "pdm_closed"}
    with pytest.raises(ConfigError, match="unknown agent"):
        build_agent("nope")


def _status(v: float, ax: float, ay: float) -> AgentInput:
    st = EgoStatus(
        np.zeros(3, np.float32), np.array([v, 0.0], np.float32), np.array([ax, ay], np.float32), np.array([0, 1, 0, 0])
    )
    return AgentInput([st] * 4, [None] * 4, [None] * 4)


def test_constant_turn_rate_follows_the_circle_that_the_lateral_acceleration_implies():
    v, ay = 10.0, 2.0  # radius v^2 / a_y = 50 m, left
    traj = build_agent("constant_turn_rate").compute_trajectory(_status(v, 0.0, ay))
    radius = v * v / ay
    dist = np.hypot(traj.poses[:, 0], traj.poses[:, 1] - radius)  # from the circle's centre (0, R)
    np.testing.assert_allclose(dist, radius, rtol=1e-4)  # chords of 0.1 s steps: within 1e-4 of the arc
    np.testing.assert_allclose(traj.poses[:, 2], ay / v * 0.5 * np.arange(1, 9), rtol=1e-9)
    assert np.all(traj.poses[:, 1] > 0)


def test_constant_turn_rate_brakes_to_a_stop_and_stays():
    traj = build_agent("constant_turn_rate").compute_trajectory(_status(4.0, -2.0, 0.0))
    # 2 s to stop, 4 m travelled (v^2 / 2a), then at rest
    np.testing.assert_allclose(traj.poses[3:, 0], traj.poses[3, 0])
    np.testing.assert_allclose(traj.poses[-1, 0], 4.0, atol=1e-9)
    assert np.all(traj.poses[:, 1:] == 0)
