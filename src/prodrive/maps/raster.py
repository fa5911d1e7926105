"""TransFuser's BEV semantic target: 7 classes on a (128, 256) grid, 0.25 m/px, front half (docs/data.md)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prodrive.datatypes.enums import BoxIndex
from prodrive.geometry.boxes import box_corners
from prodrive.geometry.se2 import transform_points_to_frame
from prodrive.maps.api import MapAPI
from prodrive.maps.schema import SemanticMapLayer


@dataclass(frozen=True)
class BEVRasterConfig:
    """Grid of the BEV semantic map."""

    pixel_width: int = 256  # y cells (columns of the cv2 canvas before the transpose)
    pixel_height: int = 128  # x cells
    pixel_size: float = 0.25  # [m]
    radius: float = 32.0  # [m] map query radius
    centerline_thickness: int = 2  # [px]


def bev_raster_config(bev_map_hw: tuple[int, int]) -> BEVRasterConfig:
    """The raster of a (H, W) BEV map over the front 32 m x +-32 m (H rows forward, W columns across)."""
    h, w = bev_map_hw
    return BEVRasterConfig(
        pixel_width=w, pixel_height=h, pixel_size=32.0 / h, centerline_thickness=max(1, round(h / 64))
    )


BEV_CLASSES: tuple[str, ...] = ("background", "road", "walkway", "centerline", "static_object", "vehicle", "pedestrian")
STATIC_NAMES = frozenset({"czone_sign", "barrier", "traffic_cone", "generic_object"})


def _to_pixels(xy_ego: np.ndarray, cfg: BEVRasterConfig) -> np.ndarray:
    # navsim draws on a cv2 canvas of 256 rows (y) x 128 columns (x): point (col, row) = (x / size, y / size + 128),
    # truncated to int, then transposes the canvas to [x_idx, y_idx].
    px = np.stack([xy_ego[..., 0] / cfg.pixel_size, xy_ego[..., 1] / cfg.pixel_size + cfg.pixel_width / 2], -1)
    return px.astype(np.int32)


def bev_semantic_map(
    map_api: MapAPI,
    ego_pose: np.ndarray,
    boxes: np.ndarray,
    names: list[str],
    cfg: BEVRasterConfig = BEVRasterConfig(),
) -> np.ndarray:
    """Rasterise the 7-class BEV target.

    Args:
        map_api: the map of the scene.
        ego_pose: (3,) global rear-axle pose of the current frame.
        boxes: (N, 7) GT boxes, ego frame (``BoxIndex``).
        names: N nuPlan categories.

    Returns:
        (128, 256) int64 class ids indexed [x_idx, y_idx]: x = x_idx * 0.25 m in [0, 32), y = (y_idx - 128) * 0.25 m.
    """
    canvas = np.zeros((cfg.pixel_width, cfg.pixel_height), dtype=np.uint8)  # [y_idx, x_idx]
    objs = map_api.get_proximal_map_objects(
        (float(ego_pose[0]), float(ego_pose[1])),
        cfg.radius,
        [
            SemanticMapLayer.LANE,
            SemanticMapLayer.INTERSECTION,
            SemanticMapLayer.WALKWAYS,
            SemanticMapLayer.LANE_CONNECTOR,
        ],
    )

    def fill(polys: list, value: int) -> None:
        for poly in polys:
            ext = np.asarray(poly.exterior.coords)[:, :2]
            pts = _to_pixels(transform_points_to_frame(ego_pose, ext), cfg)
            cv2.fillPoly(canvas, [pts.reshape(-1, 1, 2)], color=int(value))

    fill([o.polygon for o in objs[SemanticMapLayer.LANE]] + list(objs[SemanticMapLayer.INTERSECTION]), 1)
    fill(list(objs[SemanticMapLayer.WALKWAYS]), 2)
    for lane in objs[SemanticMapLayer.LANE] + objs[SemanticMapLayer.LANE_CONNECTOR]:
        pts = _to_pixels(transform_points_to_frame(ego_pose, lane.baseline), cfg)
        cv2.polylines(canvas, [pts.reshape(-1, 1, 2)], isClosed=False, color=3, thickness=cfg.centerline_thickness)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 7)
    for value, wanted in ((4, STATIC_NAMES), (5, {"vehicle"}), (6, {"pedestrian"})):
        sel = np.array([n in wanted for n in names], dtype=bool)
        if not sel.any():
            continue
        b = boxes[sel]
        corners = box_corners(
            b[:, BoxIndex.X], b[:, BoxIndex.Y], b[:, BoxIndex.HEADING], b[:, BoxIndex.LENGTH], b[:, BoxIndex.WIDTH]
        )
        for c in corners:
            cv2.fillPoly(canvas, [_to_pixels(c, cfg).reshape(-1, 1, 2)], color=value)
    return canvas.T.astype(np.int64)
