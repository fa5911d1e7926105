"""ProDrive's rollout for one scene (the paper's qualitative figure): the front camera with the driven plan, the BEV
now (ground truth and M_0), and the world model's future BEV after each iteration beside the ground truth 4 s ahead."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from prodrive.viz.figure import save_figure  # noqa: E402

#: background, road, walkway, centreline, static object, vehicle, pedestrian, ego (TransFuser's 7 + the ego box)
BEV_CMAP = ListedColormap(["#f4f4f4", "#9a9a9a", "#c9b98f", "#ffffff", "#6a3d9a", "#1f78b4", "#e31a1c", "#33a02c"])


def _project(poses: np.ndarray, cam) -> np.ndarray:
    """(T, 3) ego-frame poses on the ground -> (M, 2) pixels in front of the camera (OpenCV optical axes)."""
    pts = np.concatenate([poses[:, :2], np.zeros((len(poses), 1))], 1)
    p_cam = (pts - cam.sensor2lidar_translation) @ cam.sensor2lidar_rotation  # R^T (p - t) for row vectors
    front = p_cam[:, 2] > 0.5
    uv = (cam.intrinsics @ p_cam[front].T).T
    return uv[:, :2] / uv[:, 2:3]


def _bev(ax, classes: np.ndarray, title: str) -> None:
    """(H, W) classes, H rows forward from the ego (drawn upwards), W columns across (left on the left)."""
    ax.imshow(classes[::-1], cmap=BEV_CMAP, vmin=0, vmax=7, interpolation="nearest")
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])


def save_rollout(agent, loader, token: str, path: str | Path) -> Path:
    """Run a ProDrive agent on one scene and draw its rollout (see the module docstring); returns the file.

    Args:
        agent: a :class:`~prodrive.agents.prodrive_agent.ProDriveAgent`. loader: a SceneLoader with the agent's sensor
            config and the maps (the ground-truth BEV needs them).
    """
    import torch

    from prodrive.maps.raster import bev_raster_config
    from prodrive.training.targets import bev_semantic_target, future_bev_target

    agent_input = loader.get_agent_input_from_token(token)
    scene = loader.get_scene_from_token(token)
    out = agent.plan(agent_input)
    model = agent.model
    cfg = model.cfg
    if not cfg.world_model:
        raise ValueError(f"{agent.checkpoint}: a w/o WM model has no world-model rollout to draw")
    with torch.no_grad():
        futures = [f.argmax(1)[0].numpy() for f in model.decode_iterations(out, out.selected)]
    raster = bev_raster_config(cfg.bev_map_hw)
    gt_now = bev_semantic_target(scene, raster).numpy()
    gt_fut = future_bev_target(scene, raster, cfg.num_poses).numpy()
    pred_now = out.bev_current.argmax(1)[0].numpy()
    plan = out.trajectory[0].double().numpy()
    gt_plan = np.asarray(scene.get_future_trajectory(cfg.num_poses).poses)
    n = len(futures)
    fig, axes = plt.subplots(
        1, 4 + n, figsize=(3.2 * (4 + n), 3.4), gridspec_kw={"width_ratios": [2.2] + [1] * (3 + n)}
    )
    cam = agent_input.cameras[-1].cam_f0
    axes[0].imshow(cam.image)
    for poses, color, label in ((gt_plan, "#ffd700", "log"), (plan, "#00e0ff", "plan")):
        uv = _project(poses, cam)
        if len(uv):
            axes[0].plot(uv[:, 0], uv[:, 1], "o-", color=color, ms=3, lw=2, label=label)
    axes[0].set_xlim(0, cam.image.shape[1])
    axes[0].set_ylim(cam.image.shape[0], 0)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[0].set_title(f"{token}: front camera, driven proposal {int(out.selected[0])}", fontsize=8)
    axes[0].axis("off")
    _bev(axes[1], gt_now, "BEV now: ground truth")
    _bev(axes[2], pred_now, "BEV now: M_0")
    for i, f in enumerate(futures):
        _bev(axes[3 + i], f, f"world model, iteration {i + 1}")
    _bev(axes[3 + n], gt_fut, f"ground truth, +{cfg.num_poses * 0.5:.0f} s")
    fig.tight_layout()
    return save_figure(fig, path)
