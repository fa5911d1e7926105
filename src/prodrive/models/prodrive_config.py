"""ProDrive model configuration and its presets (``paper``, ``small``, ``ci``).

Every size, switch and ablation of docs/model.md is a field here; the training CLI overrides them as
``model.<field>=value`` (unknown keys are errors). Presets: docs/model.md.
"""

from __future__ import annotations

from dataclasses import dataclass

from prodrive.configuration import check_keys
from prodrive.errors import ConfigError


@dataclass(frozen=True)
class ProDriveConfig:
    """Sizes, switches and ablations of the ProDrive model (defaults = the paper / design doc)."""

    # --- ego queries (paper Sec. 3.2)
    num_proposals: int = 64  # K
    num_poses: int = 8  # T (0.5 s each)
    d_model: int = 256
    num_heads: int = 8
    ffn_dim: int = 1024
    head_dim: int = 1024  # hidden width of iPad's head MLPs
    num_stages: int = 4  # L refinement stages (one shared refiner)
    self_attention: str = "deformable"  # iPad's token-grid deformable attention, or "mha"
    self_attn_points: int = 4
    # how MLP_traj's 3 outputs per token become a pose: "waypoints" (the paper: x, y, heading directly) or
    # "kinematic" (acceleration in (-4.0, 2.4) m/s^2 and yaw rate in (-0.9, 0.9) rad/s per 0.5 s step, integrated
    # from the ego's current speed: smooth and within navsim's comfort bounds by construction)
    trajectory_decoding: str = "waypoints"
    # --- ego cameras and image backbone
    ego_cameras: tuple[str, ...] = ("cam_b0", "cam_f0", "cam_l0", "cam_r0")
    ego_image_hw: tuple[int, int] = (448, 768)  # (H, W) after resizing
    ego_backbone_layers: tuple[int, ...] = (3, 4, 6, 3)  # ResNet-34
    ego_backbone_widths: tuple[int, ...] = (64, 128, 256, 512)
    ego_feature_levels: int = 1  # last n ResNet stages fed to the cross-attention
    cross_attn_heights: tuple[float, ...] = (-2.0, 2.0 / 3.0, 10.0 / 3.0, 6.0)  # [m] 4 corners x these = 16 points
    box_margin: tuple[float, float] = (0.25, 0.1)  # [m] added to the half length / half width
    grid_mask_prob: float = (
        0.7  # GridMask on the ego camera images in training (iPad: p 0.7, ratio 0.5, mode 1); 0 = off
    )
    grid_mask_ratio: float = 0.5
    grid_mask_mode: int = 1
    # --- ego heads
    num_key_agents: int = 2  # first at-fault collision agent, first TTC agent
    sim_steps: int = 40  # 0.1 s steps of the PDM simulation
    ego_bev_head: bool = True
    ego_detection_head: bool = True
    num_detections: int = 30
    bev_classes: int = 7  # TransFuser's BEV semantic classes
    bev_map_hw: tuple[int, int] = (128, 256)
    # --- environment module (TransFuser + world model, paper Sec. 3.3)
    world_model: bool = True  # False = "w/o WM": an MLP reward predictor on the action token
    env_image_hw: tuple[int, int] = (256, 1024)
    lidar_pixels: int = 256
    env_backbone_layers: tuple[int, ...] = (3, 4, 6, 3)
    env_backbone_widths: tuple[int, ...] = (64, 128, 256, 512)
    fusion_image_anchors: tuple[int, int] = (8, 32)
    fusion_lidar_anchors: tuple[int, int] = (8, 8)
    fusion_layers: int = 2
    fusion_heads: int = 4
    bev_hw: tuple[int, int] = (8, 8)  # BEV tokens h x w
    wm_layers: int = 2
    wm_ffn: int = 512
    wm_iterations: int = 2  # N
    dropout: float = 0.1
    ego_token_injection: bool = True  # False = "w/o ET"
    proactive_gradient: bool = True  # False = "w/o PG" (detach planner outputs entering the Env Module)
    action_splat: bool = True  # WoTE's splat of the action token into the BEV (docs/model.md)
    reward_uses_state_tokens: bool = True  # reward feature includes the enriched state tokens
    reward_weights: tuple[float, float, float, float] = (
        0.1,
        0.5,
        0.5,
        1.0,
    )  # log r_im, log NC, log DAC, log(5TTC+2C+5EP)
    wo_wm_hidden: int = 1024  # the 256 x 1024 x 1024 x 6 MLP of "w/o WM"
    selection: str = "world_model"  # argmax of R (paper) or "ego_scorer" (iPad's rule)
    image_backbone_weights: str = ""  # local torchvision/timm ResNet checkpoint (never downloaded)

    def __post_init__(self) -> None:
        if self.num_poses % self.wm_iterations:
            raise ConfigError(
                f"model.num_poses={self.num_poses} must be divisible by model.wm_iterations={self.wm_iterations}"
            )
        if self.self_attention not in ("deformable", "mha"):
            raise ConfigError(f"model.self_attention must be 'deformable' or 'mha', got {self.self_attention!r}")
        if self.trajectory_decoding not in ("waypoints", "kinematic"):
            raise ConfigError(
                f"model.trajectory_decoding must be 'waypoints' or 'kinematic', got {self.trajectory_decoding!r}"
            )
        if self.selection not in ("world_model", "ego_scorer"):
            raise ConfigError(f"model.selection must be 'world_model' or 'ego_scorer', got {self.selection!r}")
        if self.d_model % self.num_heads:
            raise ConfigError(f"model.d_model={self.d_model} must be divisible by model.num_heads={self.num_heads}")
        if self.ego_feature_levels > len(self.ego_backbone_layers):
            raise ConfigError("model.ego_feature_levels exceeds the number of backbone stages")

    @property
    def state_steps(self) -> list[int]:
        """t_i = (i + 1) T / N - 1: the waypoint whose ego token is injected at world-model iteration i."""
        step = self.num_poses // self.wm_iterations
        return [(i + 1) * step - 1 for i in range(self.wm_iterations)]


_SMALL = dict(
    # kinematic decoding on the CPU presets: chosen on held-out train logs (val PDMS 75.1 vs 67.1 with waypoints,
    # same 8-minute budget; docs/benchmarks.md), a documented deviation from the paper's waypoints (docs/model.md)
    trajectory_decoding="kinematic",
    num_proposals=16,
    d_model=64,
    num_heads=4,
    ffn_dim=128,
    head_dim=128,
    num_stages=2,
    ego_image_hw=(64, 128),
    ego_backbone_layers=(1, 1, 1, 1),
    ego_backbone_widths=(16, 32, 64, 128),
    ego_feature_levels=1,
    cross_attn_heights=(1.0,),
    env_image_hw=(64, 256),
    lidar_pixels=128,
    env_backbone_layers=(1, 1, 1, 1),
    env_backbone_widths=(16, 32, 64, 128),
    fusion_image_anchors=(2, 8),
    fusion_lidar_anchors=(4, 4),
    fusion_layers=1,
    bev_hw=(4, 4),
    wm_layers=2,
    wm_ffn=128,
    wo_wm_hidden=256,
    num_detections=16,
    bev_map_hw=(32, 64),
    grid_mask_prob=0.0,
)
_CI = dict(
    trajectory_decoding="kinematic",
    num_proposals=8,
    d_model=32,
    num_heads=4,
    ffn_dim=64,
    head_dim=64,
    num_stages=1,
    ego_image_hw=(32, 64),
    cross_attn_heights=(0.0, 2.0),
    ego_backbone_layers=(1, 1, 1, 1),
    ego_backbone_widths=(8, 16, 32, 64),
    self_attn_points=2,
    env_image_hw=(32, 128),
    lidar_pixels=64,
    env_backbone_layers=(1, 1, 1, 1),
    env_backbone_widths=(8, 16, 32, 64),
    fusion_image_anchors=(1, 4),
    fusion_lidar_anchors=(2, 2),
    fusion_layers=1,
    fusion_heads=2,
    bev_hw=(4, 4),
    wm_layers=1,
    wm_ffn=64,
    wo_wm_hidden=64,
    num_detections=8,
    bev_map_hw=(32, 64),
    dropout=0.0,
    grid_mask_prob=0.0,
)
PRESETS: dict[str, dict] = {"paper": {}, "small": _SMALL, "ci": _CI}


def prodrive_config(preset: str = "paper", **overrides) -> ProDriveConfig:
    """The preset's config with field overrides; unknown presets or fields raise :class:`ConfigError`."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown ProDrive preset {preset!r}; available: {sorted(PRESETS)}")
    check_keys(ProDriveConfig, overrides, "ProDrive config")
    return ProDriveConfig(**{**PRESETS[preset], **overrides})


# Fields added after configs were first saved, with the value that reproduces how those older runs behaved.
_ABSENT_MEANS = {"grid_mask_prob": 0.0}


def config_from_dict(values: dict) -> ProDriveConfig:
    """A :class:`ProDriveConfig` from its ``dataclasses.asdict`` form (JSON lists back to tuples; unknown keys fail).

    A saved config without a later field gets the value older runs had (GridMask off), not today's default.
    """
    check_keys(ProDriveConfig, values, "ProDrive config")
    values = {**{k: v for k, v in _ABSENT_MEANS.items() if k not in values}, **values}
    conv = {
        k: tuple(tuple(x) if isinstance(x, list) else x for x in v) if isinstance(v, list) else v
        for k, v in values.items()
    }
    return ProDriveConfig(**conv)
