"""Batch LQR tracker of navsim's PDM simulator (…/pdm_planner/simulation/batch_lqr.py and batch_lqr_utils.py@v1.1).

Reference velocity and curvature profiles come from two regularised least-squares fits over the 41 reference poses.
In ``navsim`` mode they are solved with ``pinv`` and the jerk regulariser is the matrix navsim's
``_make_banded_difference_matrix`` actually returns (-I with one +1: navsim#52); ``stable`` mode uses a true
first-difference matrix and a linear solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from prodrive.scoring.config import ScoringMode, StateIndex
from prodrive.scoring.geometry import normalize_angle

JERK_PENALTY = 1e-4
CURVATURE_RATE_PENALTY = 1e-2
INITIAL_CURVATURE_PENALTY = 1e-10
TRACKING_HORIZON = 10
Q_LONGITUDINAL, R_LONGITUDINAL = 10.0, 1.0
Q_LATERAL = (1.0, 10.0, 0.0)
R_LATERAL = 1.0
STOPPING_GAIN = 0.5
STOPPING_VELOCITY = 0.2  # [m/s]


def _banded_difference_matrix(rows: int, mode: ScoringMode, dtype, device) -> torch.Tensor:
    m = torch.zeros((rows, rows + 1), dtype=dtype, device=device)
    eye = torch.eye(rows, dtype=dtype, device=device)
    if mode == ScoringMode.NAVSIM:
        m[:, 1:] = eye
        m[:, :-1] = -eye  # overwrites the +1 band except in the last row (the v1.1 quirk)
    else:
        m[:, 1:] += eye
        m[:, :-1] -= eye
    return m


def _solve(mat: torch.Tensor, rhs: torch.Tensor, mode: ScoringMode) -> torch.Tensor:
    """(mat)^-1 rhs: pinv as numpy does it (rcond 1e-15) in navsim mode, a linear solve in stable mode."""
    if mode == ScoringMode.NAVSIM:
        return torch.linalg.pinv(mat, rtol=1e-15) @ rhs
    return torch.linalg.solve(mat, rhs)


def _profile(initial: torch.Tensor, derivatives: torch.Tensor, dt: float) -> torch.Tensor:
    """initial + [0, cumsum(derivatives * dt)] along the last dim."""
    c = torch.cumsum(derivatives * dt, dim=-1)
    return initial[..., None] + torch.cat([torch.zeros_like(c[..., :1]), c], dim=-1)


def velocity_curvature_profiles(poses: torch.Tensor, dt: float, mode: ScoringMode) -> tuple[torch.Tensor, torch.Tensor]:
    """Velocity and curvature profiles of reference poses.

    Args:
        poses: (N, T, 3) reference rear-axle poses (T = 41), global.

    Returns:
        velocity (N, T - 1) [m/s], curvature (N, T - 1) [1/m].
    """
    n, t, _ = poses.shape
    diff = poses[:, 1:] - poses[:, :-1]
    xy = diff[..., :2]  # (N, M, 2)
    dheading = normalize_angle(diff[..., 2])  # (N, M)
    m = t - 1
    headings = poses[:, :-1, 2]
    y = xy.reshape(n, -1)  # (N, 2M)
    a_col = torch.empty_like(y)
    a_col[:, 0::2] = torch.cos(headings)
    a_col[:, 1::2] = torch.sin(headings)
    A = (a_col[..., None] * dt**2).expand(n, 2 * m, m).clone()
    A[..., 0] = a_col * dt
    mask = torch.triu(torch.ones((m, m), dtype=torch.bool, device=poses.device), diagonal=1).repeat_interleave(2, dim=0)
    A[:, mask] = 0.0
    band = _banded_difference_matrix(m - 2, mode, poses.dtype, poses.device)
    R = torch.cat([torch.zeros((m - 2, 1), dtype=poses.dtype, device=poses.device), band], dim=1)
    At = A.transpose(1, 2)
    lhs = At @ A + JERK_PENALTY * (R.T @ R)
    if mode == ScoringMode.NAVSIM:
        x = torch.einsum("bij,bj->bi", torch.linalg.pinv(lhs, rtol=1e-15) @ At, y)
    else:
        x = torch.linalg.solve(lhs, torch.einsum("bij,bj->bi", At, y))
    velocity = _profile(x[:, 0], x[:, 1:], dt)  # (N, M)
    # curvature fit: heading increments ~ v_k dt (kappa_0 + dt sum kappa_dot)
    Ac = torch.tril(torch.ones((m, m), dtype=poses.dtype, device=poses.device)).expand(n, m, m).clone()
    Ac[:, :, 0] = velocity * dt
    vel2 = velocity * dt**2
    Ac[:, 1:, 1:] = Ac[:, 1:, 1:] * vel2[:, 1:, None]
    Q = CURVATURE_RATE_PENALTY * torch.eye(m, dtype=poses.dtype, device=poses.device)
    Q[0, 0] = INITIAL_CURVATURE_PENALTY
    Act = Ac.transpose(1, 2)
    lhs_c = Act @ Ac + Q
    if mode == ScoringMode.NAVSIM:
        xc = torch.einsum("bij,bj->bi", torch.linalg.pinv(lhs_c, rtol=1e-15) @ Act, dheading)
    else:
        xc = torch.linalg.solve(lhs_c, torch.einsum("bij,bj->bi", Act, dheading))
    curvature = _profile(xc[:, 0], xc[:, 1:], dt)
    return velocity, curvature


@dataclass
class LQRTracker:
    """The tracker state for one batch of proposals: reference poses and their fitted profiles."""

    poses: torch.Tensor  # (N, 41, 3)
    velocity: torch.Tensor  # (N, 40)
    curvature: torch.Tensor  # (N, 40)
    dt: float
    wheel_base: float

    @classmethod
    def fit(cls, poses: torch.Tensor, dt: float, wheel_base: float, mode: ScoringMode) -> "LQRTracker":
        v, k = velocity_curvature_profiles(poses, dt, mode)
        return cls(poses, v, k, dt, wheel_base)

    def commands(self, i: int, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Acceleration and steering-rate commands at step ``i`` for (N, 11) current states."""
        ref = self.poses[:, i]
        x_err = states[:, StateIndex.X] - ref[:, 0]
        y_err = states[:, StateIndex.Y] - ref[:, 1]
        h_ref = ref[:, 2]
        lat_err = -x_err * torch.sin(h_ref) + y_err * torch.cos(h_ref)
        head_err = normalize_angle(states[:, StateIndex.HEADING] - h_ref)
        v = states[:, StateIndex.VELOCITY_X]
        e0 = torch.stack([lat_err, head_err, states[:, StateIndex.STEERING_ANGLE]], dim=-1)  # (N, 3)
        num = self.velocity.shape[1]
        ref_idx = min(i + TRACKING_HORIZON, num - 1)
        v_ref = self.velocity[:, ref_idx]
        length = ref_idx - i
        kappa = torch.empty((states.shape[0], TRACKING_HORIZON), dtype=states.dtype, device=states.device)
        kappa[:, :length] = self.curvature[:, i:ref_idx]
        if length < TRACKING_HORIZON:
            kappa[:, length:] = self.curvature[:, ref_idx, None]
        stop = (v_ref <= STOPPING_VELOCITY) & (v <= STOPPING_VELOCITY)
        # longitudinal one-step LQR with A = 1, B = N dt, g = 0
        B = TRACKING_HORIZON * self.dt
        err = 1.0 * v + 0.0 - v_ref
        inverse = -1.0 / (B * Q_LONGITUDINAL * B + R_LONGITUDINAL)
        accel_lqr = inverse * B * Q_LONGITUDINAL * err
        accel = torch.where(stop, -STOPPING_GAIN * (v - v_ref), accel_lqr)
        rate = self._lateral(e0, v, accel, kappa)
        rate = torch.where(stop, torch.zeros_like(rate), rate)
        return accel, rate

    def _lateral(self, e0: torch.Tensor, v: torch.Tensor, accel: torch.Tensor, kappa: torch.Tensor) -> torch.Tensor:
        dt, L = self.dt, self.wheel_base
        v_prof = _profile(v, accel[:, None].expand(-1, TRACKING_HORIZON), dt)[:, :TRACKING_HORIZON]  # (N, 10)
        n = e0.shape[0]
        A = torch.eye(3, dtype=e0.dtype, device=e0.device).expand(n, 3, 3).clone()
        Bm = torch.zeros((n, 3, 1), dtype=e0.dtype, device=e0.device)
        g = torch.zeros((n, 3), dtype=e0.dtype, device=e0.device)
        in_matrix = torch.zeros((3, 1), dtype=e0.dtype, device=e0.device)
        in_matrix[2, 0] = dt
        for k in range(TRACKING_HORIZON):
            S = torch.eye(3, dtype=e0.dtype, device=e0.device).expand(n, 3, 3).clone()
            S[:, 0, 1] = v_prof[:, k] * dt
            S[:, 1, 2] = v_prof[:, k] * dt / L
            aff = torch.zeros((n, 3), dtype=e0.dtype, device=e0.device)
            aff[:, 1] = -v_prof[:, k] * kappa[:, k] * dt
            A = S @ A
            Bm = S @ Bm + in_matrix
            g = torch.einsum("bij,bj->bi", S, g) + aff
        ez = torch.einsum("bij,bj->bi", A, e0) + g
        ang = ez[:, 1:]
        ez = torch.cat([ez[:, :1], torch.atan2(torch.sin(ang), torch.cos(ang))], dim=1)
        q = torch.tensor(Q_LATERAL, dtype=e0.dtype, device=e0.device)
        bq = Bm[:, :, 0] * q  # (N, 3) = B^T Q
        inv = -1.0 / ((bq * Bm[:, :, 0]).sum(-1) + R_LATERAL)
        tail = (bq * ez).sum(-1)
        return inv * tail
