"""Bird's-eye-view drawing: map layers, boxes with headings, ego and trajectories (navsim's BEV conventions).

Axes follow navsim/visualization: horizontal = ego y (inverted, so left is left), vertical = ego x (forward up).
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon as MplPolygon

from prodrive.datatypes.enums import BoxIndex
from prodrive.datatypes.vehicle import PACIFICA
from prodrive.geometry.boxes import box_corners
from prodrive.geometry.se2 import transform_points_to_frame
from prodrive.maps.api import MapAPI
from prodrive.maps.schema import SemanticMapLayer

MAP_STYLE = {
    SemanticMapLayer.LANE: ("#e0e0e0", "#a0a0a0"),
    SemanticMapLayer.INTERSECTION: ("#d0d0d0", "#a0a0a0"),
    SemanticMapLayer.WALKWAYS: ("#e8dcc0", "#c8b890"),
    SemanticMapLayer.CARPARK_AREA: ("#f0e6a0", "#c8b860"),
    SemanticMapLayer.CROSSWALK: ("#ffffff", "#888888"),
    SemanticMapLayer.STOP_LINE: ("#ff9090", "#d04040"),
}
AGENT_STYLE = {
    "vehicle": "#1f77b4",
    "pedestrian": "#d62728",
    "bicycle": "#9467bd",
    "traffic_cone": "#ff7f0e",
    "barrier": "#8c564b",
    "czone_sign": "#e377c2",
    "generic_object": "#7f7f7f",
}
EGO_COLOR = "#2ca02c"


def _xy_to_plot(xy: np.ndarray) -> np.ndarray:
    """Ego-frame (x, y) to plot (horizontal, vertical) = (y, x); the horizontal axis is inverted by the caller."""
    return np.stack([xy[..., 1], xy[..., 0]], axis=-1)


def setup_bev_ax(ax: Axes, radius: float = 32.0) -> None:
    ax.set_xlim(radius, -radius)
    ax.set_ylim(-radius, radius)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def add_map(ax: Axes, map_api: MapAPI, ego_pose: np.ndarray, radius: float = 32.0) -> None:
    """Draw map polygons and lane centrelines around the global rear-axle pose ``ego_pose``."""
    layers = list(MAP_STYLE) + [SemanticMapLayer.LANE_CONNECTOR]
    objs = map_api.get_proximal_map_objects((float(ego_pose[0]), float(ego_pose[1])), radius * 1.5, layers)
    for layer, (face, edge) in MAP_STYLE.items():
        for o in objs[layer]:
            poly = o.polygon if hasattr(o, "polygon") else o
            xy = transform_points_to_frame(ego_pose, np.asarray(poly.exterior.coords)[:, :2])
            ax.add_patch(MplPolygon(_xy_to_plot(xy), closed=True, facecolor=face, edgecolor=edge, lw=0.5, zorder=1))
    for o in objs[SemanticMapLayer.LANE] + objs[SemanticMapLayer.LANE_CONNECTOR]:
        xy = _xy_to_plot(transform_points_to_frame(ego_pose, o.baseline))
        ax.plot(xy[:, 0], xy[:, 1], color="#7090c0", lw=0.6, ls="--", zorder=2)


def add_boxes(ax: Axes, boxes: np.ndarray, names: list[str], alpha: float = 0.9) -> None:
    """Draw (N, 7) ego-frame boxes with a heading tick."""
    boxes = np.asarray(boxes).reshape(-1, 7)
    if not len(boxes):
        return
    corners = box_corners(
        boxes[:, BoxIndex.X],
        boxes[:, BoxIndex.Y],
        boxes[:, BoxIndex.HEADING],
        boxes[:, BoxIndex.LENGTH],
        boxes[:, BoxIndex.WIDTH],
    )
    for c, b, n in zip(corners, boxes, names):
        color = AGENT_STYLE.get(n, "#333333")
        ax.add_patch(
            MplPolygon(_xy_to_plot(c), closed=True, facecolor=color, edgecolor="k", lw=0.6, alpha=alpha, zorder=4)
        )
        tip = b[:2] + 0.5 * b[BoxIndex.LENGTH] * np.array([np.cos(b[BoxIndex.HEADING]), np.sin(b[BoxIndex.HEADING])])
        seg = _xy_to_plot(np.stack([b[:2], tip]))
        ax.plot(seg[:, 0], seg[:, 1], color="k", lw=0.8, zorder=5)


def add_ego(ax: Axes) -> None:
    """The Pacifica footprint at the origin (rear axle)."""
    c = box_corners(PACIFICA.rear_axle_to_center, 0.0, 0.0, PACIFICA.length, PACIFICA.width)
    ax.add_patch(MplPolygon(_xy_to_plot(c), closed=True, facecolor=EGO_COLOR, edgecolor="k", lw=0.8, zorder=6))


def add_trajectory(ax: Axes, poses: np.ndarray, color: str, label: str, marker: str = "o") -> None:
    """Draw (T, 3) ego-frame poses from the origin."""
    xy = _xy_to_plot(np.concatenate([np.zeros((1, 2)), np.asarray(poses)[:, :2]]))
    ax.plot(xy[:, 0], xy[:, 1], color=color, lw=2.0, marker=marker, ms=3, label=label, zorder=7)


def add_lidar(ax: Axes, lidar_pc: np.ndarray, radius: float = 32.0) -> None:
    pts = lidar_pc[:, (np.abs(lidar_pc[0]) < radius) & (np.abs(lidar_pc[1]) < radius) & (lidar_pc[2] > 0.2)]
    xy = _xy_to_plot(pts[:2].T)
    ax.scatter(xy[:, 0], xy[:, 1], s=0.3, c="#444444", alpha=0.5, zorder=3)
