"""EgoStatusMLP (navsim/agents/ego_status_mlp_agent.py@v1.1): ego status (8,) -> 8 future poses."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from prodrive.models.status import STATUS_INPUTS, hide_status


@dataclass(frozen=True)
class EgoMLPConfig:
    hidden_dim: int = 512
    num_poses: int = 8
    status_inputs: str = "full"  # the status parts it sees (models/status.py: full, no_acceleration, ...)

    def __post_init__(self) -> None:
        if self.status_inputs not in STATUS_INPUTS:
            raise ValueError(f"status_inputs must be one of {list(STATUS_INPUTS)}, got {self.status_inputs!r}")


class EgoStatusMLP(nn.Module):
    """Linear 8->H, ReLU, H->H, ReLU, H->H, ReLU, H->T*3; input ``[v(2), a(2), command(4)]``."""

    def __init__(self, cfg: EgoMLPConfig = EgoMLPConfig()) -> None:
        super().__init__()
        self.cfg = cfg
        h = cfg.hidden_dim
        self.mlp = nn.Sequential(
            nn.Linear(8, h),
            nn.ReLU(),
            nn.Linear(h, h),
            nn.ReLU(),
            nn.Linear(h, h),
            nn.ReLU(),
            nn.Linear(h, cfg.num_poses * 3),
        )

    def forward(self, ego_status: torch.Tensor) -> torch.Tensor:
        """(B, 8) -> (B, T, 3) x, y [m], heading [rad]; ego rear-axle frame."""
        return self.mlp(hide_status(ego_status, "ego_mlp", self.cfg.status_inputs)).view(-1, self.cfg.num_poses, 3)
