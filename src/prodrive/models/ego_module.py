"""ProDrive's Ego Module: the query-centric planner (paper Sec. 3.2; docs/model.md, after iPad ``pad_model.py``).

K*T learnable ego tokens plus an ego-status embedding are refined over L stages by one shared refiner
(self-attention among ego tokens -> LN -> spatial cross-attention into the multi-view image features -> LN -> FFN ->
LN). Each stage first decodes waypoints with MLP_traj; the final proposals are decoded from the tokens before the
last refinement, the scorer and auxiliary heads read the tokens after it (iPad's layout).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from prodrive.models.backbones import ResNet, ResNetConfig, load_local_weights
from prodrive.models.bev_decoder import DetectionHead, EgoBEVHead
from prodrive.models.ego_attention import (
    SpatialCrossAttention,
    TokenGridSelfAttention,
    box_reference_points,
    project_to_cameras,
)
from prodrive.models.grid_mask import GridMask
from prodrive.models.layers import GridPositionalEncoding, mlp
from prodrive.models.prodrive_config import ProDriveConfig


@dataclass
class EgoOutput:
    """What the Ego Module produces (B batch, K proposals, T poses, D width)."""

    proposals: list[torch.Tensor]  # L x (B, K, T, 3) x, y [m], heading [rad]; ego frame (last = final tau)
    tokens: torch.Tensor  # (B, K, T, D) Q_plan
    score_logits: torch.Tensor  # (B, K, 6) [NC, DAC, EP, TTC, C, PDMS]
    key_agents: torch.Tensor  # (B, K, 40, 2, 9) corners (8) + validity logit per 0.1 s step and key agent
    ego_area: torch.Tensor  # (B, K, 40, 2) logits [non-drivable, oncoming]
    bev: torch.Tensor | None  # (B, 7, H, W) logits
    det_states: torch.Tensor | None  # (B, N, 5)
    det_logits: torch.Tensor | None  # (B, N)

    @property
    def trajectories(self) -> torch.Tensor:
        return self.proposals[-1]


class ImageEncoder(nn.Module):
    """ResNet on every camera -> the last ``levels`` stages, each 1x1 + 3x3 conv to D (mmdet FPN without top-down)."""

    def __init__(self, cfg: ProDriveConfig) -> None:
        super().__init__()
        self.backbone = ResNet(
            ResNetConfig(
                layers=cfg.ego_backbone_layers, widths=cfg.ego_backbone_widths, stem_width=cfg.ego_backbone_widths[0]
            )
        )
        if cfg.image_backbone_weights:
            load_local_weights(self.backbone, cfg.image_backbone_weights)
        # pretrained ImageNet weights expect normalised inputs; from scratch (the paper's setting) the [0, 1] images
        # go in as they are (so models trained here keep their behaviour)
        self.normalise = bool(cfg.image_backbone_weights)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        chans = cfg.ego_backbone_widths[-cfg.ego_feature_levels :]
        self.lateral = nn.ModuleList(nn.Conv2d(c, cfg.d_model, 1) for c in chans)
        self.output = nn.ModuleList(nn.Conv2d(cfg.d_model, cfg.d_model, 3, padding=1) for _ in chans)
        self.grid_mask = GridMask(cfg.grid_mask_prob, cfg.grid_mask_ratio, cfg.grid_mask_mode)  # training only
        self.cam_embed = nn.Parameter(torch.randn(len(cfg.ego_cameras), cfg.d_model) * 0.02)
        self.level_embed = nn.Parameter(torch.randn(cfg.ego_feature_levels, cfg.d_model) * 0.02)
        self.levels = cfg.ego_feature_levels

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, list[tuple[int, int]]]:
        """(B, C, 3, H, W) -> value (B, C, S, D) with S = sum of the levels' H_l W_l, and the level shapes."""
        b, c = images.shape[:2]
        x = images.flatten(0, 1)
        if self.normalise:
            x = (x - self.mean.to(x.dtype)) / self.std.to(x.dtype)
        feats = self.backbone.forward_features(self.grid_mask(x))[-self.levels :]
        out, shapes = [], []
        for i, f in enumerate(feats):
            f = self.output[i](self.lateral[i](f))  # (B*C, D, H_l, W_l)
            shapes.append((f.shape[-2], f.shape[-1]))
            f = f.flatten(2).transpose(1, 2).reshape(b, c, -1, f.shape[1])
            out.append(f + self.level_embed[i])
        value = torch.cat(out, 2) + self.cam_embed[None, :, None, :]
        return value, shapes


class Refiner(nn.Module):
    """One BEVFormer-style layer over the ego tokens: self-attn -> LN -> cross-attn -> LN -> FFN -> LN (post-norm)."""

    def __init__(self, cfg: ProDriveConfig) -> None:
        super().__init__()
        d = cfg.d_model
        self.cfg = cfg
        self.self_attn = TokenGridSelfAttention(
            d, cfg.num_heads, (cfg.num_proposals, cfg.num_poses), cfg.self_attn_points, cfg.self_attention
        )
        self.cross_attn = SpatialCrossAttention(
            d, cfg.num_heads, cfg.ego_feature_levels, 4 * len(cfg.cross_attn_heights)
        )
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.ffn = nn.Sequential(nn.Linear(d, cfg.ffn_dim), nn.ReLU(inplace=True), nn.Linear(cfg.ffn_dim, d))

    def forward(self, tokens, pos, waypoints, value, shapes, lidar2img) -> torch.Tensor:
        wp = waypoints.detach()  # iPad: no gradient through the reference points
        x = self.norm1(tokens + self.self_attn(tokens, pos, wp))
        pts = box_reference_points(wp, self.cfg.cross_attn_heights, self.cfg.box_margin)  # (B, K*T, 16, 3)
        uv, valid = project_to_cameras(pts, lidar2img, self.cfg.ego_image_hw)
        x = self.norm2(x + self.cross_attn(x, value, shapes, uv, valid))
        return self.norm3(x + self.ffn(x))


IMAGENET_MEAN = (0.485, 0.456, 0.406)  # torchvision's normalisation of its ImageNet weights
IMAGENET_STD = (0.229, 0.224, 0.225)
KIN_DT = 0.5  # [s] between poses
KIN_ACCEL = (-4.0, 2.4)  # [m/s^2] range of the kinematic decoding (navsim's longitudinal comfort bounds: -4.05, 2.40)
KIN_YAW_RATE = 0.9  # [rad/s] (navsim's yaw-rate bound: 0.95)


def kinematic_poses(raw: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
    """Integrate per-step controls into poses (``trajectory_decoding="kinematic"``).

    Args:
        raw: (B, K, T, 3) MLP_traj outputs; channel 0 -> acceleration, 1 -> yaw rate (squashed into the ranges above),
            2 unused. speed: (B,) current ego speed [m/s].

    Returns:
        (B, K, T, 3) x, y [m], heading [rad]; ego frame; midpoint integration, speed kept >= 0.
    """
    lo, hi = KIN_ACCEL
    accel = (hi - lo) / 2 * torch.tanh(raw[..., 0]) + (hi + lo) / 2  # (B, K, T)
    yaw_rate = KIN_YAW_RATE * torch.tanh(raw[..., 1])
    v = speed[:, None].expand(raw.shape[:2]).to(raw.dtype)
    x = torch.zeros_like(v)
    y = torch.zeros_like(v)
    h = torch.zeros_like(v)
    out = []
    for t in range(raw.shape[2]):
        v_new = torch.relu(v + accel[..., t] * KIN_DT)
        h_new = h + yaw_rate[..., t] * KIN_DT
        v_mid, h_mid = 0.5 * (v + v_new), 0.5 * (h + h_new)
        x = x + v_mid * torch.cos(h_mid) * KIN_DT
        y = y + v_mid * torch.sin(h_mid) * KIN_DT
        v, h = v_new, h_new
        out.append(torch.stack([x, y, h], -1))
    return torch.stack(out, 2)


class EgoModule(nn.Module):
    """The planner: images + ego status -> K proposals, their tokens, scores and auxiliary predictions."""

    def __init__(self, cfg: ProDriveConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, k, t = cfg.d_model, cfg.num_proposals, cfg.num_poses
        self.images = ImageEncoder(cfg)
        self.queries = nn.Embedding(k * t, d)
        self.status = nn.Linear(11, d)
        self.pos = GridPositionalEncoding(d, k, t)
        self.refiner = Refiner(cfg)  # shared by all L stages
        self.traj = mlp(d, cfg.head_dim, 3)  # MLP_traj, per token
        self.score = mlp(d, cfg.head_dim, 6)
        self.key_agents = mlp(d, cfg.head_dim, cfg.sim_steps * cfg.num_key_agents * 9)
        self.area = mlp(d, cfg.head_dim, (cfg.sim_steps // t) * 2)
        self.bev = (
            EgoBEVHead(d, cfg.num_heads, cfg.ffn_dim, (8, 8), cfg.bev_classes, cfg.bev_map_hw)
            if cfg.ego_bev_head
            else None
        )
        self.det = DetectionHead(d, cfg.num_heads, cfg.ffn_dim, cfg.num_detections) if cfg.ego_detection_head else None

    def forward(self, images: torch.Tensor, lidar2img: torch.Tensor, status: torch.Tensor) -> EgoOutput:
        """images (B, C, 3, H, W) in [0, 1]; lidar2img (B, C, 4, 4); status (B, 11) pose(3), v(2), a(2), command(4)."""
        cfg = self.cfg
        b, k, t = images.shape[0], cfg.num_proposals, cfg.num_poses
        value, shapes = self.images(images)
        tokens = self.queries.weight[None] + self.status(status)[:, None]  # (B, K*T, D)
        pos = self.pos()
        proposals = []
        speed = torch.hypot(status[:, 3], status[:, 4])  # (B,) [m/s]
        for _ in range(cfg.num_stages):
            wp = self.traj(tokens).view(b, k, t, 3)  # (B, K, T, 3) x, y [m], heading [rad]; ego frame
            if cfg.trajectory_decoding == "kinematic":
                wp = kinematic_poses(wp, speed)
            proposals.append(wp)
            tokens = self.refiner(tokens, pos, wp, value, shapes, lidar2img)
        q_plan = tokens.view(b, k, t, -1)
        feat = q_plan.max(2).values  # (B, K, D)
        bev = self.bev(tokens) if self.bev is not None else None
        det = self.det(tokens) if self.det is not None else (None, None)
        return EgoOutput(
            proposals=proposals,
            tokens=q_plan,
            score_logits=self.score(feat),
            key_agents=self.key_agents(feat).view(b, k, cfg.sim_steps, cfg.num_key_agents, 9),
            ego_area=self.area(tokens).view(b, k, cfg.sim_steps, 2),
            bev=bev,
            det_states=det[0],
            det_logits=det[1],
        )
