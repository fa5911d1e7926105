"""Feature builders with navsim's TransFuser / EgoStatusMLP conventions (docs/data.md).

Camera crops are expressed as fractions of the image so they mean the same at the real 1920x1080 and at the synthetic
resolution: 28/1080 of the height top and bottom, and 416/1920 of the width on each side of the L0 / R0 images.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from prodrive.datatypes.enums import LidarIndex
from prodrive.datatypes.scene import AgentInput
from prodrive.models.status import hidden_entries

CROP_TOP = 28 / 1080
CROP_SIDE = 416 / 1920


@dataclass(frozen=True)
class TransfuserFeatureConfig:
    """Sizes of TransFuser's inputs (defaults as navsim's ``TransfuserConfig``)."""

    camera_width: int = 1024  # [px] after resizing the L0 | F0 | R0 strip
    camera_height: int = 256  # [px]
    lidar_pixels: int = 256  # raster cells per side
    lidar_range: float = 32.0  # [m] half extent
    lidar_split_height: float = 0.2  # [m] points at or below are ground
    max_height_lidar: float = 100.0  # [m]
    hist_max_per_pixel: int = 5


def camera_feature(agent_input: AgentInput, cfg: TransfuserFeatureConfig = TransfuserFeatureConfig()) -> torch.Tensor:
    """(3, H, W) float32 in [0, 1]: current L0 | F0 | R0 cropped, concatenated, resized (no ImageNet normalisation)."""
    cams = agent_input.cameras[-1]
    imgs = []
    for name in ("cam_l0", "cam_f0", "cam_r0"):
        img = cams[name].image
        if img is None:
            raise ValueError(f"camera_feature needs {name} of the current frame (request it in the sensor config)")
        h, w = img.shape[:2]
        top = int(round(CROP_TOP * h))
        side = int(round(CROP_SIDE * w)) if name != "cam_f0" else 0
        imgs.append(img[top : h - top, side : w - side])
    strip = np.concatenate(imgs, axis=1)
    resized = cv2.resize(strip, (cfg.camera_width, cfg.camera_height))
    return torch.from_numpy(resized).permute(2, 0, 1).float() / 255.0


def lidar_feature(agent_input: AgentInput, cfg: TransfuserFeatureConfig = TransfuserFeatureConfig()) -> torch.Tensor:
    """(1, P, P) float32: histogram of above-ground points over +-32 m, rows = x bins, cols = y bins, clipped and
    scaled.
    """
    pc = agent_input.lidars[-1].lidar_pc
    if pc is None:
        raise ValueError("lidar_feature needs the current frame's lidar_pc (request it in the sensor config)")
    xyz = pc[[LidarIndex.X, LidarIndex.Y, LidarIndex.Z]].T
    xyz = xyz[xyz[:, 2] < cfg.max_height_lidar]
    above = xyz[xyz[:, 2] > cfg.lidar_split_height]
    edges = np.linspace(-cfg.lidar_range, cfg.lidar_range, cfg.lidar_pixels + 1)
    hist = np.histogramdd(above[:, :2], bins=(edges, edges))[0]
    hist = np.minimum(hist, cfg.hist_max_per_pixel) / cfg.hist_max_per_pixel
    return torch.from_numpy(hist).float()[None]


_ACCEL = hidden_entries("transfuser", "no_acceleration")
TRANSFUSER_STATUS_ACCEL = slice(_ACCEL[0], _ACCEL[-1] + 1)  # TransFuser's (8,) status: acceleration [m/s^2], ego frame


def status_feature(agent_input: AgentInput, order: str = "transfuser") -> torch.Tensor:
    """(8,) float32 ego status: TransFuser ``[command(4), velocity(2), acceleration(2)]``, EgoStatusMLP ``[v, a,
    command]``.
    """
    st = agent_input.ego_statuses[-1]
    cmd = torch.as_tensor(np.asarray(st.driving_command), dtype=torch.float32)
    v = torch.as_tensor(np.asarray(st.ego_velocity), dtype=torch.float32)
    a = torch.as_tensor(np.asarray(st.ego_acceleration), dtype=torch.float32)
    if order == "transfuser":
        return torch.cat([cmd, v, a])
    if order == "ego_mlp":
        return torch.cat([v, a, cmd])
    raise ValueError(f"order must be 'transfuser' or 'ego_mlp', got {order!r}")


def ego_camera_features(
    agent_input: AgentInput, cameras: tuple[str, ...], image_hw: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """The Ego Module's multi-view input (docs/model.md: iPad's b0, f0, l0, r0 of the current frame).

    Each image is resized to ``image_hw`` (H, W); ``lidar2img`` = scaled intrinsics x (ego -> camera), so projections
    are normalised by the resized size and work at 1920x1080 and at the synthetic resolution alike.

    Returns:
        images (C, 3, H, W) uint8 RGB; lidar2img (C, 4, 4) float32 (ego rear-axle frame -> pixels of the resized image).
    """
    cams = agent_input.cameras[-1]
    imgs, mats = [], []
    for name in cameras:
        cam = cams[name]
        if cam.image is None or cam.intrinsics is None:
            raise ValueError(f"ego_camera_features needs {name} (image and calibration) of the current frame")
        h, w = cam.image.shape[:2]
        imgs.append(cv2.resize(cam.image, (image_hw[1], image_hw[0]), interpolation=cv2.INTER_AREA))
        k = np.eye(4)
        k[:3, :3] = np.diag([image_hw[1] / w, image_hw[0] / h, 1.0]) @ np.asarray(cam.intrinsics, dtype=np.float64)
        rot = np.asarray(cam.sensor2lidar_rotation, dtype=np.float64)
        ego2cam = np.eye(4)
        ego2cam[:3, :3] = rot.T
        ego2cam[:3, 3] = -rot.T @ np.asarray(cam.sensor2lidar_translation, dtype=np.float64)
        mats.append(k @ ego2cam)
    images = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).contiguous()
    return images, torch.as_tensor(np.stack(mats), dtype=torch.float32)


def planner_status_feature(agent_input: AgentInput) -> torch.Tensor:
    """(11,) iPad's ego status: pose (0, 0, 0 in the current frame), velocity (2), acceleration (2), command (4)."""
    return torch.cat([torch.zeros(3), status_feature(agent_input, "ego_mlp")])


def model_inputs(
    agent_input: AgentInput, cameras: tuple[str, ...], ego_image_hw: tuple[int, int], tf: TransfuserFeatureConfig
) -> dict[str, np.ndarray]:
    """Every input of ProDrive / TransFuser / LTF in its storage dtype (what the training cache holds).

    Images are uint8, the LiDAR raster float16; :func:`inputs_to_tensors` turns them into the model's tensors, so
    training (from the cache) and driving (from an AgentInput) see bit-identical inputs.
    """
    images, lidar2img = ego_camera_features(agent_input, cameras, ego_image_hw)
    return {
        "ego_images": images.numpy(),  # (C, 3, H, W) uint8
        "lidar2img": lidar2img.numpy(),  # (C, 4, 4) float32
        "ego_status": planner_status_feature(agent_input).numpy(),  # (11,)
        **env_inputs(agent_input, tf),
    }


def env_inputs(agent_input: AgentInput, tf: TransfuserFeatureConfig) -> dict[str, np.ndarray]:
    """TransFuser's inputs (the Environment Module's) in their storage dtypes."""
    return {
        "env_status": status_feature(agent_input, "transfuser").numpy(),  # (8,)
        "env_image": (camera_feature(agent_input, tf) * 255.0).round().to(torch.uint8).numpy(),  # (3, h, w) uint8
        "lidar": lidar_feature(agent_input, tf).numpy().astype(np.float16),  # (1, P, P)
    }


INPUT_KEYS = ("ego_images", "lidar2img", "ego_status", "env_status", "env_image", "lidar")


def inputs_to_tensors(arrays: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """Storage arrays of :func:`model_inputs` / :func:`env_inputs` -> float32 tensors (images scaled to [0, 1])."""
    out = {}
    for k in INPUT_KEYS:
        if k in arrays:
            t = torch.from_numpy(np.asarray(arrays[k]).astype(np.float32))
            out[k] = t / 255.0 if k in ("ego_images", "env_image") else t
    return out
