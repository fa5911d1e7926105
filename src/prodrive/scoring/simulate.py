"""Closed-loop re-simulation of reference trajectories (navsim ``PDMSimulator.simulate_proposals``).

One step of the batch LQR tracker (navsim ``batch_lqr.py: BatchLQRTracker``) followed by one step of the kinematic
bicycle (``batch_kinematic_bicycle.py: BatchKinematicBicycleModel``) is :func:`tracker_bicycle_step`, the only copy
of that arithmetic. :func:`rollout` runs its 40 steps; TorchScript compiles the loop so the recurrence costs few
interpreter round trips (``simulate(fused=False)`` runs the same Python function eagerly, the test oracle of the
compiled one). The reference velocity and curvature profiles come from :mod:`prodrive.scoring.tracker`.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import torch

from prodrive.scoring.config import INTERVAL, NUM_POSES, PACIFICA, SIM_DT, ScoringMode, VehicleParameters
from prodrive.scoring.geometry import atan2_rows
from prodrive.scoring.tracker import (
    Q_LATERAL,
    Q_LONGITUDINAL,
    R_LATERAL,
    R_LONGITUDINAL,
    STOPPING_GAIN,
    STOPPING_VELOCITY,
    TRACKING_HORIZON,
    velocity_curvature_profiles,
)

MAX_STEERING_ANGLE = math.pi / 3.0  # [rad]
ACCEL_TIME_CONSTANT = 0.2  # [s]
STEERING_TIME_CONSTANT = 0.05  # [s]


class StepConstants(NamedTuple):
    """The tracker's and the bicycle's constants (navsim's defaults; ``sim_dt`` is nuPlan's 0.1 s TimePoint step)."""

    dt: float  # [s] reference interval
    sim_dt: float  # [s] simulation step
    wheel_base: float  # [m]
    horizon: int  # tracker look-ahead [steps]
    q_lon: float
    r_lon: float
    q0: float  # lateral Q: lateral error, heading error, steering angle
    q1: float
    q2: float
    r_lat: float
    stop_v: float  # [m/s] stopping controller below this speed
    stop_gain: float
    tau_a: float  # [s] acceleration command filter
    tau_s: float  # [s] steering command filter
    max_steer: float  # [rad]
    pi: float


def step_constants(vehicle: VehicleParameters = PACIFICA) -> StepConstants:
    return StepConstants(
        INTERVAL,
        SIM_DT,
        vehicle.wheel_base,
        TRACKING_HORIZON,
        Q_LONGITUDINAL,
        R_LONGITUDINAL,
        Q_LATERAL[0],
        Q_LATERAL[1],
        Q_LATERAL[2],
        R_LATERAL,
        STOPPING_VELOCITY,
        STOPPING_GAIN,
        ACCEL_TIME_CONSTANT,
        STEERING_TIME_CONSTANT,
        MAX_STEERING_ANGLE,
        math.pi,
    )


def tracker_bicycle_step(
    x: torch.Tensor,
    y: torch.Tensor,
    h: torch.Tensor,
    v: torch.Tensor,
    ax: torch.Tensor,
    steer: torch.Tensor,
    tan_steer: torch.Tensor,
    omega: torch.Tensor,
    ref_x: torch.Tensor,
    ref_y: torch.Tensor,
    ref_h: torch.Tensor,
    sin_ref_h: torch.Tensor,
    cos_ref_h: torch.Tensor,
    v_ref: torch.Tensor,
    v_ref_stopped: torch.Tensor,
    kappa: torch.Tensor,
    shift: torch.Tensor,
    b2_before: torch.Tensor,
    zeros3: torch.Tensor,
    c: StepConstants,
    row_group: int = 0,
) -> tuple[
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
    torch.Tensor,
]:
    """One tracker command and one bicycle step for N proposals.

    Args:
        x, y, h: (N,) rear-axle pose [m, m, rad]; v, ax: (N,) speed [m/s] and acceleration [m/s^2]; steer,
            tan_steer, omega: (N,) steering angle [rad], its tangent and the yaw rate [rad/s]. ref_x, ref_y, ref_h,
            sin_ref_h, cos_ref_h: (N,) reference pose of this step and its heading's sine / cosine. v_ref: (N,)
            reference speed at the end of the horizon, v_ref_stopped: (N,) bool v_ref <= the stopping speed.
            kappa: (N, horizon) reference curvatures. shift: (horizon,) [0, 1, ..., 1]. b2_before: (horizon,) k * dt
            (the steering-input column of the horizon's composed dynamics before step k). zeros3: (3, N, 1) zeros.
        row_group: the rows are independent calls of ``row_group`` rows each, whose bits to keep (:func:`atan2_rows`;
            0: one call).

    Returns:
        x, y, h, v, acceleration, steering angle, its tangent, steering rate, yaw rate, yaw acceleration after the
        step, (N,) each.

    Every value has the arithmetic of navsim's step, one operation at a time; what is batched (the three prefix
    sums, the seven horizon sums, the reference trigonometry of all steps) is elementwise or per row, so each
    element keeps its bits (``benchmarks/scorer_ab.py``).
    """
    # --- longitudinal one-step LQR (A = 1, B = horizon * dt); the error is navsim's row product 1 * v + 0 - v_ref
    # (1.0 * v is v bit for bit; the + 0.0 turns a -0.0 speed into +0.0 as navsim's sum does)
    B = c.horizon * c.dt
    gain = -1.0 / (B * c.q_lon * B + c.r_lon) * B * c.q_lon
    lat_err = -(x - ref_x) * sin_ref_h + (y - ref_y) * cos_ref_h
    dh = h - ref_h
    head_err = atan2_rows(torch.sin(dh), torch.cos(dh), row_group)
    stop = v_ref_stopped & (v <= c.stop_v)
    accel = torch.where(stop, -c.stop_gain * (v - v_ref), gain * ((v + 0.0) - v_ref))
    # --- lateral LQR over the horizon: the 10 steps e_{k+1} = S_k e_k + [0, 0, dt] u + [0, c_k, 0] with
    # S_k = I + a_k E01 + b_k E12 compose to a unit upper-triangular map, i.e. prefix sums over the horizon (the terms
    # of navsim's 3 x 3 products, summed in another association: float64 round-off).
    # v_prof_k = v + (the k-th prefix sum of accel * dt): the cumulative sum of [0, ad, ..., ad] (0 + ad = ad)
    v_prof = v[:, None] + torch.cumsum((accel * c.dt)[:, None] * shift, dim=-1)  # (N, horizon)
    a = v_prof * c.dt
    b = a / c.wheel_base
    g = -v_prof * kappa * c.dt
    terms = torch.stack([b, b * b2_before, g])  # (3, N, horizon): b, b1 increments, g
    # their exclusive prefix sums (0 first): the cumulative sums of the series shifted right by one
    before = torch.cumsum(torch.cat([zeros3, terms[..., :-1]], dim=-1), dim=-1)
    # the seven horizon sums in one reduction (each row is summed on its own, as a separate .sum(-1) would)
    sums = torch.cat([a[None], terms, a * before]).sum(-1)  # (7, N)
    A01, A12, B1, g1, A02, B0, g0 = sums.unbind(0)
    B2 = c.horizon * c.dt
    e0 = lat_err + A01 * head_err + A02 * steer + g0
    e1 = head_err + A12 * steer + g1
    e2 = steer + 0.0
    e1 = atan2_rows(torch.sin(e1), torch.cos(e1), row_group)
    e2 = atan2_rows(torch.sin(e2), torch.cos(e2), row_group)
    bq0, bq1, bq2 = B0 * c.q0, B1 * c.q1, B2 * c.q2
    inv = -1.0 / ((bq0 * B0 + bq1 * B1 + bq2 * B2) + c.r_lat)
    rate = inv * (bq0 * e0 + bq1 * e1 + bq2 * e2)
    rate = torch.where(stop, 0.0, rate)
    # --- kinematic bicycle about the rear axle, explicit Euler, first-order command filters
    ideal_steer = c.sim_dt * rate + steer
    new_accel = c.sim_dt / (c.sim_dt + c.tau_a) * (accel - ax) + ax
    new_steer_f = c.sim_dt / (c.sim_dt + c.tau_s) * (ideal_steer - steer) + steer
    new_rate = (new_steer_f - steer) / c.sim_dt
    x_new = x + v * torch.cos(h) * c.sim_dt
    y_new = y + v * torch.sin(h) * c.sim_dt
    h_new = torch.remainder(h + v * tan_steer / c.wheel_base * c.sim_dt + c.pi, 2.0 * c.pi) - c.pi
    v_new = v + new_accel * c.sim_dt
    steer_new = torch.clamp(steer + new_rate * c.sim_dt, -c.max_steer, c.max_steer)
    tan_new = torch.tan(steer_new)
    omega_new = v_new * tan_new / c.wheel_base
    omega_rate = (omega_new - omega) / c.sim_dt
    return x_new, y_new, h_new, v_new, new_accel, steer_new, tan_new, new_rate, omega_new, omega_rate


def _rollout_py(
    init: torch.Tensor,
    ref_all: torch.Tensor,
    v_ref_all: torch.Tensor,
    kappa_all: torch.Tensor,
    b2_before: torch.Tensor,
    c: StepConstants,
    row_group: int = 0,
) -> torch.Tensor:
    """All steps of :func:`tracker_bicycle_step`; the state is kept as separate (N,) tensors so a step costs few
    kernels. Returns (N, steps + 1, 11) states (``StateIndex`` columns; vy = ay = 0 by construction)."""
    steps = ref_all.shape[1] - 1
    x, y, h = init[:, 0], init[:, 1], init[:, 2]
    v, ax, steer, omega = init[:, 3], init[:, 5], init[:, 7], init[:, 9]
    tan_steer = torch.tan(steer)
    # what depends on the reference only, for every step at once; the heading column is strided as each step's
    # slice was, so its sine and cosine take the same (scalar) path element by element
    ref_x, ref_y, ref_h = ref_all[:, :steps, 0].unbind(1), ref_all[:, :steps, 1].unbind(1), ref_all[:, :steps, 2]
    sin_ref, cos_ref = torch.sin(ref_h).unbind(1), torch.cos(ref_h).unbind(1)
    ref_hs = ref_h.unbind(1)
    v_refs, stopped = v_ref_all.unbind(1), (v_ref_all <= c.stop_v).unbind(1)
    kappas = kappa_all.unbind(1)
    zeros = torch.zeros_like(x)
    zeros3 = torch.zeros((3, x.shape[0], 1), dtype=x.dtype, device=x.device)
    shift = torch.ones_like(b2_before)
    shift[0] = 0.0
    cols = [[init[:, j]] for j in range(11)]
    for i in range(steps):
        x, y, h, v, ax, steer, tan_steer, rate, omega, omega_rate = tracker_bicycle_step(
            x,
            y,
            h,
            v,
            ax,
            steer,
            tan_steer,
            omega,
            ref_x[i],
            ref_y[i],
            ref_hs[i],
            sin_ref[i],
            cos_ref[i],
            v_refs[i],
            stopped[i],
            kappas[i],
            shift,
            b2_before,
            zeros3,
            c,
            row_group,
        )
        for j, val in ((0, x), (1, y), (2, h), (3, v), (4, zeros), (5, ax), (6, zeros), (7, steer)):
            cols[j].append(val)
        for j, val in ((8, rate), (9, omega), (10, omega_rate)):
            cols[j].append(val)
    return torch.stack([torch.stack(col, dim=1) for col in cols], dim=-1)


with warnings.catch_warnings():  # torch 2.13 flags TorchScript as deprecated; it still runs, and compiles in ms
    warnings.simplefilter("ignore", DeprecationWarning)
    _rollout = torch.jit.script(_rollout_py)


def simulate(
    reference: torch.Tensor,
    initial_state: torch.Tensor,
    mode: ScoringMode = ScoringMode.NAVSIM,
    vehicle: VehicleParameters = PACIFICA,
    solver: str = "cholesky",
    fused: bool = True,
    row_group: int = 0,
) -> torch.Tensor:
    """Track reference poses with the batch LQR + kinematic bicycle for 40 steps of 0.1 s.

    Args:
        reference: (..., 41, 3) reference rear-axle poses, global. initial_state: (..., 11) state at t = 0.
        fused: run the TorchScript-compiled loop (default) or the same Python function eagerly.
        row_group: the flattened batch is consecutive groups of ``row_group`` trajectories (e.g. several scenes' 15
            PDM-Closed proposals) whose states must be those of one call per group, bit for bit (:func:`atan2_rows`);
            0: one call.

    Returns:
        (..., 41, 11) simulated states (index 0 = the initial state).
    """
    batch = reference.shape[:-2]
    ref = reference.reshape(-1, reference.shape[-2], 3)
    if row_group > 0 and ref.shape[0] % row_group:
        raise ValueError(f"simulate: {ref.shape[0]} trajectories are not whole groups of row_group={row_group}")
    init = initial_state.expand(batch + initial_state.shape[-1:]).reshape(-1, initial_state.shape[-1])
    velocity, curvature = velocity_curvature_profiles(ref, INTERVAL, mode, solver, row_group)  # (N, 40) each
    num = velocity.shape[1]
    steps = torch.arange(NUM_POSES, device=ref.device)
    ref_idx = torch.clamp(steps + TRACKING_HORIZON, max=num - 1)  # (40,) end of each step's horizon
    window = torch.minimum(steps[:, None] + torch.arange(TRACKING_HORIZON, device=ref.device)[None], ref_idx[:, None])
    kappa_all = curvature[:, window]  # (N, 40, 10)
    v_ref_all = velocity[:, ref_idx]  # (N, 40)
    b2_before = torch.arange(TRACKING_HORIZON, dtype=ref.dtype, device=ref.device) * INTERVAL
    run = _rollout if fused else _rollout_py
    states = run(init, ref[:, : NUM_POSES + 1], v_ref_all, kappa_all, b2_before, step_constants(vehicle), row_group)
    return states.reshape(batch + (NUM_POSES + 1, initial_state.shape[-1]))
