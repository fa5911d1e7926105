"""navsim's TransFuser and Latent TransFuser (LTF) baselines (navsim ``transfuser_model.py``@v1.1).

Fused camera + LiDAR BEV (:class:`TransfuserBackbone`) -> h*w BEV tokens + one status token -> a transformer decoder
with 1 trajectory query and N agent queries -> trajectory MLP (8 poses; heading tanh-scaled to +-pi), agent boxes
(x, y tanh-scaled to +-32 m, heading +-pi, length, width) + label logits; a BEV semantic head (7 classes) on the BEV
tokens. Deviation: navsim decodes the BEV map from a top-down FPN over the LiDAR stages; we decode it from the BEV
tokens with the same decoder as ProDrive's Env Module. ``latent=True`` is LTF (no LiDAR input).
``privileged=True`` replaces the LiDAR histogram by the ground-truth BEV semantic map (:func:`privileged_raster`), a
diagnostic of ours (not in navsim): the same model with perfect perception, which separates perception from planning.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from prodrive.errors import ConfigError
from prodrive.models.bev_decoder import BEVSemanticDecoder
from prodrive.models.layers import decoder
from prodrive.models.prodrive import pool_to
from prodrive.models.prodrive_config import ProDriveConfig, prodrive_config
from prodrive.models.status import hide_status
from prodrive.models.transfuser import TransfuserBackbone, TransfuserBackboneConfig


@dataclass(frozen=True)
class TransfuserConfig:
    backbone: TransfuserBackboneConfig = dataclasses.field(default_factory=TransfuserBackboneConfig)
    d_model: int = 256
    num_heads: int = 8
    ffn_dim: int = 1024
    decoder_layers: int = 3
    num_poses: int = 8
    num_boxes: int = 30
    bev_hw: tuple[int, int] = (8, 8)
    # 32: BEV tokens pooled from the last fused LiDAR stage (navsim); 16: that stage upsampled and added to a lateral
    # 1x1 projection of the stage before (one top-down FPN step), so the tokens are twice as fine (docs/model.md)
    bev_stride: int = 32
    bev_classes: int = 7
    bev_map_hw: tuple[int, int] = (128, 256)
    dropout: float = 0.0
    status_inputs: str = "full"  # the status parts it sees (models/status.py: full, no_acceleration, ...)


PRIVILEGED_CHANNELS = 6  # BEV classes 1..6 (background implicit)


def privileged_raster(bev: torch.Tensor, lidar_pixels: int) -> torch.Tensor:
    """The ground-truth BEV semantic map laid out as TransFuser's LiDAR raster (the privileged input).

    Args:
        bev: (B, H, W) long class ids, [x_idx, y_idx] over x in [0, 32) m, y in [-32, 32) m (the BEV target).
        lidar_pixels: P of the (P, P) LiDAR raster: rows x in [-32, 32) m, columns y in [-32, 32) m.

    Returns:
        (B, 6, P, P) float32 one-hot of classes 1..6; the rear half (x < 0, outside the target) is empty.
    """
    onehot = torch.stack([(bev == c) for c in range(1, PRIVILEGED_CHANNELS + 1)], 1).float()  # (B, 6, H, W)
    front = torch.nn.functional.interpolate(onehot, size=(lidar_pixels // 2, lidar_pixels), mode="nearest")
    out = torch.zeros(
        bev.shape[0], PRIVILEGED_CHANNELS, lidar_pixels, lidar_pixels, dtype=torch.float32, device=bev.device
    )
    out[:, :, lidar_pixels // 2 :] = front
    return out


def transfuser_config(
    preset: str = "paper", latent: bool = False, privileged: bool = False, bev_stride: int = 32, **overrides
) -> TransfuserConfig:
    """TransFuser / LTF at the sizes of ProDrive's Env Module in ``preset`` (so both read the same feature cache);
    ``privileged``: the ground-truth BEV replaces the LiDAR input (:func:`privileged_raster`); ``bev_stride`` 16
    doubles the BEV token grid of the preset (one FPN step, :class:`TransfuserConfig`)."""
    if privileged and latent:
        raise ConfigError("a latent TransFuser (LTF) has no LiDAR input to replace with the privileged BEV")
    if bev_stride not in (16, 32):
        raise ConfigError(f"TransFuser bev_stride must be 16 or 32, got {bev_stride!r}")
    p: ProDriveConfig = prodrive_config(preset)
    bb = TransfuserBackboneConfig(
        image_hw=p.env_image_hw,
        lidar_pixels=p.lidar_pixels,
        layers=p.env_backbone_layers,
        widths=p.env_backbone_widths,
        image_anchors=p.fusion_image_anchors,
        lidar_anchors=p.fusion_lidar_anchors,
        fusion_layers=p.fusion_layers,
        fusion_heads=p.fusion_heads,
        dropout=p.dropout,
        latent=latent,
        lidar_channels=PRIVILEGED_CHANNELS if privileged else 1,
    )
    cfg = TransfuserConfig(
        backbone=bb,
        d_model=p.d_model,
        num_heads=p.num_heads,
        ffn_dim=p.ffn_dim,
        decoder_layers=3 if preset == "paper" else 2,
        num_poses=p.num_poses,
        num_boxes=p.num_detections,
        bev_hw=p.bev_hw if bev_stride == 32 else (2 * p.bev_hw[0], 2 * p.bev_hw[1]),
        bev_stride=bev_stride,
        bev_map_hw=p.bev_map_hw,
    )
    known = {f.name for f in dataclasses.fields(TransfuserConfig)}
    bad = sorted(set(overrides) - known)
    if bad:
        raise ConfigError(f"unknown TransFuser config field(s) {bad}")
    return dataclasses.replace(cfg, **overrides)


class TransfuserModel(nn.Module):
    def __init__(self, cfg: TransfuserConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.backbone = TransfuserBackbone(cfg.backbone)
        self.bev_proj = nn.Conv2d(self.backbone.out_channels, d, 1)
        if cfg.bev_stride == 16:
            self.bev_lateral = nn.Conv2d(cfg.backbone.widths[-2], d, 1)
        hw = cfg.bev_hw[0] * cfg.bev_hw[1]
        self.keyval_pos = nn.Embedding(hw + 1, d)
        self.status = nn.Linear(8, d)
        self.queries = nn.Embedding(1 + cfg.num_boxes, d)
        self.decoder = decoder(d, cfg.num_heads, cfg.ffn_dim, cfg.decoder_layers, cfg.dropout)
        self.traj_head = nn.Sequential(
            nn.Linear(d, cfg.ffn_dim), nn.ReLU(inplace=True), nn.Linear(cfg.ffn_dim, cfg.num_poses * 3)
        )
        self.agent_head = nn.Sequential(nn.Linear(d, d), nn.ReLU(inplace=True), nn.Linear(d, 6))
        self.bev_decoder = BEVSemanticDecoder(d, cfg.bev_hw, cfg.bev_classes, cfg.bev_map_hw)

    def forward(self, features: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``env_image`` (B, 3, h, w), ``lidar`` (B, 1, P, P) (privileged: (B, 6, P, P)), ``env_status`` (B, 8) ->
        trajectory (B, T, 3) ego frame,
        agent_states (B, N, 5), agent_logits (B, N), bev (B, 7, H, W)."""
        stages, _ = self.backbone.forward_stages(features["env_image"], features.get("lidar"))
        if self.cfg.bev_stride == 16:  # one top-down FPN step: stage 4 upsampled onto stage 3's grid
            fine = self.bev_lateral(stages[-2])  # (B, D, P/16, P/16)
            top = F.interpolate(self.bev_proj(stages[-1]), size=fine.shape[-2:], mode="bilinear", align_corners=False)
            grid = pool_to(top + fine, self.cfg.bev_hw)
        else:
            grid = self.bev_proj(pool_to(stages[-1], self.cfg.bev_hw))
        bev = grid.flatten(2).transpose(1, 2)  # (B, h*w, D) rows = x forward, cols = y; ego frame
        b = bev.shape[0]
        status = hide_status(features["env_status"], "transfuser", self.cfg.status_inputs)  # (B, 8); ego frame
        keyval = torch.cat([bev, self.status(status)[:, None]], 1) + self.keyval_pos.weight[None]
        q = self.decoder(self.queries.weight[None].expand(b, -1, -1), keyval)
        traj = self.traj_head(q[:, 0]).view(b, self.cfg.num_poses, 3)
        traj = torch.cat([traj[..., :2], torch.tanh(traj[..., 2:]) * math.pi], -1)
        ag = self.agent_head(q[:, 1:])
        states = torch.cat([torch.tanh(ag[..., :2]) * 32.0, torch.tanh(ag[..., 2:3]) * math.pi, ag[..., 3:5]], -1)
        return {"trajectory": traj, "agent_states": states, "agent_logits": ag[..., 5], "bev": self.bev_decoder(bev)}
