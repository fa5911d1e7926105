"""Ego status as NAVSIM stores it per frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EgoStatus:
    """Ego state of one frame.

    Attributes:
        ego_pose: (3,) x, y [m], heading [rad]; rear axle; global (float64) in Scene frames,
            relative to the current pose (float32) in AgentInput.
        ego_velocity: (2,) float32 vx, vy [m/s]; ego frame.
        ego_acceleration: (2,) float32 ax, ay [m/s^2]; ego frame.
        driving_command: (4,) int one-hot (left, straight, right, unknown).
        in_global_frame: whether ``ego_pose`` is global.
    """

    ego_pose: np.ndarray
    ego_velocity: np.ndarray
    ego_acceleration: np.ndarray
    driving_command: np.ndarray
    in_global_frame: bool = False
