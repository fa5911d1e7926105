"""Multi-scale deformable attention (Deformable DETR, Zhu et al. 2021) in pure PyTorch via ``grid_sample``.

Used by the Ego Module's spatial cross-attention (ProDrive paper Sec. 3.2; docs/model.md: iPad-style deformable
attention into
multi-view features). :func:`ms_deform_attn` is the vectorised kernel; :func:`ms_deform_attn_reference` a naive
per-point bilinear version used to test it. No custom CUDA op.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def ms_deform_attn(
    value: torch.Tensor, shapes: list[tuple[int, int]], locations: torch.Tensor, weights: torch.Tensor
) -> torch.Tensor:
    """Sample and mix multi-scale features.

    Args:
        value: (B, S, Hd, Dh) flattened features of all levels (S = sum H_l W_l), per head.
        shapes: [(H_l, W_l)] per level, in the order they are stacked in ``value``.
        locations: (B, Q, Hd, L, P, 2) sampling points, normalised (x, y) in [0, 1] (0 = left/top edge).
        weights: (B, Q, Hd, L, P) attention weights (softmax over L * P done by the caller).

    Returns:
        (B, Q, Hd * Dh).
    """
    b, s, hd, dh = value.shape
    _, q, _, lv, p, _ = locations.shape
    if sum(h * w for h, w in shapes) != s:
        raise ValueError(f"value has {s} positions but shapes {shapes} sum to {sum(h * w for h, w in shapes)}")
    splits = value.split([h * w for h, w in shapes], dim=1)
    grids = 2.0 * locations - 1.0  # grid_sample's [-1, 1], align_corners=False
    acc = []
    for lvl, (h, w) in enumerate(shapes):
        v = splits[lvl].permute(0, 2, 3, 1).reshape(b * hd, dh, h, w)  # (B*Hd, Dh, H, W)
        g = grids[:, :, :, lvl].permute(0, 2, 1, 3, 4).reshape(b * hd, q, p, 2)  # (B*Hd, Q, P, 2)
        acc.append(F.grid_sample(v, g, mode="bilinear", padding_mode="zeros", align_corners=False))  # (B*Hd, Dh, Q, P)
    sampled = torch.stack(acc, dim=-2)  # (B*Hd, Dh, Q, L, P)
    wts = weights.permute(0, 2, 1, 3, 4).reshape(b * hd, 1, q, lv, p)
    out = (sampled * wts).sum((-1, -2))  # (B*Hd, Dh, Q)
    return out.reshape(b, hd, dh, q).permute(0, 3, 1, 2).reshape(b, q, hd * dh)


def ms_deform_attn_reference(value, shapes, locations, weights) -> torch.Tensor:
    """Naive reference of :func:`ms_deform_attn` (explicit bilinear interpolation with zero padding)."""
    b, s, hd, dh = value.shape
    _, q, _, lv, p, _ = locations.shape
    out = value.new_zeros((b, q, hd, dh))
    start = 0
    for lvl, (h, w) in enumerate(shapes):
        v = value[:, start : start + h * w].reshape(b, h, w, hd, dh)
        start += h * w
        x = locations[..., lvl, :, 0] * w - 0.5  # pixel coords, centre of pixel i at i
        y = locations[..., lvl, :, 1] * h - 0.5
        x0, y0 = torch.floor(x), torch.floor(y)
        for dx in (0, 1):
            for dy in (0, 1):
                xi, yi = x0 + dx, y0 + dy
                wgt = (1 - (x - xi).abs()) * (1 - (y - yi).abs())  # (B, Q, Hd, P)
                valid = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
                xc, yc = xi.clamp(0, w - 1).long(), yi.clamp(0, h - 1).long()
                for bb in range(b):
                    for hh in range(hd):
                        vals = v[bb, yc[bb, :, hh], xc[bb, :, hh], hh]  # (Q, P, Dh)
                        ww = (wgt[bb, :, hh] * valid[bb, :, hh] * weights[bb, :, hh, lvl])[..., None]
                        out[bb, :, hh] += (vals * ww).sum(1)
    return out.reshape(b, q, hd * dh)


def init_deformable(
    offsets: nn.Linear,
    weights: nn.Linear,
    value: nn.Linear,
    output: nn.Linear,
    heads: int,
    levels: int,
    points: int,
    ring_scale: bool = True,
) -> None:
    """Deformable DETR's initialisation: zero offset weights with per-head unit directions as bias (scaled by the
    point index when ``ring_scale``, else by 0.5), uniform attention (zeros), Xavier value/output projections."""
    nn.init.zeros_(offsets.weight)
    theta = torch.arange(heads, dtype=torch.float32) * (2.0 * math.pi / heads)
    grid = torch.stack([theta.cos(), theta.sin()], -1)
    grid = (grid / grid.abs().max(-1, keepdim=True)[0]).view(heads, 1, 1, 2).repeat(1, levels, points, 1)
    for i in range(points):
        grid[:, :, i, :] *= (i + 1) if ring_scale else 0.5
    with torch.no_grad():
        offsets.bias.copy_(grid.reshape(-1))
    nn.init.zeros_(weights.weight)
    nn.init.zeros_(weights.bias)
    for lin in (value, output):
        nn.init.xavier_uniform_(lin.weight)
        nn.init.zeros_(lin.bias)


class MSDeformAttn(nn.Module):
    """Deformable attention module: per query, ``num_points`` offsets per head and level around a reference point.

    Args:
        dim: model width D. num_heads: heads. num_levels: feature levels. num_points: samples per head and level.
    """

    def __init__(self, dim: int = 256, num_heads: int = 8, num_levels: int = 4, num_points: int = 4) -> None:
        super().__init__()
        if dim % num_heads:
            raise ValueError(f"dim {dim} must be divisible by num_heads {num_heads}")
        self.dim, self.heads, self.levels, self.points = dim, num_heads, num_levels, num_points
        self.sampling_offsets = nn.Linear(dim, num_heads * num_levels * num_points * 2)
        self.attention_weights = nn.Linear(dim, num_heads * num_levels * num_points)
        self.value_proj = nn.Linear(dim, dim)
        self.output_proj = nn.Linear(dim, dim)
        self._reset_parameters()

    def _reset_parameters(self) -> None:
        init_deformable(
            self.sampling_offsets,
            self.attention_weights,
            self.value_proj,
            self.output_proj,
            self.heads,
            self.levels,
            self.points,
        )

    def forward(
        self,
        query: torch.Tensor,
        reference: torch.Tensor,
        value: torch.Tensor,
        shapes: list[tuple[int, int]],
        value_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Args: query (B, Q, D); reference (B, Q, L, 2) normalised (x, y); value (B, S, D); value_mask (B, S) True =
        pad.

        Returns:
            (B, Q, D).
        """
        b, q, _ = query.shape
        v = self.value_proj(value)
        if value_mask is not None:
            v = v.masked_fill(value_mask[..., None], 0.0)
        v = v.view(b, -1, self.heads, self.dim // self.heads)  # (B, S, Hd, Dh)
        off = self.sampling_offsets(query).view(b, q, self.heads, self.levels, self.points, 2)
        norm = torch.tensor([[w, h] for h, w in shapes], dtype=query.dtype, device=query.device)  # (L, 2) as (x, y)
        loc = reference[:, :, None, :, None, :] + off / norm[None, None, None, :, None, :]  # (B, Q, Hd, L, P, 2)
        att = self.attention_weights(query).view(b, q, self.heads, self.levels * self.points).softmax(-1)
        att = att.view(b, q, self.heads, self.levels, self.points)
        return self.output_proj(ms_deform_attn(v, shapes, loc, att))
