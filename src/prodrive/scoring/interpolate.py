"""From the agent's poses to the 10 Hz reference the tracker follows (navsim/evaluate/pdm_score.py@v1.1).

The relative poses are composed with the initial rear-axle pose, stamped at t0 + 0.5 k s (``int(t * 1e6)``
truncation), prepended with the initial state, and resampled on the 41-sample grid exactly as nuPlan's
``InterpolatedTrajectory`` does: scipy ``interp1d`` arithmetic on integer microseconds for x and y, and
``np.unwrap`` + linear + ``principal_value`` for the heading.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from prodrive.scoring.geometry import principal_value


def sample_times_us(
    time_us: int, num_poses: int = 8, interval: float = 0.5, horizon_poses: int = 40, horizon_interval: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """Knot times of the agent trajectory (with the initial state) and the clipped 10 Hz grid, both int64 [us].

    Returns:
        knots (num_poses + 1,), grid (horizon_poses + 1,).
    """
    t0_s = time_us * 1e-6
    steps = np.arange(0.0, num_poses * interval, interval) + interval
    steps += t0_s
    knots = np.array([time_us] + [int(t * 1e6) for t in steps.tolist()], dtype=np.int64)
    grid_s = np.arange(0.0, horizon_poses * horizon_interval + horizon_interval, horizon_interval)
    grid_s += t0_s
    grid = np.clip(np.array([int(t * 1e6) for t in grid_s.tolist()], dtype=np.int64), knots[0], knots[-1])
    return knots, grid


def np_unwrap(p: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """``np.unwrap`` (discont = pi, period = 2 pi) along ``dim``."""
    p = p.movedim(dim, -1)
    dd = p[..., 1:] - p[..., :-1]
    ddmod = torch.remainder(dd + math.pi, 2 * math.pi) - math.pi
    ddmod = torch.where((ddmod == -math.pi) & (dd > 0), torch.full_like(ddmod, math.pi), ddmod)
    corr = ddmod - dd
    corr = torch.where(torch.abs(dd) < math.pi, torch.zeros_like(corr), corr)
    out = torch.cat([p[..., :1], p[..., 1:] + torch.cumsum(corr, dim=-1)], dim=-1)
    return out.movedim(-1, dim)


def _bracket(x: np.ndarray, x_new: np.ndarray) -> tuple[np.ndarray, ...]:
    """scipy ``interp1d``'s bracketing: lower / upper knot index and abscissa (float64) of every ``x_new``."""
    hi = np.clip(np.searchsorted(x, x_new, side="left"), 1, len(x) - 1)
    xf = x.astype(np.float64)
    return hi - 1, hi, xf[hi - 1], xf[hi], x_new.astype(np.float64)


def _lerp(
    y_lo: torch.Tensor, y_hi: torch.Tensor, x_lo: torch.Tensor, x_hi: torch.Tensor, x_new: torch.Tensor
) -> torch.Tensor:
    """scipy ``interp1d(kind='linear')`` arithmetic: slope = dy / dx, then slope * (x - x_lo) + y_lo."""
    return (y_hi - y_lo) / (x_hi - x_lo) * (x_new - x_lo) + y_lo


def interp1d_linear(x: np.ndarray, y: torch.Tensor, x_new: np.ndarray) -> torch.Tensor:
    """scipy ``interp1d(kind='linear')`` along the second-to-last dim of ``y`` (..., N, C)."""
    lo, hi, x_lo, x_hi, xn = _bracket(x, x_new)
    t = lambda a: torch.as_tensor(a, dtype=y.dtype, device=y.device)[:, None]  # noqa: E731  (G, 1)
    y_lo = y.index_select(-2, torch.as_tensor(lo, device=y.device))
    y_hi = y.index_select(-2, torch.as_tensor(hi, device=y.device))
    return _lerp(y_lo, y_hi, t(x_lo), t(x_hi), t(xn))


def relative_to_absolute(origin: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
    """nuPlan ``relative_to_absolute_poses`` via SE(2) matrices (same arithmetic).

    Args:
        origin: (..., 3) rear-axle pose. poses: (..., T, 3) in its frame.
    """
    c0, s0 = torch.cos(origin[..., 2])[..., None], torch.sin(origin[..., 2])[..., None]
    x0, y0 = origin[..., 0][..., None], origin[..., 1][..., None]
    cr, sr = torch.cos(poses[..., 2]), torch.sin(poses[..., 2])
    x = c0 * poses[..., 0] + (-s0) * poses[..., 1] + x0
    y = s0 * poses[..., 0] + c0 * poses[..., 1] + y0
    m00 = c0 * cr + (-s0) * sr
    m10 = s0 * cr + c0 * sr
    return torch.stack([x, y, torch.atan2(m10, m00)], dim=-1)


def reference_poses(poses_ego: torch.Tensor, ego_state: torch.Tensor, time_us: list[int]) -> torch.Tensor:
    """The 41 reference rear-axle poses the tracker follows, for the proposals of B scenes at once.

    Args:
        poses_ego: (B, K, 8, 3) x, y [m], heading [rad]; ego rear-axle frame; t = 0.5 ... 4.0 s.
        ego_state: (B, 11) initial state arrays (global); their first 3 entries are the rear-axle pose.
        time_us: the B initial timestamps [us] (each scene's knots and grid are integer-truncated from its own).

    Returns:
        (B, K, 41, 3) global poses at t = 0.0 ... 4.0 s.
    """
    b, k, n = poses_ego.shape[:3]
    brackets = [_bracket(*sample_times_us(int(t), num_poses=n)) for t in time_us]  # plain numpy, a few us each
    dev, dt = poses_ego.device, poses_ego.dtype
    lo, hi = (torch.as_tensor(np.stack([br[i] for br in brackets]), device=dev) for i in (0, 1))  # (B, 41)
    x_lo, x_hi, x_new = (
        torch.as_tensor(np.stack([br[i] for br in brackets]), dtype=dt, device=dev)[:, None, :, None] for i in (2, 3, 4)
    )  # (B, 1, 41, 1)
    origin = ego_state[:, None, :3].expand(b, k, 3)
    absolute = relative_to_absolute(origin, poses_ego)  # (B, K, 8, 3)
    states = torch.cat([origin[..., None, :], absolute], dim=-2)  # (B, K, 9, 3)
    values = torch.cat(
        [states[..., :2], np_unwrap(states[..., 2], dim=-1)[..., None]], dim=-1
    )  # x, y, unwrapped heading

    def pick(i: torch.Tensor) -> torch.Tensor:  # (B, K, 41, 3) knot values at per-scene indices
        return values.gather(-2, i[:, None, :, None].expand(b, k, i.shape[-1], 3))

    out = _lerp(pick(lo), pick(hi), x_lo, x_hi, x_new)
    return torch.cat([out[..., :2], principal_value(out[..., 2])[..., None]], dim=-1)


def resample_states(states: torch.Tensor, knot_times_us: np.ndarray, time_us: int) -> torch.Tensor:
    """Resample a (..., N, 3) pose trajectory with knot times [us] onto the 41-sample grid starting at ``time_us``."""
    _, grid = sample_times_us(time_us)
    grid = np.clip(grid, knot_times_us[0], knot_times_us[-1])
    xy = interp1d_linear(knot_times_us, states[..., :2], grid)
    heading = interp1d_linear(knot_times_us, np_unwrap(states[..., 2], dim=-1)[..., None], grid)[..., 0]
    return torch.cat([xy, principal_value(heading)[..., None]], dim=-1)
