"""Closed-loop re-simulation of reference trajectories (navsim ``PDMSimulator.simulate_proposals``).

The per-step tracker (…/batch_lqr.py) and kinematic bicycle (…/batch_kinematic_bicycle.py) are fused into one
TorchScript function so the 40-step recurrence costs few interpreter round trips; the arithmetic is the one of
:mod:`prodrive.scoring.tracker` and :mod:`prodrive.scoring.bicycle` (which stay as the readable reference and are
tested to give the same states).
"""

from __future__ import annotations

import math
import warnings

import torch

from prodrive.scoring.bicycle import ACCEL_TIME_CONSTANT, MAX_STEERING_ANGLE, STEERING_TIME_CONSTANT, propagate
from prodrive.scoring.config import INTERVAL, NUM_POSES, PACIFICA, SIM_DT, ScoringMode, VehicleParameters
from prodrive.scoring.tracker import (
    Q_LATERAL,
    Q_LONGITUDINAL,
    R_LATERAL,
    R_LONGITUDINAL,
    STOPPING_GAIN,
    STOPPING_VELOCITY,
    TRACKING_HORIZON,
    LQRTracker,
)


def _fused_rollout_py(
    init: torch.Tensor,
    ref_all: torch.Tensor,
    v_ref_all: torch.Tensor,
    kappa_all: torch.Tensor,
    b2_before: torch.Tensor,
    dt: float,
    sim_dt: float,
    wheel_base: float,
    horizon: int,
    q_lon: float,
    r_lon: float,
    q0: float,
    q1: float,
    q2: float,
    r_lat: float,
    stop_v: float,
    stop_gain: float,
    tau_a: float,
    tau_s: float,
    max_steer: float,
    pi: float,
) -> torch.Tensor:
    """All 40 tracker + bicycle steps; the state is kept as separate (N,) tensors so a step costs few kernels."""
    x, y, h = init[:, 0], init[:, 1], init[:, 2]
    v, ax, steer, omega = init[:, 3], init[:, 5], init[:, 7], init[:, 9]
    zeros = torch.zeros_like(x)
    zero_col = zeros[:, None]
    rows = [init]
    B = horizon * dt
    inverse = -1.0 / (B * q_lon * B + r_lon)
    steps = ref_all.shape[1] - 1
    for i in range(steps):
        ref = ref_all[:, i]
        v_ref = v_ref_all[:, i]
        kappa = kappa_all[:, i]
        # --- tracker: errors w.r.t. the reference pose of this step
        x_err = x - ref[:, 0]
        y_err = y - ref[:, 1]
        h_ref = ref[:, 2]
        lat_err = -x_err * torch.sin(h_ref) + y_err * torch.cos(h_ref)
        dh = h - h_ref
        head_err = torch.atan2(torch.sin(dh), torch.cos(dh))
        stop = (v_ref <= stop_v) & (v <= stop_v)
        err = 1.0 * v + 0.0 - v_ref
        accel = torch.where(stop, -stop_gain * (v - v_ref), inverse * B * q_lon * err)
        # lateral LQR over the 10-step horizon (prefix-sum composition, see tracker._lateral)
        c0 = torch.cumsum(accel[:, None].expand(-1, horizon) * dt, dim=-1)
        v_prof = v[:, None] + torch.cat([zero_col, c0[:, :-1]], dim=-1)
        a = v_prof * dt
        b = v_prof * dt / wheel_base
        c = -v_prof * kappa * dt
        b_before = torch.cat([zero_col, torch.cumsum(b, -1)[:, :-1]], -1)
        b1_inc = b * b2_before
        b1_before = torch.cat([zero_col, torch.cumsum(b1_inc, -1)[:, :-1]], -1)
        g1_before = torch.cat([zero_col, torch.cumsum(c, -1)[:, :-1]], -1)
        A01, A12, A02 = a.sum(-1), b.sum(-1), (a * b_before).sum(-1)
        B0, B1 = (a * b1_before).sum(-1), b1_inc.sum(-1)
        B2 = horizon * dt
        g0, g1 = (a * g1_before).sum(-1), c.sum(-1)
        e0 = lat_err + A01 * head_err + A02 * steer + g0
        e1 = head_err + A12 * steer + g1
        e2 = steer + 0.0
        e1 = torch.atan2(torch.sin(e1), torch.cos(e1))
        e2 = torch.atan2(torch.sin(e2), torch.cos(e2))
        bq0, bq1, bq2 = B0 * q0, B1 * q1, B2 * q2
        inv = -1.0 / ((bq0 * B0 + bq1 * B1 + bq2 * B2) + r_lat)
        rate = inv * (bq0 * e0 + bq1 * e1 + bq2 * e2)
        rate = torch.where(stop, zeros, rate)
        # --- kinematic bicycle with first-order command filters
        ideal_steer = sim_dt * rate + steer
        new_accel = sim_dt / (sim_dt + tau_a) * (accel - ax) + ax
        new_steer_f = sim_dt / (sim_dt + tau_s) * (ideal_steer - steer) + steer
        new_rate = (new_steer_f - steer) / sim_dt
        x_new = x + v * torch.cos(h) * sim_dt
        y_new = y + v * torch.sin(h) * sim_dt
        h_new = torch.remainder(h + v * torch.tan(steer) / wheel_base * sim_dt + pi, 2.0 * pi) - pi
        v_new = v + new_accel * sim_dt
        steer_new = torch.clamp(steer + new_rate * sim_dt, -max_steer, max_steer)
        omega_new = v_new * torch.tan(steer_new) / wheel_base
        omega_rate = (omega_new - omega) / sim_dt
        rows.append(
            torch.stack(
                [x_new, y_new, h_new, v_new, zeros, new_accel, zeros, steer_new, new_rate, omega_new, omega_rate], dim=1
            )
        )
        x, y, h, v, ax, steer, omega = x_new, y_new, h_new, v_new, new_accel, steer_new, omega_new
    return torch.stack(rows, dim=1)


with warnings.catch_warnings():  # torch 2.13 flags TorchScript as deprecated; it still runs, and compiles in ms
    warnings.simplefilter("ignore", DeprecationWarning)
    _fused_rollout = torch.jit.script(_fused_rollout_py)


def simulate(
    reference: torch.Tensor,
    initial_state: torch.Tensor,
    mode: ScoringMode = ScoringMode.NAVSIM,
    vehicle: VehicleParameters = PACIFICA,
    solver: str = "cholesky",
    fused: bool = True,
) -> torch.Tensor:
    """Track reference poses with the batch LQR + kinematic bicycle for 40 steps of 0.1 s.

    Args:
        reference: (..., 41, 3) reference rear-axle poses, global. initial_state: (..., 11) state at t = 0.
        fused: use the TorchScript step (default) or the step-by-step reference implementation.

    Returns:
        (..., 41, 11) simulated states (index 0 = the initial state).
    """
    batch = reference.shape[:-2]
    ref = reference.reshape(-1, reference.shape[-2], 3)
    init = initial_state.expand(batch + initial_state.shape[-1:]).reshape(-1, initial_state.shape[-1])
    tracker = LQRTracker.fit(ref, INTERVAL, vehicle.wheel_base, mode, solver)
    out = [init]
    cur = init
    if fused:
        num = tracker.velocity.shape[1]
        steps = torch.arange(NUM_POSES, device=ref.device)
        ref_idx = torch.clamp(steps + TRACKING_HORIZON, max=num - 1)  # (40,)
        window = torch.minimum(
            steps[:, None] + torch.arange(TRACKING_HORIZON, device=ref.device)[None], ref_idx[:, None]
        )
        kappa_all = tracker.curvature[:, window]  # (N, 40, 10)
        v_ref_all = tracker.velocity[:, ref_idx]  # (N, 40)
        b2_before = torch.arange(TRACKING_HORIZON, dtype=ref.dtype, device=ref.device) * INTERVAL
        states = _fused_rollout(
            init,
            ref[:, : NUM_POSES + 1],
            v_ref_all,
            kappa_all,
            b2_before,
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
        return states.reshape(batch + (NUM_POSES + 1, initial_state.shape[-1]))
    else:
        for i in range(NUM_POSES):
            accel, rate = tracker.commands(i, cur)
            cur = propagate(cur, accel, rate, SIM_DT, vehicle.wheel_base)
            out.append(cur)
    return torch.stack(out, dim=1).reshape(batch + (NUM_POSES + 1, initial_state.shape[-1]))
