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
