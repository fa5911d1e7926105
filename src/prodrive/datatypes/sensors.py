"""Cameras, LiDAR and the sensor configuration that says which of them to load."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from prodrive.datatypes.enums import CAMERA_NAMES


@dataclass(frozen=True)
class Camera:
    """One camera of one frame; every field is None when the camera was not loaded.

    Attributes:
        image: (H, W, 3) uint8 RGB.
        sensor2lidar_rotation: (3, 3) camera-to-ego rotation (OpenCV optical axes: x right, y down, z forward).
        sensor2lidar_translation: (3,) camera position in the ego rear-axle frame [m].
        intrinsics: (3, 3) pinhole K [px].
        distortion: (5,) k1, k2, p1, p2, k3 (never applied).
    """

    image: np.ndarray | None = None
    sensor2lidar_rotation: np.ndarray | None = None
    sensor2lidar_translation: np.ndarray | None = None
    intrinsics: np.ndarray | None = None
    distortion: np.ndarray | None = None


@dataclass(frozen=True)
class Cameras:
    """The eight NAVSIM cameras of one frame."""

    cam_f0: Camera
    cam_l0: Camera
    cam_l1: Camera
    cam_l2: Camera
    cam_r0: Camera
    cam_r1: Camera
    cam_r2: Camera
    cam_b0: Camera

    def __getitem__(self, name: str) -> Camera:
        return getattr(self, name.lower())

    def items(self) -> list[tuple[str, Camera]]:
        return [(f.name, getattr(self, f.name)) for f in fields(self)]


@dataclass(frozen=True)
class Lidar:
    """Merged point cloud of one frame.

    Attributes:
        lidar_pc: (6, N) float32 rows x, y, z [m] (ego frame), intensity, ring, lidar id (``LidarIndex``), or None.
    """

    lidar_pc: np.ndarray | None = None


SENSOR_NAMES: tuple[str, ...] = tuple(c.lower() for c in CAMERA_NAMES) + ("lidar_pc",)


@dataclass(frozen=True)
class SensorConfig:
    """Which sensors to load: per sensor ``True`` (all frames), ``False`` (none) or a tuple of frame indices.

    Frame indices count inside the loaded frame list (a Scene's includes future frames, 0..13).
    """

    cam_f0: bool | tuple[int, ...] = False
    cam_l0: bool | tuple[int, ...] = False
    cam_l1: bool | tuple[int, ...] = False
    cam_l2: bool | tuple[int, ...] = False
    cam_r0: bool | tuple[int, ...] = False
    cam_r1: bool | tuple[int, ...] = False
    cam_r2: bool | tuple[int, ...] = False
    cam_b0: bool | tuple[int, ...] = False
    lidar_pc: bool | tuple[int, ...] = False

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, list):
                object.__setattr__(self, f.name, tuple(int(i) for i in v))
            elif not isinstance(v, (bool, tuple)):
                raise TypeError(f"SensorConfig.{f.name} must be bool or a list of frame indices, got {v!r}")

    def get_sensors_at_iteration(self, iteration: int) -> list[str]:
        """Names of the sensors requested for frame ``iteration``."""
        out = []
        for f in fields(self):
            v = getattr(self, f.name)
            if v is True or (isinstance(v, tuple) and iteration in v):
                out.append(f.name)
        return out

    @classmethod
    def build_all_sensors(cls, include: bool | list[int] = True) -> "SensorConfig":
        value = include if isinstance(include, bool) else tuple(include)
        return cls(**{name: value for name in SENSOR_NAMES})

    @classmethod
    def build_no_sensors(cls) -> "SensorConfig":
        return cls()

    @classmethod
    def from_names(cls, names: list[str], include: bool | list[int] = True) -> "SensorConfig":
        unknown = sorted(set(n.lower() for n in names) - set(SENSOR_NAMES))
        if unknown:
            raise ValueError(f"unknown sensor names {unknown}; known: {list(SENSOR_NAMES)}")
        value = include if isinstance(include, bool) else tuple(include)
        return cls(**{n.lower(): value for n in names})
