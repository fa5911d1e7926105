"""Batch LQR tracker of navsim's PDM simulator (…/pdm_planner/simulation/batch_lqr.py and batch_lqr_utils.py@v1.1).

Reference velocity and curvature profiles come from two regularised least-squares fits over the 41 reference poses.
In ``navsim`` mode they are solved with ``pinv`` and the jerk regulariser is the matrix navsim's
``_make_banded_difference_matrix`` actually returns (-I with one +1: navsim#52); ``stable`` mode uses a true
first-difference matrix and a linear solve.
"""

from __future__ import annotations

import functools
import warnings

import torch

from prodrive.scoring.config import ScoringMode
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


def _solve_spd(mat: torch.Tensor, rhs: torch.Tensor, solver: str) -> torch.Tensor:
    """mat^-1 rhs for (N, n, n) symmetric positive-definite ``mat`` and (N, n) ``rhs``.

    ``pinv``: a pseudo-inverse with numpy's cut-off (rcond 1e-15), as navsim; ``cholesky``: a Cholesky solve.
    The regularisers make ``mat`` positive definite, so both equal the inverse up to float64 round-off.
    """
    if solver == "pinv":
        return torch.einsum("bij,bj->bi", torch.linalg.pinv(mat, rtol=1e-15, hermitian=True), rhs)
    chol, info = torch.linalg.cholesky_ex(mat)
    if bool(
        (info != 0).any()
    ):  # cannot happen for finite poses (the regularisers); reported, then solved as navsim does
        bad = int((info != 0).sum())
        warnings.warn(
            f"{bad} of {len(info)} velocity/curvature fits are not positive definite (non-finite or degenerate "
            "reference poses?); solving them with the pseudo-inverse",
            RuntimeWarning,
            stacklevel=3,
        )
        out = torch.cholesky_solve(rhs[..., None], chol)[..., 0]
        sel = info != 0
        out[sel] = torch.einsum("bij,bj->bi", torch.linalg.pinv(mat[sel], rtol=1e-15, hermitian=True), rhs[sel])
        return out
    return torch.cholesky_solve(rhs[..., None], chol)[..., 0]


def _profile(initial: torch.Tensor, derivatives: torch.Tensor, dt: float) -> torch.Tensor:
    """initial + [0, cumsum(derivatives * dt)] along the last dim."""
    c = torch.cumsum(derivatives * dt, dim=-1)
    return initial[..., None] + torch.cat([torch.zeros_like(c[..., :1]), c], dim=-1)


def velocity_curvature_profiles(
    poses: torch.Tensor, dt: float, mode: ScoringMode, solver: str = "cholesky", row_group: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Velocity and curvature profiles of reference poses.

    Args:
        poses: (N, T, 3) reference rear-axle poses (T = 41), global.
        row_group: the N trajectories are consecutive groups of ``row_group`` whose profiles must be those of one
            call per group, bit for bit (the heading increments' arctan2, :func:`~prodrive.scoring.geometry.
            atan2_rows`); 0: one call.

    Returns:
        velocity (N, T - 1) [m/s], curvature (N, T - 1) [1/m].
    """
    n, t, _ = poses.shape
    diff = poses[:, 1:] - poses[:, :-1]
    xy = diff[..., :2]  # (N, M, 2)
    dheading = normalize_angle(diff[..., 2], row_group)  # (N, M) [rad]
    m = t - 1
    if solver == "cholesky":
        return _structured_profiles(poses, xy, dheading, dt, mode)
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
    x = _solve_spd(lhs, torch.einsum("bij,bj->bi", At, y), solver)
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
    xc = _solve_spd(lhs_c, torch.einsum("bij,bj->bi", Act, dheading), solver)
    curvature = _profile(xc[:, 0], xc[:, 1:], dt)
    return velocity, curvature


def _suffix_sum(x: torch.Tensor) -> torch.Tensor:
    """s_k = sum_{i >= k} x_i along the last dim."""
    return torch.flip(torch.cumsum(torch.flip(x, dims=[-1]), dim=-1), dims=[-1])


def _normal_matrix_from_suffix(sfx: torch.Tensor, dt: float) -> torch.Tensor:
    """A^T A of the lower-triangular fit designs from suffix sums ``sfx`` (..., M) of the squared row weights:
    [0, 0] = dt^2 s_0, [0, k] = dt^3 s_k, [j, k] = dt^4 s_max(j, k) (j, k >= 1)."""
    m = sfx.shape[-1]
    idx = torch.arange(m, device=sfx.device)
    row_is_max = idx[:, None] >= idx[None, :]  # (M, M): max(j, k) = j
    s4 = sfx * dt**4
    out = torch.where(row_is_max, s4[..., :, None], s4[..., None, :])  # a broadcast select, not an (M, M) gather
    out[..., 0, 1:] = sfx[..., 1:] * dt**3
    out[..., 1:, 0] = sfx[..., 1:] * dt**3
    out[..., 0, 0] = sfx[..., 0] * dt**2
    return out


@functools.lru_cache(maxsize=16)
def _velocity_factor(m: int, dt: float, mode: ScoringMode, dtype: torch.dtype, device: str) -> torch.Tensor:
    """Cholesky factor of the velocity fit's normal matrix, which does not depend on the poses: the design's rows
    are (cos, sin) pairs, so A^T A only involves cos^2 + sin^2 = 1."""
    ones = torch.ones(m, dtype=dtype, device=device)
    ata = _normal_matrix_from_suffix(_suffix_sum(ones), dt)
    band = _banded_difference_matrix(m - 2, mode, dtype, device)
    R = torch.cat([torch.zeros((m - 2, 1), dtype=dtype, device=device), band], dim=1)
    return torch.linalg.cholesky(ata + JERK_PENALTY * (R.T @ R))


def _structured_profiles(poses, xy, dheading, dt: float, mode: ScoringMode) -> tuple[torch.Tensor, torch.Tensor]:
    """The same two regularised least-squares fits as :func:`velocity_curvature_profiles`, assembling A^T A and
    A^T y from prefix/suffix sums instead of dense designs (the sums are the same; their association differs)."""
    m = xy.shape[1]
    h = poses[:, :-1, 2]
    proj = torch.cos(h) * xy[..., 0] + torch.sin(h) * xy[..., 1]  # (N, M) displacement along the heading
    rhs = _suffix_sum(proj) * dt**2
    rhs[:, 0] = proj.sum(-1) * dt
    chol = _velocity_factor(m, dt, mode, poses.dtype, str(poses.device))
    x = torch.cholesky_solve(rhs[..., None], chol)[..., 0]
    velocity = _profile(x[:, 0], x[:, 1:], dt)  # (N, M)
    lhs_c = _normal_matrix_from_suffix(_suffix_sum(velocity * velocity), dt)
    lhs_c[:, 0, 0] += INITIAL_CURVATURE_PENALTY
    ar = torch.arange(1, m, device=poses.device)
    lhs_c[:, ar, ar] += CURVATURE_RATE_PENALTY
    wv = velocity * dheading
    rhs_c = _suffix_sum(wv) * dt**2
    rhs_c[:, 0] = wv.sum(-1) * dt
    xc = _solve_spd(lhs_c, rhs_c, "cholesky")
    return velocity, _profile(xc[:, 0], xc[:, 1:], dt)
