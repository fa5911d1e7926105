"""Camera and LiDAR rigs of the synthetic ego, with NAVSIM's camera names and nuPlan-like geometry."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prodrive.datatypes.enums import CAMERA_NAMES

# (x, y, z) [m] in the rear-axle frame and yaw [deg] of each camera's optical axis (F0 front ... B0 back).
_CAMERA_POSES: dict[str, tuple[float, float, float, float]] = {
    "CAM_F0": (1.72, 0.00, 1.53, 0.0),
    "CAM_L0": (1.59, 0.51, 1.53, 55.0),
    "CAM_L1": (1.05, 0.92, 1.55, 90.0),
    "CAM_L2": (-0.15, 0.90, 1.55, 145.0),
    "CAM_R0": (1.59, -0.51, 1.53, -55.0),
    "CAM_R1": (1.05, -0.92, 1.55, -90.0),
    "CAM_R2": (-0.15, -0.90, 1.55, -145.0),
    "CAM_B0": (-0.95, 0.00, 1.60, 180.0),
}
NUPLAN_FOCAL_PX = 1545.0  # [px] at 1920 x 1080 (~64 deg horizontal field of view)
NUPLAN_WIDTH = 1920


@dataclass(frozen=True)
class CameraCalibration:
    """One camera: ``rotation`` maps camera (OpenCV optical) axes to the ego frame; ``translation`` its position."""

    name: str
    rotation: np.ndarray  # (3, 3) sensor2lidar_rotation
    translation: np.ndarray  # (3,) sensor2lidar_translation [m]
    intrinsics: np.ndarray  # (3, 3) [px]
    distortion: np.ndarray  # (5,)
    width: int
    height: int

    def ego_to_camera(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) ego-frame points to camera coordinates: p_cam = R^T (p - t)."""
        return (points - self.translation) @ self.rotation


def camera_rotation(yaw: float, pitch: float = 0.0) -> np.ndarray:
    """Camera-to-ego rotation for a camera looking along ``yaw`` (pitch > 0 looks down) [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    fwd = np.array([c * np.cos(pitch), s * np.cos(pitch), -np.sin(pitch)])
    right = np.array([s, -c, 0.0])
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd], axis=1)


def build_camera_rig(width: int, height: int) -> dict[str, CameraCalibration]:
    """The eight cameras at ``width`` x ``height`` px; intrinsics scale with width from nuPlan's 1920 px."""
    f = NUPLAN_FOCAL_PX * width / NUPLAN_WIDTH
    K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
    rig = {}
    for name in CAMERA_NAMES:
        x, y, z, yaw = _CAMERA_POSES[name]
        rig[name] = CameraCalibration(
            name=name,
            rotation=camera_rotation(np.deg2rad(yaw)),
            translation=np.array([x, y, z]),
            intrinsics=K.copy(),
            distortion=np.array([-0.356, 0.172, -0.00031, 0.00019, -0.05]),
            width=width,
            height=height,
        )
    return rig


@dataclass(frozen=True)
class LidarConfig:
    """A spinning multi-beam LiDAR on the roof (merged-cloud lidar id 0 = top)."""

    position: tuple[float, float, float] = (1.5, 0.0, 1.95)  # [m] rear-axle frame
    num_beams: int = 32
    num_azimuths: int = 450
    min_elevation_deg: float = -25.0
    max_elevation_deg: float = 10.0
    max_range: float = 80.0  # [m]
    range_noise: float = 0.02  # [m] std
