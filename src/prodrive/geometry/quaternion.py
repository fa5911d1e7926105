"""Quaternions (w, x, y, z) as stored in OpenScene pickles, reduced to the planar yaw that NAVSIM uses."""

from __future__ import annotations

import numpy as np


def yaw_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Yaw of (w, x, y, z) quaternions, as pyquaternion's ``yaw_pitch_roll[0]``.

    Args:
        q: (..., 4) quaternions, w first.

    Returns:
        (...,) yaw [rad] in (-pi, pi].
    """
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q / n, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: np.ndarray | float) -> np.ndarray:
    """(w, x, y, z) quaternion of a rotation by ``yaw`` about +z.

    Args:
        yaw: (...,) [rad].

    Returns:
        (..., 4) float64.
    """
    yaw = np.asarray(yaw, dtype=np.float64)
    out = np.zeros(yaw.shape + (4,), dtype=np.float64)
    out[..., 0] = np.cos(yaw / 2.0)
    out[..., 3] = np.sin(yaw / 2.0)
    return out


def rotation_matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix of a (w, x, y, z) quaternion."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
