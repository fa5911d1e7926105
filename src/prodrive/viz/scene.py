"""A scene picture: BEV (map, agents, ego, human future) beside the 8 camera images of the current frame."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from prodrive.datatypes.scene import Scene  # noqa: E402
from prodrive.viz.bev import add_boxes, add_ego, add_lidar, add_map, add_trajectory, setup_bev_ax  # noqa: E402

# navsim plot_cameras_frame layout: L0 F0 R0 / L1 BEV R1 / L2 B0 R2
CAMERA_GRID = {
    (0, 0): "cam_l0",
    (0, 1): "cam_f0",
    (0, 2): "cam_r0",
    (1, 0): "cam_l1",
    (1, 2): "cam_r1",
    (2, 0): "cam_l2",
    (2, 1): "cam_b0",
    (2, 2): "cam_r2",
}


def plot_bev(
    ax, scene: Scene, frame_idx: int | None = None, radius: float = 32.0, future: bool = True, lidar: bool = False
) -> None:
    """BEV of one frame of ``scene`` into ``ax``."""
    idx = scene.current_frame_idx if frame_idx is None else frame_idx
    frame = scene.frames[idx]
    setup_bev_ax(ax, radius)
    if scene.map_api is not None:
        add_map(ax, scene.map_api, frame.ego_status.ego_pose, radius)
    if lidar and frame.lidar.lidar_pc is not None:
        add_lidar(ax, frame.lidar.lidar_pc, radius)
    add_boxes(ax, frame.annotations.boxes, frame.annotations.names)
    add_ego(ax)
    if future and idx == scene.current_frame_idx:
        add_trajectory(
            ax, scene.get_future_trajectory(min(8, scene.scene_metadata.num_future_frames)).poses, "#2ca02c", "human"
        )


def plot_scene(scene: Scene, title: str | None = None, frame_idx: int | None = None) -> Figure:
    """3x3 grid: cameras around a BEV (navsim's ``plot_cameras_frame`` layout)."""
    idx = scene.current_frame_idx if frame_idx is None else frame_idx
    frame = scene.frames[idx]
    fig, axes = plt.subplots(3, 3, figsize=(15, 8.5), gridspec_kw={"wspace": 0.02, "hspace": 0.08})
    for (r, c), name in CAMERA_GRID.items():
        ax = axes[r, c]
        img = frame.cameras[name].image
        if img is not None:
            ax.imshow(img)
        else:
            ax.text(0.5, 0.5, f"{name}: not loaded", ha="center", va="center", transform=ax.transAxes)
        ax.set_title(name.upper(), fontsize=8)
        ax.axis("off")
    plot_bev(axes[1, 1], scene, idx, lidar=True)
    fig.suptitle(title or f"{scene.scene_metadata.log_name}  token {scene.scene_metadata.initial_token}", fontsize=10)
    return fig


def save_scene_png(scene: Scene, out: str | Path, title: str | None = None, dpi: int = 90) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plot_scene(scene, title)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out
