"""Oriented boxes: corners in navsim's ``BBCoordsIndex`` order (front-left, rear-left, rear-right, front-right)."""

from __future__ import annotations

import numpy as np


def box_corners(x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Corners of oriented boxes given by their centres.

    Args:
        x, y: (...,) centre [m]. heading: (...,) [rad]. length, width: (...,) [m].

    Returns:
        (..., 4, 2) corners FL, RL, RR, FR in the frame of the inputs.
    """
    x, y, heading, length, width = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (x, y, heading, length, width))
    )
    c, s = np.cos(heading), np.sin(heading)
    hl, hw = length / 2.0, width / 2.0
    sign_l = np.array([1.0, -1.0, -1.0, 1.0])
    sign_w = np.array([1.0, 1.0, -1.0, -1.0])
    lx = sign_l * hl[..., None]  # (..., 4)
    ly = sign_w * hw[..., None]
    cx = x[..., None] + c[..., None] * lx - s[..., None] * ly
    cy = y[..., None] + s[..., None] * lx + c[..., None] * ly
    return np.stack([cx, cy], axis=-1)
