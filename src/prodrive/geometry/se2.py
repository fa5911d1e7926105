"""SE(2) pose composition and point transforms (poses are (x, y, heading))."""

from __future__ import annotations

import numpy as np

from prodrive.geometry.angles import wrap_angle


def absolute_to_relative_poses(origin: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Express global poses in the frame of ``origin``.

    Mirrors navsim ``convert_absolute_to_relative_se2_array`` (rotation by -heading, heading difference wrapped).

    Args:
        origin: (..., 3) x, y [m], heading [rad]; global frame.
        poses: (..., P, 3) global poses.

    Returns:
        (..., P, 3) poses in the origin frame.
    """
    origin = np.asarray(origin, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    c, s = np.cos(origin[..., 2])[..., None], np.sin(origin[..., 2])[..., None]
    dx = poses[..., 0] - origin[..., None, 0]
    dy = poses[..., 1] - origin[..., None, 1]
    out = np.empty(np.broadcast_shapes(poses.shape, origin[..., None, :].shape), dtype=np.float64)
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    out[..., 2] = wrap_angle(poses[..., 2] - origin[..., None, 2])
    return out


def relative_to_absolute_poses(origin: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Inverse of :func:`absolute_to_relative_poses`: origin-frame poses to the global frame.

    Args:
        origin: (..., 3) global pose of the frame.
        poses: (..., P, 3) poses in that frame.

    Returns:
        (..., P, 3) global poses, heading wrapped.
    """
    origin = np.asarray(origin, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    c, s = np.cos(origin[..., 2])[..., None], np.sin(origin[..., 2])[..., None]
    out = np.empty(np.broadcast_shapes(poses.shape, origin[..., None, :].shape), dtype=np.float64)
    out[..., 0] = origin[..., None, 0] + c * poses[..., 0] - s * poses[..., 1]
    out[..., 1] = origin[..., None, 1] + s * poses[..., 0] + c * poses[..., 1]
    out[..., 2] = wrap_angle(poses[..., 2] + origin[..., None, 2])
    return out


def transform_points_to_frame(origin: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Global (..., P, 2) points to the frame of the (..., 3) ``origin`` pose."""
    origin = np.asarray(origin, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    c, s = np.cos(origin[..., 2])[..., None], np.sin(origin[..., 2])[..., None]
    dx = points[..., 0] - origin[..., None, 0]
    dy = points[..., 1] - origin[..., None, 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def transform_points_from_frame(origin: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Frame-local (..., P, 2) points of the (..., 3) ``origin`` pose to the global frame."""
    origin = np.asarray(origin, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    c, s = np.cos(origin[..., 2])[..., None], np.sin(origin[..., 2])[..., None]
    x = origin[..., None, 0] + c * points[..., 0] - s * points[..., 1]
    y = origin[..., None, 1] + s * points[..., 0] + c * points[..., 1]
    return np.stack([x, y], axis=-1)
