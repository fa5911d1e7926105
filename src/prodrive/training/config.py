"""Training configuration: frozen dataclasses with ``key=value`` overrides in navsim's spirit (unknown keys are errors).

``model=prodrive model.preset=small model.num_proposals=32 train.max_epochs=15 loss.lambda_div=0.05``: ``model=NAME``
picks the agent; ``model.<field>`` sets a field of :class:`ModelConfig` or, for ProDrive, of
:class:`~prodrive.models.prodrive_config.ProDriveConfig` (applied on top of the preset).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any

from prodrive.configuration import check_keys, coerce
from prodrive.errors import ConfigError
from prodrive.models.prodrive_config import ProDriveConfig, config_from_dict, prodrive_config
from prodrive.models.status import STATUS_INPUTS

AGENTS = ("ego_status_mlp", "prodrive", "transfuser", "ltf")


@dataclass(frozen=True)
class DataConfig:
    data: str = ""  # dataset root (default $OPENSCENE_DATA_ROOT)
    split: str = "synthetic_train"
    val_fraction: float = 0.1  # fraction of logs held out for validation
    metric_cache: str = ""  # metric cache of the training split (online PDM targets); required by prodrive
    feature_cache: str = ""  # training cache root (default <out>/feature_cache)
    anchors: str = ""  # (N, 8, 3) .npy of ``prodrive anchors`` (sim_target=anchor)
    anchor_table: str = ""  # folder of ``prodrive anchor-scores`` (sim_target=anchor)
    limit_scenes: int = 0  # use only the first N training scenes (0 = all)
    # scene-filter YAML whose tokens the training scenes are narrowed to (e.g. the world's synthetic_navtrain.yaml, as
    # navsim trains on navtrain); validation logs unchanged (training/splits.py); "" = every scene of the split
    train_filter: str = ""
    verify_metric_cache: bool = True  # check every metric-cache file read against the manifest's SHA-256


@dataclass(frozen=True)
class TrainConfig:
    max_epochs: int = 20
    max_time_minutes: float = 0.0  # stop after this wall time (0 = no limit); the last checkpoint is kept
    batch_size: int = 64
    lr: float = 1e-4  # Ego Module (and the baselines)
    lr_env: float = 1e-5  # Environment Module (paper: 1e-5)
    warmup_steps: int = 0  # linear warm-up of the rate over the first N steps (training/lr_schedule.py)
    lr_schedule: str = "constant"  # or cosine: decays to 0 at the end of the budget (training/lr_schedule.py)
    seed: int = 0
    num_workers: int = 0
    accelerator: str = "auto"
    devices: str = "auto"
    num_nodes: int = 1
    strategy: str = "auto"
    precision: str = "32-true"
    gradient_clip_val: float = 0.0
    num_threads: int = 1
    log_every_n_steps: int = 10
    checkpoint_every_n_steps: int = 0  # also refresh last.ckpt every N steps (0 = at epoch ends only)
    # exponential moving average of the weights, updated every step (Lightning's EMAWeightAveraging); validation and
    # the checkpoints' state_dict (what agents load) use the average; 0 = off
    ema_decay: float = 0.0
    # TransFuser / LTF: probability, per training sample, that the acceleration entries of the ego status are zeroed
    # (validation and driving always see them): a curve's lateral acceleration at t = 0 predicts most of the 4 s
    # plan, so the road would have to be read from the sensors (docs/benchmarks.md, "Twice the budget, and where the
    # planners take a curve from"; not chosen there)
    accel_dropout: float = 0.0
    logger: str = "csv"  # csv or tensorboard
    progress: bool = True


@dataclass(frozen=True)
class LossConfig:
    """Weights of docs/model.md (ProDrive; TransFuser's four weights for the baselines)."""

    traj: float = 1.0
    gamma: float = 0.1  # stage weighting of the WTA loss
    lambda_div: float = 0.1
    final: float = 1.0  # PDMS BCE of the ego scorer
    sub: float = 0.0  # sub-score BCE of the ego scorer
    valid: float = 1.0
    state: float = 0.1
    area: float = 2.0
    bev: float = 1.0  # ego auxiliary BEV CE
    det_cls: float = 1.0
    det_box: float = 0.1
    im: float = 1.0
    sim: float = 1.0
    align: float = 1.0
    align_norm: str = "minmax"  # or pdms
    cur: float = 10.0
    fut: float = 0.1
    focal_alpha: float = 0.5
    focal_gamma: float = 2.0
    sim_target: str = "online"  # online (exact per-proposal PDM sub-scores) or anchor (nearest-anchor table row)
    future_proposal: str = "random"  # random (WoTE), selected, nearest_gt
    # TransFuser / LTF (navsim TransfuserConfig)
    tf_trajectory: float = 10.0
    tf_agent_class: float = 10.0
    tf_agent_box: float = 1.0
    tf_bev: float = 10.0


@dataclass(frozen=True)
class ModelConfig:
    agent: str = "ego_status_mlp"
    preset: str = "paper"  # prodrive / transfuser / ltf sizes: paper, small, ci
    hidden_dim: int = 512  # ego_status_mlp
    transfuser_input: str = (
        "lidar"  # transfuser: lidar, or privileged (the ground-truth BEV; a perception-free ceiling)
    )
    transfuser_bev_stride: int = 32  # transfuser / ltf: 32 (navsim's BEV tokens) or 16 (twice as fine, one FPN step)
    # ego_status_mlp / transfuser / ltf: the parts of the ego status the model sees, at training and inference
    # (models/status.py: full, no_acceleration, no_lateral_acceleration, no_longitudinal_acceleration, no_command)
    status_inputs: str = "full"
    prodrive: ProDriveConfig = field(default_factory=ProDriveConfig)


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything one ``prodrive train`` run uses; checked by :func:`validate` whenever one is built."""

    data: DataConfig = field(default_factory=DataConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)

    def __post_init__(self) -> None:
        validate(self)


#: The paper's training recipe (Sec. 4, implementation details), applied under every ``model=prodrive`` run of the
#: ``paper`` preset before the user's overrides (which win): 15 epochs, batch 16 per GPU with DDP over the visible
#: GPUs (the paper: 8), bf16 mixed precision, 8 loader workers, and simulation targets from the nearest anchor's
#: precomputed metrics (``prodrive anchors`` + ``prodrive anchor-scores``; ``loss.sim_target=online`` is the
#: documented alternative the CPU presets use).
PAPER_RECIPE = (
    "train.max_epochs=15",
    "train.batch_size=16",
    "train.strategy=ddp",
    "train.precision=bf16-mixed",
    "train.num_workers=8",
    "loss.sim_target=anchor",
)

#: model fields that only some agents have (overriding them for another agent is an error)
_APPLIES_TO = {
    "hidden_dim": ("ego_status_mlp",),
    "transfuser_input": ("transfuser",),
    "transfuser_bev_stride": ("transfuser", "ltf"),
    "status_inputs": ("ego_status_mlp", "transfuser", "ltf"),
    "preset": ("prodrive", "transfuser", "ltf"),
}
CHOICES = {
    ("model", "transfuser_input"): ("lidar", "privileged"),
    ("model", "transfuser_bev_stride"): (32, 16),
    ("model", "status_inputs"): tuple(STATUS_INPUTS),
    ("loss", "sim_target"): ("online", "anchor"),
    ("loss", "future_proposal"): ("random", "selected", "nearest_gt"),
    ("loss", "align_norm"): ("minmax", "pdms"),
    ("train", "logger"): ("csv", "tensorboard"),
    ("train", "lr_schedule"): ("constant", "cosine"),
}


def validate(cfg: ExperimentConfig) -> None:
    """Every cross-field and value check of an experiment config (the model's own are ProDriveConfig's)."""
    if cfg.model.agent not in AGENTS:
        raise ConfigError(f"unknown model {cfg.model.agent!r}; trainable agents: {list(AGENTS)}")
    for (section, name), allowed in CHOICES.items():
        value = getattr(getattr(cfg, section), name)
        if value not in allowed:
            raise ConfigError(f"{section}.{name} must be one of {list(allowed)}, got {value!r}")
    if not 0.0 <= cfg.train.ema_decay < 1.0:
        raise ConfigError(f"train.ema_decay must be in [0, 1), got {cfg.train.ema_decay}")
    if not 0.0 <= cfg.train.accel_dropout <= 1.0:
        raise ConfigError(f"train.accel_dropout must be in [0, 1], got {cfg.train.accel_dropout}")
    if cfg.train.accel_dropout > 0.0 and cfg.model.agent not in ("transfuser", "ltf"):
        raise ConfigError(f"train.accel_dropout applies to model=transfuser / ltf only, not {cfg.model.agent!r}")
    if cfg.model.transfuser_input == "privileged" and cfg.model.agent != "transfuser":
        raise ConfigError(
            f"model.transfuser_input=privileged applies to model=transfuser only, not {cfg.model.agent!r}"
        )


def apply_overrides(cfg: ExperimentConfig, overrides: list[str]) -> ExperimentConfig:
    """``["model=prodrive", "train.max_epochs=3", "model.num_proposals=32"]`` -> a new config.

    ``model.preset`` is applied before the other ProDrive fields whatever the order; ProDrive's ``paper`` preset
    brings :data:`PAPER_RECIPE` first. Unknown sections or keys raise :class:`ConfigError` naming the key and what
    exists; keys that do not apply to the chosen agent too.
    """
    pairs = []
    final = dict(item.split("=", 1) for item in overrides if "=" in item)
    agent = final.get("model", final.get("model.agent", cfg.model.agent))
    if agent == "prodrive" and final.get("model.preset", cfg.model.preset) == "paper":
        overrides = list(PAPER_RECIPE) + list(overrides)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like section.key=value (or model=NAME)")
        pairs.append(tuple(item.split("=", 1)))
    pairs.sort(key=lambda kv: 0 if kv[0] in ("model", "model.agent") else 1 if kv[0] == "model.preset" else 2)
    pd_fields = {f.name for f in fields(ProDriveConfig)}
    pd_over: dict[str, Any] = {}
    agent = next((v for k, v in pairs if k in ("model", "model.agent")), cfg.model.agent)
    for key, value in pairs:
        if key == "model":
            key = "model.agent"
        if "." not in key:
            raise ConfigError(f"override {key}={value} must name a section ({[f.name for f in fields(cfg)]})")
        section, name = key.split(".", 1)
        if section not in {f.name for f in fields(cfg)}:
            raise ConfigError(f"unknown config section {section!r} in {key}; sections: {[f.name for f in fields(cfg)]}")
        sub = getattr(cfg, section)
        known = {f.name for f in fields(sub)} - {"prodrive"}
        if section == "model" and name not in known and name in pd_fields:
            if agent != "prodrive":
                raise ConfigError(f"{key} is a ProDrive field; it does not apply to model={agent}")
            pd_over[name] = coerce(value, getattr(cfg.model.prodrive, name), key)
            continue
        if name not in known:
            extra = " (and the ProDrive fields, see prodrive_config.py)" if section == "model" else ""
            raise ConfigError(f"unknown config key {key!r}; {section} has {sorted(known)}{extra}")
        if section == "model" and agent not in _APPLIES_TO.get(name, (agent,)):
            raise ConfigError(f"{key} applies to model={' / '.join(_APPLIES_TO[name])} only, not {agent}")
        if key == "model.agent" and value not in AGENTS:
            raise ConfigError(f"unknown model {value!r}; trainable agents: {list(AGENTS)}")
        sub = dataclasses.replace(sub, **{name: coerce(value, getattr(sub, name), key)})
        cfg = dataclasses.replace(cfg, **{section: sub})
        if key == "model.preset":
            cfg = dataclasses.replace(
                cfg, model=dataclasses.replace(cfg.model, prodrive=prodrive_config(cfg.model.preset))
            )
    if pd_over:
        cfg = dataclasses.replace(
            cfg, model=dataclasses.replace(cfg.model, prodrive=dataclasses.replace(cfg.model.prodrive, **pd_over))
        )
    return cfg


def to_dict(cfg: ExperimentConfig) -> dict:
    return dataclasses.asdict(cfg)


def from_dict(d: dict) -> ExperimentConfig:
    """Inverse of :func:`to_dict` (checkpoints and ``config.json``); unknown keys are errors."""

    def build(cls, values: dict):
        check_keys(cls, values, cls.__name__)
        kw = {}
        for name, v in values.items():
            like = getattr(cls(), name) if name != "prodrive" else None
            if name == "prodrive":
                kw[name] = config_from_dict(v)
            elif dataclasses.is_dataclass(like):
                kw[name] = build(type(like), v)
            elif isinstance(like, tuple):
                kw[name] = tuple(tuple(x) if isinstance(x, list) else x for x in v)
            else:
                kw[name] = v
        return cls(**kw)

    return build(ExperimentConfig, d)
