"""Comfort (…/pdm_planner/scoring/pdm_comfort_metrics.py@v1.1) as linear Savitzky-Golay operators.

``savgol_filter`` with ``mode='interp'`` is linear in its input, so each filter is a fixed (41, 41) matrix built
once by calling scipy with navsim's exact arguments on the identity (even window 8 and the default window 5 of the
yaw terms included); applying it is a matrix product on any device.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch
from scipy.signal import savgol_filter

from prodrive.scoring.config import StateIndex

COMFORT_TERMS = ("lon_accel", "lat_accel", "jerk_magnitude", "lon_jerk", "yaw_accel", "yaw_rate")
BOUNDS = {  # strict (low, high)
    "lon_accel": (-4.05, 2.40),
    "lat_accel": (-4.89, 4.89),
    "jerk_magnitude": (-8.37, 8.37),
    "lon_jerk": (-4.13, 4.13),
    "yaw_accel": (-1.93, 1.93),
    "yaw_rate": (-0.95, 0.95),
}


@functools.lru_cache(maxsize=32)
def _sg_matrix(n: int, window: int, poly: int, deriv: int, delta: float) -> np.ndarray:
    return savgol_filter(np.eye(n), window_length=window, polyorder=poly, deriv=deriv, delta=delta, axis=0)


def _apply(x: torch.Tensor, window: int, poly: int, deriv: int = 0, delta: float = 1.0) -> torch.Tensor:
    m = torch.as_tensor(
        _sg_matrix(x.shape[-1], min(window, x.shape[-1]), poly, deriv, delta), dtype=x.dtype, device=x.device
    )
    return x @ m.T


def _round8(x: torch.Tensor) -> torch.Tensor:
    return torch.round(x * 1e8) / 1e8


def _phase_unwrap(h: torch.Tensor) -> torch.Tensor:
    two_pi = 2.0 * math.pi
    adj = torch.zeros_like(h)
    adj[..., 1:] = torch.cumsum(torch.round((h[..., 1:] - h[..., :-1]) / two_pi), dim=-1)
    return h - two_pi * adj


def comfort_terms(states: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-term pass flags of the six comfort bounds.

    Args:
        states: (..., 41, 11) simulated states.

    Returns:
        term name -> (...,) bool (True = within bounds at every sample).
    """
    n = states.shape[-2]
    dx = float(np.diff(np.arange(0, n).astype(np.float64) * 0.1).mean())
    ax = states[..., StateIndex.ACCELERATION_X]
    ay = states[..., StateIndex.ACCELERATION_Y]
    heading = _phase_unwrap(states[..., StateIndex.HEADING])
    values = {
        "lon_accel": _round8(_apply(ax, n, 2)),
        "lat_accel": _round8(_apply(ay, n, 2)),
        "jerk_magnitude": _round8(_apply(_round8(_apply(torch.hypot(ax, ay), 8, 2)), n, 2, 1, dx)),
        "lon_jerk": _round8(_apply(_round8(_apply(ax, 8, 2)), n, 2, 1, dx)),
        "yaw_accel": _round8(_apply(heading, 5, 3, 2, dx)),
        "yaw_rate": _round8(_apply(heading, 5, 2, 1, dx)),
    }
    return {k: ((v > BOUNDS[k][0]) & (v < BOUNDS[k][1])).all(-1) for k, v in values.items()}
