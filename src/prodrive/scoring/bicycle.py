"""Kinematic bicycle model about the rear axle (…/pdm_planner/simulation/batch_kinematic_bicycle.py@v1.1)."""

from __future__ import annotations

import math

import torch

from prodrive.scoring.config import StateIndex
from prodrive.scoring.geometry import principal_value

MAX_STEERING_ANGLE = math.pi / 3.0  # [rad]
ACCEL_TIME_CONSTANT = 0.2  # [s]
STEERING_TIME_CONSTANT = 0.05  # [s]


def propagate(
    states: torch.Tensor, accel_cmd: torch.Tensor, rate_cmd: torch.Tensor, dt: float, wheel_base: float
) -> torch.Tensor:
    """One explicit-Euler step with first-order command filters.

    Args:
        states: (N, 11) current states. accel_cmd, rate_cmd: (N,) commands. dt: step [s].

    Returns:
        (N, 11) next states (vy = 0, ay = 0 by construction).
    """
    S = StateIndex
    accel = states[:, S.ACCELERATION_X]
    steer = states[:, S.STEERING_ANGLE]
    ideal_steer = dt * rate_cmd + steer
    new_accel = dt / (dt + ACCEL_TIME_CONSTANT) * (accel_cmd - accel) + accel
    new_steer_f = dt / (dt + STEERING_TIME_CONSTANT) * (ideal_steer - steer) + steer
    new_rate = (new_steer_f - steer) / dt
    v = states[:, S.VELOCITY_X]
    h = states[:, S.HEADING]
    x_dot = v * torch.cos(h)
    y_dot = v * torch.sin(h)
    h_dot = v * torch.tan(steer) / wheel_base
    out = states.clone()
    out[:, S.X] = states[:, S.X] + x_dot * dt
    out[:, S.Y] = states[:, S.Y] + y_dot * dt
    out[:, S.HEADING] = principal_value(states[:, S.HEADING] + h_dot * dt)
    out[:, S.VELOCITY_X] = v + new_accel * dt
    out[:, S.VELOCITY_Y] = 0.0
    out[:, S.STEERING_ANGLE] = torch.clamp(steer + new_rate * dt, -MAX_STEERING_ANGLE, MAX_STEERING_ANGLE)
    out[:, S.ANGULAR_VELOCITY] = out[:, S.VELOCITY_X] * torch.tan(out[:, S.STEERING_ANGLE]) / wheel_base
    out[:, S.ACCELERATION_X] = new_accel
    out[:, S.ACCELERATION_Y] = 0.0
    out[:, S.ANGULAR_ACCELERATION] = (out[:, S.ANGULAR_VELOCITY] - states[:, S.ANGULAR_VELOCITY]) / dt
    out[:, S.STEERING_RATE] = new_rate
    return out
