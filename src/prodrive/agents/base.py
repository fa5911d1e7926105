"""The agent interface (navsim/agents/abstract_agent.py@v1.1 semantics, without the devkit)."""

from __future__ import annotations

from abc import ABC, abstractmethod

from prodrive.datatypes.scene import AgentInput, Scene
from prodrive.datatypes.sensors import SensorConfig
from prodrive.datatypes.trajectory import Trajectory


class AbstractAgent(ABC):
    """An agent maps an :class:`AgentInput` to a :class:`Trajectory` (8 poses x 0.5 s, current rear-axle frame).

    Privileged agents set ``requires_scene`` (they also get the :class:`Scene`) or ``requires_metric_cache``
    (they also get the scene's metric cache block). Learned agents additionally implement feature/target builders
    and ``forward``.
    """

    requires_scene: bool = False
    requires_metric_cache: bool = False
    requires_map: bool = False  # with requires_scene: the scene comes with its map (set at the latest in initialize)

    @abstractmethod
    def name(self) -> str: ...

    def initialize(self) -> None:
        """Called once per worker before inference (load checkpoints here)."""

    @abstractmethod
    def get_sensor_config(self) -> SensorConfig: ...

    @abstractmethod
    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory: ...

    def proposal_outputs(self) -> dict | None:
        """For agents that choose among K proposals (ProDrive): the last ``compute_trajectory`` call's ``proposals``
        (K, 8, 3) ego frame, world-model ``reward`` (K,) and ``ego_score`` logits (K,); ``prodrive eval`` scores them
        for its world-model diagnostics. None for the others."""
        return None
