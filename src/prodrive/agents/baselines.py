"""Rule-based and privileged baselines (navsim constant_velocity_agent.py and human_agent.py; PDM-Closed)."""

from __future__ import annotations

import numpy as np

from prodrive.agents.base import AbstractAgent
from prodrive.agents.checkpoint import read_checkpoint
from prodrive.datatypes.scene import AgentInput, Scene
from prodrive.datatypes.sensors import SensorConfig
from prodrive.datatypes.trajectory import Trajectory, TrajectorySampling
from prodrive.geometry.se2 import absolute_to_relative_poses

SAMPLING = TrajectorySampling(time_horizon=4.0, interval_length=0.5)


class ConstantVelocityAgent(AbstractAgent):
    """Drives straight along the current heading at the current speed."""

    def name(self) -> str:
        return "constant_velocity"

    def get_sensor_config(self) -> SensorConfig:
        return SensorConfig.build_no_sensors()

    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory:
        speed = float(np.linalg.norm(agent_input.ego_statuses[-1].ego_velocity))
        t = SAMPLING.interval_length * np.arange(1, SAMPLING.num_poses + 1)
        return Trajectory(np.stack([speed * t, np.zeros_like(t), np.zeros_like(t)], axis=1), SAMPLING)


class ConstantTurnRateAgent(AbstractAgent):
    """Extrapolates the current ego status alone, without learning: the yaw rate ``a_y / v`` and the longitudinal
    acceleration ``a_x`` held for 4 s (CTRA; the speed stops at 0, and below 0.5 m/s the turn rate is 0).

    Not a navsim agent: a diagnostic of how much of the plan the status EgoStatusMLP reads already carries
    (docs/benchmarks.md, "What the ego status carries"). Integrated at 10 Hz, every 5th pose returned.
    """

    def name(self) -> str:
        return "constant_turn_rate"

    def get_sensor_config(self) -> SensorConfig:
        return SensorConfig.build_no_sensors()

    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory:
        st = agent_input.ego_statuses[-1]
        v = float(np.linalg.norm(st.ego_velocity))  # [m/s]
        ax, ay = (float(c) for c in st.ego_acceleration)  # [m/s^2] ego frame
        yaw_rate = ay / v if v > 0.5 else 0.0  # [rad/s]
        dt, sub = 0.1, 5
        x = y = h = 0.0
        poses = []
        for k in range(SAMPLING.num_poses * sub):  # midpoint heading, mean speed: exact on a circle at constant v
            v_next = max(0.0, v + ax * dt)
            h_mid = h + 0.5 * yaw_rate * dt
            x, y = x + 0.5 * (v + v_next) * np.cos(h_mid) * dt, y + 0.5 * (v + v_next) * np.sin(h_mid) * dt
            h, v = h + yaw_rate * dt, v_next
            if k % sub == sub - 1:
                poses.append((x, y, h))
        return Trajectory(np.asarray(poses), SAMPLING)  # (8, 3) x, y [m], heading [rad]; ego frame


class HumanAgent(AbstractAgent):
    """Replays the logged future (privileged: needs the scene)."""

    requires_scene = True

    def name(self) -> str:
        return "human"

    def get_sensor_config(self) -> SensorConfig:
        return SensorConfig.build_no_sensors()

    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory:
        if scene is None:
            raise ValueError("the human agent needs the scene")
        return scene.get_future_trajectory(SAMPLING.num_poses)


class PDMClosedAgent(AbstractAgent):
    """Returns the cached PDM-Closed trajectory at 0.5 s steps in the ego frame (privileged: reads the metric cache)."""

    requires_metric_cache = True

    def name(self) -> str:
        return "pdm_closed"

    def get_sensor_config(self) -> SensorConfig:
        return SensorConfig.build_no_sensors()

    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory:
        if metric_cache is None:
            raise ValueError("the PDM-Closed agent needs the metric cache")
        ref = np.asarray(metric_cache["pdm_closed_states_10hz"], dtype=np.float64)[:, :3]  # (41, 3) global, 10 Hz
        ego = np.asarray(metric_cache["ego_state_array"], dtype=np.float64)[:3]
        return Trajectory(absolute_to_relative_poses(ego, ref[5::5]), SAMPLING)


class EgoStatusMLPAgent(AbstractAgent):
    """navsim's EgoStatusMLP: status ``[v, a, command]`` -> 8 poses; loads a prodrive checkpoint (weights only)."""

    def __init__(self, checkpoint: str | None = None, hidden_dim: int = 512) -> None:
        self.checkpoint = checkpoint
        self.hidden_dim = hidden_dim
        self.model = None

    def name(self) -> str:
        return "ego_status_mlp"

    def get_sensor_config(self) -> SensorConfig:
        return SensorConfig.build_no_sensors()

    def initialize(self) -> None:

        from prodrive.models.ego_mlp import EgoMLPConfig, EgoStatusMLP

        if self.checkpoint is None:
            raise ValueError("the ego_status_mlp agent needs --checkpoint (train one with prodrive train)")
        ckpt = read_checkpoint(self.checkpoint, self.name())
        hp = ckpt.get("hyper_parameters", {})
        hidden = int(hp.get("hidden_dim", self.hidden_dim))
        self.model = EgoStatusMLP(EgoMLPConfig(hidden_dim=hidden, status_inputs=hp.get("status_inputs", "full")))
        self.model.load_state_dict({k.removeprefix("model."): v for k, v in ckpt["state_dict"].items()})
        self.model.eval()

    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory:
        import torch

        from prodrive.agents.features import status_feature

        if self.model is None:
            self.initialize()
        with torch.no_grad():
            poses = self.model(status_feature(agent_input, "ego_mlp")[None])[0].double().numpy()
        return Trajectory(poses, SAMPLING)
