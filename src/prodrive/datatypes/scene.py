"""Frames, scenes and agent inputs (navsim/common/dataclasses.py@v1.1 semantics; built by ``prodrive.data``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from prodrive.datatypes.annotations import Annotations
from prodrive.datatypes.ego import EgoStatus
from prodrive.datatypes.enums import NAVSIM_INTERVAL_LENGTH
from prodrive.datatypes.sensors import Cameras, Lidar
from prodrive.datatypes.trajectory import Trajectory, TrajectorySampling
from prodrive.geometry.se2 import absolute_to_relative_poses


@dataclass(frozen=True)
class SceneMetadata:
    """Identity of a scene, taken from its current frame (index ``num_history_frames - 1``)."""

    log_name: str
    scene_token: str
    map_name: str
    initial_token: str
    num_history_frames: int
    num_future_frames: int


@dataclass(frozen=True)
class Frame:
    """One 2 Hz keyframe of a scene; ``ego_status`` is in the global frame."""

    token: str
    timestamp: int  # [us]
    roadblock_ids: list[str]
    traffic_lights: list[tuple[int, bool]]  # (lane_connector_id, is_red)
    annotations: Annotations
    ego_status: EgoStatus
    lidar: Lidar
    cameras: Cameras


@dataclass(frozen=True)
class AgentInput:
    """What an agent sees: ``num_history_frames`` frames of ego status and sensors (last = current).

    ``ego_statuses[i].ego_pose`` is relative to the current pose, so ``ego_statuses[-1].ego_pose == (0, 0, 0)``.
    """

    ego_statuses: list[EgoStatus]
    cameras: list[Cameras]
    lidars: list[Lidar]


def relative_ego_statuses(statuses: list[EgoStatus]) -> list[EgoStatus]:
    """Express global ego statuses in the frame of the last one (float32 poses, as navsim's AgentInput)."""
    global_poses = np.stack([s.ego_pose for s in statuses]).astype(np.float64)  # (Th, 3) global
    local = absolute_to_relative_poses(global_poses[-1], global_poses).astype(np.float32)  # (Th, 3) current frame
    return [
        EgoStatus(
            ego_pose=local[i],
            ego_velocity=s.ego_velocity,
            ego_acceleration=s.ego_acceleration,
            driving_command=s.driving_command,
            in_global_frame=False,
        )
        for i, s in enumerate(statuses)
    ]


@dataclass(frozen=True)
class Scene:
    """A window of ``num_history_frames + num_future_frames`` frames with its map.

    Attributes:
        scene_metadata: identity of the scene.
        map_api: the map of ``scene_metadata.map_name`` (a ``prodrive.maps.MapAPI``), or None.
        frames: all frames, global ego poses; ``frames[num_history_frames - 1]`` is the current frame.
    """

    scene_metadata: SceneMetadata
    map_api: Any
    frames: list[Frame]

    @property
    def current_frame_idx(self) -> int:
        return self.scene_metadata.num_history_frames - 1

    @property
    def current_frame(self) -> Frame:
        return self.frames[self.current_frame_idx]

    def get_future_trajectory(self, num_trajectory_frames: int | None = None) -> Trajectory:
        """Future rear-axle poses (t = 0.5 s ...) in the current frame; default ``num_future_frames`` poses."""
        n = self.scene_metadata.num_future_frames if num_trajectory_frames is None else num_trajectory_frames
        start = self.current_frame_idx
        if n <= 0 or start + n >= len(self.frames):
            raise ValueError(f"scene {self.scene_metadata.initial_token} has no {n} future frames")
        poses = np.stack([f.ego_status.ego_pose for f in self.frames[start : start + n + 1]])  # (n+1, 3) global
        local = absolute_to_relative_poses(poses[0], poses[1:])  # (n, 3) current rear-axle frame
        return Trajectory(local, TrajectorySampling(num_poses=n, interval_length=NAVSIM_INTERVAL_LENGTH))

    def get_history_trajectory(self, num_trajectory_frames: int | None = None) -> Trajectory:
        """The first ``n`` frames' poses relative to frame ``n - 1`` (the current frame by default)."""
        n = self.scene_metadata.num_history_frames if num_trajectory_frames is None else num_trajectory_frames
        poses = np.stack([f.ego_status.ego_pose for f in self.frames[:n]])
        local = absolute_to_relative_poses(poses[n - 1], poses)
        return Trajectory(local, TrajectorySampling(num_poses=n, interval_length=NAVSIM_INTERVAL_LENGTH))

    def get_agent_input(self) -> AgentInput:
        """The agent's view of this scene (history frames only, no annotations, no map)."""
        hist = self.frames[: self.scene_metadata.num_history_frames]
        return AgentInput(
            ego_statuses=relative_ego_statuses([f.ego_status for f in hist]),
            cameras=[f.cameras for f in hist],
            lidars=[f.lidar for f in hist],
        )
