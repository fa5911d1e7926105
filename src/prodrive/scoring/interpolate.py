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


def sample_times_us(time_us: int, num_poses: int = 8, interval: float = 0.5, horizon_poses: int = 40,
                    horizon_interval: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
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


def interp1d_linear(x: np.ndarray, y: torch.Tensor, x_new: np.ndarray) -> torch.Tensor:
    """scipy ``interp1d(kind='linear')`` arithmetic along the second-to-last dim of ``y`` (..., N, C)."""
    idx = np.clip(np.searchsorted(x, x_new, side="left"), 1, len(x) - 1)
    lo, hi = idx - 1, idx
    xf = x.astype(np.float64)
    x_lo = torch.as_tensor(xf[lo], dtype=y.dtype, device=y.device)
    x_hi = torch.as_tensor(xf[hi], dtype=y.dtype, device=y.device)
    xn = torch.as_tensor(x_new.astype(np.float64), dtype=y.dtype, device=y.device)
    lo_t = torch.as_tensor(lo, device=y.device)
    hi_t = torch.as_tensor(hi, device=y.device)
    y_lo, y_hi = y.index_select(-2, lo_t), y.index_select(-2, hi_t)
    slope = (y_hi - y_lo) / (x_hi - x_lo)[:, None]
    return slope * (xn - x_lo)[:, None] + y_lo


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


def reference_poses(poses_ego: torch.Tensor, ego_state: torch.Tensor, time_us: int) -> torch.Tensor:
    """The 41 reference rear-axle poses the tracker follows for agent trajectories.

    Args:
        poses_ego: (..., 8, 3) x, y [m], heading [rad]; ego rear-axle frame; t = 0.5 ... 4.0 s.
        ego_state: (..., 11) initial state array (global); its first 3 entries are the rear-axle pose.
        time_us: the initial timestamp [us] (shared by the batch: one scene).

    Returns:
        (..., 41, 3) global poses at t = 0.0 ... 4.0 s.
    """
    n = poses_ego.shape[-2]
    knots, grid = sample_times_us(time_us, num_poses=n)
    origin = ego_state[..., :3]
    absolute = relative_to_absolute(origin, poses_ego)  # (..., 8, 3)
    states = torch.cat([origin[..., None, :], absolute], dim=-2)  # (..., 9, 3)
    xy = interp1d_linear(knots, states[..., :2], grid)
    heading = interp1d_linear(knots, np_unwrap(states[..., 2], dim=-1)[..., None], grid)[..., 0]
    return torch.cat([xy, principal_value(heading)[..., None]], dim=-1)


def batched_reference_poses(poses_ego: torch.Tensor, ego_state: torch.Tensor, time_us: list[int]) -> torch.Tensor:
    """:func:`reference_poses` of B scenes at once (each with its own timestamps), bit-identical per scene.

    Args:
        poses_ego: (B, K, 8, 3) x, y [m], heading [rad]; ego rear-axle frame. ego_state: (B, 11). time_us: B stamps [us].

    Returns:
        (B, K, 41, 3) global poses at t = 0.0 ... 4.0 s.
    """
    b, k, n = poses_ego.shape[:3]
    lo, hi, x_lo, x_hi, x_new = [], [], [], [], []
    for t in time_us:  # the knot and grid stamps are integer-truncated per scene: plain numpy, a few us each
        knots, grid = sample_times_us(int(t), num_poses=n)
        idx = np.clip(np.searchsorted(knots, grid, side="left"), 1, len(knots) - 1)
        lo.append(idx - 1)
        hi.append(idx)
        x_lo.append(knots[idx - 1].astype(np.float64))
        x_hi.append(knots[idx].astype(np.float64))
        x_new.append(grid.astype(np.float64))
    dev, dt = poses_ego.device, poses_ego.dtype
    lo_t, hi_t = (torch.as_tensor(np.stack(v), device=dev) for v in (lo, hi))  # (B, 41)
    xl, xh, xn = (torch.as_tensor(np.stack(v), dtype=dt, device=dev)[:, None, :, None] for v in (x_lo, x_hi, x_new))
    origin = ego_state[:, None, :3].expand(b, k, 3)
    absolute = relative_to_absolute(origin, poses_ego)  # (B, K, 8, 3)
    states = torch.cat([origin[..., None, :], absolute], dim=-2)  # (B, K, 9, 3)
    values = torch.cat([states[..., :2], np_unwrap(states[..., 2], dim=-1)[..., None]], dim=-1)  # x, y, unwrapped heading

    def pick(i: torch.Tensor) -> torch.Tensor:
        return values.gather(-2, i[:, None, :, None].expand(b, k, i.shape[-1], 3))

    y_lo, y_hi = pick(lo_t), pick(hi_t)
    out = (y_hi - y_lo) / (xh - xl) * (xn - xl) + y_lo  # interp1d's arithmetic, as interp1d_linear
    return torch.cat([out[..., :2], principal_value(out[..., 2])[..., None]], dim=-1)


def resample_states(states: torch.Tensor, knot_times_us: np.ndarray, time_us: int) -> torch.Tensor:
    """Resample a (..., N, 3) pose trajectory with knot times [us] onto the 41-sample grid starting at ``time_us``."""
    _, grid = sample_times_us(time_us)
    grid = np.clip(grid, knot_times_us[0], knot_times_us[-1])
    xy = interp1d_linear(knot_times_us, states[..., :2], grid)
    heading = interp1d_linear(knot_times_us, np_unwrap(states[..., 2], dim=-1)[..., None], grid)[..., 0]
    return torch.cat([xy, principal_value(heading)[..., None]], dim=-1)
