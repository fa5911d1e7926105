"""Closed-loop re-simulation of reference trajectories (navsim ``PDMSimulator.simulate_proposals``)."""

from __future__ import annotations

import torch

from prodrive.scoring.bicycle import propagate
from prodrive.scoring.config import INTERVAL, NUM_POSES, PACIFICA, SIM_DT, ScoringMode, VehicleParameters
from prodrive.scoring.tracker import LQRTracker


def simulate(reference: torch.Tensor, initial_state: torch.Tensor, mode: ScoringMode = ScoringMode.NAVSIM,
             vehicle: VehicleParameters = PACIFICA, solver: str = "cholesky") -> torch.Tensor:
    """Track reference poses with the batch LQR + kinematic bicycle for 40 steps of 0.1 s.

    Args:
        reference: (..., 41, 3) reference rear-axle poses, global. initial_state: (..., 11) state at t = 0.

    Returns:
        (..., 41, 11) simulated states (index 0 = the initial state).
    """
    batch = reference.shape[:-2]
    ref = reference.reshape(-1, reference.shape[-2], 3)
    init = initial_state.expand(batch + initial_state.shape[-1:]).reshape(-1, initial_state.shape[-1])
    tracker = LQRTracker.fit(ref, INTERVAL, vehicle.wheel_base, mode, solver)
    out = [init]
    cur = init
    for i in range(NUM_POSES):
        accel, rate = tracker.commands(i, cur)
        cur = propagate(cur, accel, rate, SIM_DT, vehicle.wheel_base)
        out.append(cur)
    return torch.stack(out, dim=1).reshape(batch + (NUM_POSES + 1, initial_state.shape[-1]))
