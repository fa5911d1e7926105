"""Angle wrapping and unwrapping."""

from __future__ import annotations

import numpy as np


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to [-pi, pi) (same as nuPlan's ``principal_value`` up to the pi boundary).

    Args:
        angle: angles of any shape [rad].

    Returns:
        Wrapped angles, same shape [rad].
    """
    a = np.asarray(angle, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def unwrap_angles(angles: np.ndarray, axis: int = -1) -> np.ndarray:
    """Unwrap a heading sequence along ``axis`` (numpy's ``np.unwrap``)."""
    return np.unwrap(np.asarray(angles, dtype=np.float64), axis=axis)
