"""Agents by name (explicit registry, no import-time side effects)."""

from __future__ import annotations

from typing import Callable

from prodrive.agents.base import AbstractAgent
from prodrive.agents.baselines import (
    ConstantTurnRateAgent,
    ConstantVelocityAgent,
    EgoStatusMLPAgent,
    HumanAgent,
    PDMClosedAgent,
)
from prodrive.agents.prodrive_agent import ProDriveAgent, TransfuserAgent
from prodrive.errors import ConfigError

AGENTS: dict[str, Callable[..., AbstractAgent]] = {
    "constant_velocity": ConstantVelocityAgent,
    "constant_turn_rate": ConstantTurnRateAgent,
    "human": HumanAgent,
    "pdm_closed": PDMClosedAgent,
    "ego_status_mlp": EgoStatusMLPAgent,
    "prodrive": ProDriveAgent,
    "transfuser": TransfuserAgent,
    "ltf": lambda checkpoint=None: TransfuserAgent(checkpoint, latent=True),
}
TAKES_CHECKPOINT = {"ego_status_mlp", "prodrive", "transfuser", "ltf"}


def build_agent(name: str, checkpoint: str | None = None) -> AbstractAgent:
    if name not in AGENTS:
        raise ConfigError(f"unknown agent {name!r}; available: {sorted(AGENTS)}")
    if name in TAKES_CHECKPOINT:
        return AGENTS[name](checkpoint)
    if checkpoint is not None:
        raise ConfigError(f"agent {name!r} takes no checkpoint")
    return AGENTS[name]()
