"""Target builders with navsim's TransFuser conventions: trajectory, agent boxes, BEV semantic map (docs/data.md)."""

from __future__ import annotations

import numpy as np
import torch

from prodrive.datatypes.enums import BoxIndex
from prodrive.datatypes.scene import Scene
from prodrive.maps.raster import BEVRasterConfig, bev_semantic_map


def trajectory_target(scene: Scene, num_poses: int = 8) -> torch.Tensor:
    """(T, 3) future rear-axle poses in the current frame."""
    return torch.as_tensor(scene.get_future_trajectory(num_poses).poses, dtype=torch.float32)


def agent_targets(scene: Scene, num_boxes: int = 30, radius: float = 32.0) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, 5) x, y, heading, length, width of the nearest vehicles within +-32 m (ego frame) and (N,) validity."""
    ann = scene.current_frame.annotations
    states = np.zeros((num_boxes, 5), dtype=np.float32)
    labels = np.zeros(num_boxes, dtype=bool)
    b = ann.boxes
    sel = np.array([n == "vehicle" for n in ann.names], dtype=bool)
    if sel.any():
        b = b[sel]
        keep = (np.abs(b[:, BoxIndex.X]) <= radius) & (np.abs(b[:, BoxIndex.Y]) <= radius)
        b = b[keep]
        order = np.argsort(np.hypot(b[:, BoxIndex.X], b[:, BoxIndex.Y]))[:num_boxes]
        b = b[order]
        states[: len(b)] = b[:, [BoxIndex.X, BoxIndex.Y, BoxIndex.HEADING, BoxIndex.LENGTH, BoxIndex.WIDTH]]
        labels[: len(b)] = True
    return torch.from_numpy(states), torch.from_numpy(labels)


def bev_semantic_target(scene: Scene, cfg: BEVRasterConfig = BEVRasterConfig()) -> torch.Tensor:
    """(128, 256) long class ids of the current frame (needs the scene's map)."""
    if scene.map_api is None:
        raise ValueError("the BEV semantic target needs the scene's map (load scenes with maps_root)")
    fr = scene.current_frame
    return torch.from_numpy(
        bev_semantic_map(scene.map_api, fr.ego_status.ego_pose, fr.annotations.boxes, fr.annotations.names, cfg)
    )


def future_bev_target(scene: Scene, cfg: BEVRasterConfig = BEVRasterConfig(), num_poses: int = 8) -> torch.Tensor:
    """(128, 256) classes of the scene ``num_poses`` x 0.5 s ahead, drawn in the *current* frame (WoTE M_f target).

    The future frame's boxes are moved into the current frame with the GT ego pose of that waypoint; the map layers
    are rasterised at the current pose. The ego box of a proposal is drawn later, at train time (docs/model.md).
    """
    if scene.map_api is None:
        raise ValueError("the future BEV target needs the scene's map (load scenes with maps_root)")
    from prodrive.geometry.se2 import relative_to_absolute_poses

    idx = scene.current_frame_idx + num_poses
    if idx >= len(scene.frames):
        raise ValueError(f"scene {scene.scene_metadata.initial_token} has no frame {num_poses} steps ahead")
    future = scene.frames[idx].annotations
    wp = scene.get_future_trajectory(num_poses).poses[num_poses - 1]  # (3,) future ego pose in the current frame
    boxes = np.asarray(future.boxes, dtype=np.float64).copy()
    if len(boxes):
        poses = relative_to_absolute_poses(wp, boxes[:, [BoxIndex.X, BoxIndex.Y, BoxIndex.HEADING]])
        boxes[:, BoxIndex.X], boxes[:, BoxIndex.Y], boxes[:, BoxIndex.HEADING] = poses[:, 0], poses[:, 1], poses[:, 2]
    fr = scene.current_frame
    return torch.from_numpy(bev_semantic_map(scene.map_api, fr.ego_status.ego_pose, boxes, list(future.names), cfg))
