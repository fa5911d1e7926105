"""TransFuser's camera + LiDAR fusion backbone (navsim ``transfuser_backbone.py``@v1.1; WoTE's Env backbone).

Image and LiDAR ResNets run side by side; after each of their 4 stages both feature maps are average-pooled to a few
anchor cells, fused by a small transformer (navsim's GPT: learned positions, pre-norm blocks) and the result is
upsampled and added back to each branch. The fused LiDAR-branch output of the last stage is the BEV feature.
``latent=True`` is navsim's Latent TransFuser (LTF): the LiDAR branch sees a learned constant instead of a raster.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from prodrive.models.backbones import ResNet, ResNetConfig, load_local_weights


@dataclass(frozen=True)
class TransfuserBackboneConfig:
    image_hw: tuple[int, int] = (256, 1024)
    lidar_pixels: int = 256
    layers: tuple[int, ...] = (3, 4, 6, 3)
    widths: tuple[int, ...] = (64, 128, 256, 512)
    image_anchors: tuple[int, int] = (8, 32)
    lidar_anchors: tuple[int, int] = (8, 8)
    fusion_layers: int = 2
    fusion_heads: int = 4
    dropout: float = 0.1
    latent: bool = False
    image_weights: str = ""
    lidar_channels: int = 1  # 1: the LiDAR histogram; 6: the privileged ground-truth BEV (one channel per class)


class FusionTransformer(nn.Module):
    """navsim's GPT block for one stage: tokens of both anchor grids + learned positions -> pre-norm encoder."""

    def __init__(self, dim: int, heads: int, layers: int, tokens: int, dropout: float) -> None:
        super().__init__()
        self.pos = nn.Parameter(torch.zeros(1, tokens, dim))
        layer = nn.TransformerEncoderLayer(
            dim, heads, 4 * dim, dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.blocks = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(self.blocks(x + self.pos))


class TransfuserBackbone(nn.Module):
    """(image (B, 3, H, W), lidar (B, 1, P, P)) -> fused BEV feature (B, C4, P/32, P/32) and the image feature."""

    def __init__(self, cfg: TransfuserBackboneConfig) -> None:
        super().__init__()
        self.cfg = cfg
        rc = ResNetConfig(layers=cfg.layers, widths=cfg.widths, stem_width=cfg.widths[0])
        self.image = ResNet(rc)
        if cfg.image_weights:
            load_local_weights(self.image, cfg.image_weights)
        self.lidar = ResNet(
            ResNetConfig(layers=cfg.layers, widths=cfg.widths, stem_width=cfg.widths[0], in_channels=cfg.lidar_channels)
        )
        if cfg.latent:
            self.lidar_latent = nn.Parameter(torch.zeros(1, 1, cfg.lidar_pixels, cfg.lidar_pixels))
            nn.init.normal_(self.lidar_latent, std=0.02)
        n_img = cfg.image_anchors[0] * cfg.image_anchors[1]
        n_lid = cfg.lidar_anchors[0] * cfg.lidar_anchors[1]
        self.fusion = nn.ModuleList(
            FusionTransformer(w, min(cfg.fusion_heads, w // 8) or 1, cfg.fusion_layers, n_img + n_lid, cfg.dropout)
            for w in cfg.widths
        )
        self.out_channels = cfg.widths[-1]

    def forward(self, image: torch.Tensor, lidar: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        lidar_stages, x = self.forward_stages(image, lidar)
        return lidar_stages[-1], x  # (B, C4, P/32, P/32) BEV (rows = x forward, cols = y), (B, C4, H/32, W/32)

    def forward_stages(
        self, image: torch.Tensor, lidar: torch.Tensor | None
    ) -> tuple[list[torch.Tensor], torch.Tensor]:
        """The fused LiDAR-branch output of every stage ((B, C_i, P/2^(i+2), P/2^(i+2)), i = 0..3; rows = x forward,
        cols = y) and the last image feature (B, C4, H/32, W/32)."""
        cfg = self.cfg
        lidar_stages = []
        if cfg.latent or lidar is None:
            lidar = self.lidar_latent.expand(image.shape[0], -1, -1, -1)
        x = self.image.maxpool(self.image.stem(image))
        y = self.lidar.maxpool(self.lidar.stem(lidar))
        for i in range(len(cfg.layers)):
            x = getattr(self.image, f"layer{i + 1}")(x)
            y = getattr(self.lidar, f"layer{i + 1}")(y)
            xa = F.adaptive_avg_pool2d(x, cfg.image_anchors)
            ya = F.adaptive_avg_pool2d(y, cfg.lidar_anchors)
            b, c = xa.shape[:2]
            tokens = torch.cat([xa.flatten(2), ya.flatten(2)], 2).transpose(1, 2)  # (B, n_img + n_lid, C)
            fused = self.fusion[i](tokens).transpose(1, 2)
            n_img = cfg.image_anchors[0] * cfg.image_anchors[1]
            xf = fused[:, :, :n_img].reshape(b, c, *cfg.image_anchors)
            yf = fused[:, :, n_img:].reshape(b, c, *cfg.lidar_anchors)
            x = x + F.interpolate(xf, size=x.shape[-2:], mode="bilinear", align_corners=False)
            y = y + F.interpolate(yf, size=y.shape[-2:], mode="bilinear", align_corners=False)
            lidar_stages.append(y)
        return lidar_stages, x
