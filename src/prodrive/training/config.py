"""Training configuration: frozen dataclasses with ``key=value`` overrides (unknown keys are errors)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any

from prodrive.errors import ConfigError


@dataclass(frozen=True)
class DataConfig:
    data: str = ""  # dataset root (default $OPENSCENE_DATA_ROOT)
    split: str = "synthetic_train"
    val_fraction: float = 0.1  # fraction of logs held out for validation


@dataclass(frozen=True)
class TrainConfig:
    max_epochs: int = 20
    batch_size: int = 64
    lr: float = 1e-4
    seed: int = 0
    num_workers: int = 0
    accelerator: str = "auto"
    devices: str = "auto"
    strategy: str = "auto"
    precision: str = "32-true"
    gradient_clip_val: float = 0.0
    num_threads: int = 1


@dataclass(frozen=True)
class ModelConfig:
    agent: str = "ego_status_mlp"
    hidden_dim: int = 512


@dataclass(frozen=True)
class ExperimentConfig:
    data: DataConfig = field(default_factory=DataConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    model: ModelConfig = field(default_factory=ModelConfig)


def _coerce(value: str, like: Any) -> Any:
    if isinstance(like, bool):
        if value.lower() in ("true", "1", "yes"):
            return True
        if value.lower() in ("false", "0", "no"):
            return False
        raise ConfigError(f"expected a boolean, got {value!r}")
    try:
        return type(like)(value) if like is not None else value
    except ValueError:
        raise ConfigError(f"expected {type(like).__name__}, got {value!r}") from None


def apply_overrides(cfg: ExperimentConfig, overrides: list[str]) -> ExperimentConfig:
    """``["train.max_epochs=3", "model.hidden_dim=64"]`` -> a new config; unknown sections or keys raise ConfigError."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like section.key=value")
        key, value = item.split("=", 1)
        if "." not in key:
            raise ConfigError(f"override {item!r} must name a section (data, train, model)")
        section, name = key.split(".", 1)
        if section not in {f.name for f in fields(cfg)}:
            raise ConfigError(f"unknown config section {section!r} in {item!r}; sections: {[f.name for f in fields(cfg)]}")
        sub = getattr(cfg, section)
        known = {f.name: f for f in fields(sub)}
        if name not in known:
            raise ConfigError(f"unknown config key {key!r}; {section} has {sorted(known)}")
        sub = dataclasses.replace(sub, **{name: _coerce(value, getattr(sub, name))})
        cfg = dataclasses.replace(cfg, **{section: sub})
    return cfg


def to_dict(cfg: ExperimentConfig) -> dict:
    return dataclasses.asdict(cfg)
