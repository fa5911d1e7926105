"""navsim's (8,) ego status vector, its two layouts, and the ablations that hide parts of it (docs/model.md,
"Ego-status ablations").

EgoStatusMLP reads ``[vx, vy, ax, ay, command(4)]``, TransFuser ``[command(4), vx, vy, ax, ay]`` (navsim v1.1's
``ego_status_feature`` and ``transfuser_features``): velocity [m/s] and acceleration [m/s^2] in the ego frame, the
driving command one-hot (left, straight, right, unknown). ``model.status_inputs`` hides entries from a model, at
training and inference alike (the model zeroes them in ``forward``, so the checkpoint carries the choice): how much
of a plan the status alone carries is what separates a world where the ego status predicts the future from one where
the sensors must.
"""

from __future__ import annotations

import torch

#: entry indices of each named part of the status, per layout
STATUS_LAYOUT: dict[str, dict[str, tuple[int, ...]]] = {
    "ego_mlp": {
        "velocity": (0, 1),
        "longitudinal_acceleration": (2,),
        "lateral_acceleration": (3,),
        "command": (4, 5, 6, 7),
    },
    "transfuser": {
        "command": (0, 1, 2, 3),
        "velocity": (4, 5),
        "longitudinal_acceleration": (6,),
        "lateral_acceleration": (7,),
    },
}

#: ``model.status_inputs`` -> the parts of the status hidden from the model
STATUS_INPUTS: dict[str, tuple[str, ...]] = {
    "full": (),
    "no_acceleration": ("longitudinal_acceleration", "lateral_acceleration"),
    "no_lateral_acceleration": ("lateral_acceleration",),
    "no_longitudinal_acceleration": ("longitudinal_acceleration",),
    "no_command": ("command",),
}


def hidden_entries(layout: str, status_inputs: str) -> tuple[int, ...]:
    """The indices of the (8,) status that ``status_inputs`` hides in ``layout`` ("ego_mlp" or "transfuser")."""
    if layout not in STATUS_LAYOUT:
        raise ValueError(f"status layout must be one of {sorted(STATUS_LAYOUT)}, got {layout!r}")
    if status_inputs not in STATUS_INPUTS:
        raise ValueError(f"status_inputs must be one of {list(STATUS_INPUTS)}, got {status_inputs!r}")
    parts = STATUS_LAYOUT[layout]
    return tuple(sorted(i for part in STATUS_INPUTS[status_inputs] for i in parts[part]))


def hide_status(status: torch.Tensor, layout: str, status_inputs: str) -> torch.Tensor:
    """``status`` (..., 8) with the entries ``status_inputs`` hides set to 0 (a new tensor when any is hidden)."""
    idx = hidden_entries(layout, status_inputs)
    if not idx:
        return status
    out = status.clone()
    out[..., list(idx)] = 0.0
    return out
