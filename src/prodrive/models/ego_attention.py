"""The Ego Module's two attentions (ProDrive paper Sec. 3.2; docs/model.md, after iPad's BEVFormer layers).

* :class:`TokenGridSelfAttention`: deformable self-attention among the K x T ego tokens laid out as a (K, T) grid
  (iPad's TemporalSelfAttention reuse, with its quirk: the waypoint's forward x indexes the T axis and lateral y the
  K axis), or plain multi-head attention (``mode="mha"``).
* :class:`SpatialCrossAttention`: each token looks at the multi-view image features around 16 3-D reference points
  (4 corners of the waypoint's ego box x 4 heights) projected into every camera.
"""

from __future__ import annotations

import torch
from torch import nn

from prodrive.datatypes.vehicle import PACIFICA
from prodrive.models.deformable import MSDeformAttn, init_deformable, ms_deform_attn

# Pacifica box relative to the rear axle (navsim / nuPlan vehicle parameters)
REAR_AXLE_TO_CENTER = PACIFICA.rear_axle_to_center  # [m]
HALF_LENGTH = PACIFICA.half_length  # [m]
HALF_WIDTH = PACIFICA.half_width  # [m]


class TokenGridSelfAttention(nn.Module):
    """Self-attention over the (K, T) token grid.

    Args:
        dim, heads: width and heads. grid: (K, T). points: deformable samples per head. mode: "deformable" or "mha".
    """

    def __init__(self, dim: int, heads: int, grid: tuple[int, int], points: int = 4, mode: str = "deformable") -> None:
        super().__init__()
        self.grid, self.mode = grid, mode
        if mode == "deformable":
            self.attn = MSDeformAttn(dim, heads, num_levels=1, num_points=points)
        else:
            self.attn = nn.MultiheadAttention(dim, heads, batch_first=True)

    def forward(self, tokens: torch.Tensor, pos: torch.Tensor, waypoints: torch.Tensor) -> torch.Tensor:
        """tokens (B, K*T, D), pos (K*T, D), waypoints (B, K, T, 3) detached -> (B, K*T, D) attention output."""
        q = tokens + pos[None]
        if self.mode == "mha":
            return self.attn(q, q, tokens, need_weights=False)[0]
        b = tokens.shape[0]
        # iPad quirk: normalised ((x, y) + 32) / 64 sampled on a grid of H = K rows, W = T columns
        ref = ((waypoints[..., :2] + 32.0) / 64.0).reshape(b, -1, 1, 2)  # (B, K*T, 1, 2): (x -> W axis, y -> H axis)
        return self.attn(q, ref, tokens, [self.grid])


def box_reference_points(
    waypoints: torch.Tensor, heights: tuple[float, ...], margin: tuple[float, float]
) -> torch.Tensor:
    """(B, K, T, 3) rear-axle poses -> (B, K*T, 4 * len(heights), 3) ego-box corners at each height; ego frame [m]."""
    x, y, h = waypoints[..., 0], waypoints[..., 1], waypoints[..., 2]
    c, s = torch.cos(h), torch.sin(h)
    cx, cy = x + REAR_AXLE_TO_CENTER * c, y + REAR_AXLE_TO_CENTER * s
    hl, hw = HALF_LENGTH + margin[0], HALF_WIDTH + margin[1]
    signs = torch.tensor([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=waypoints.dtype, device=waypoints.device)
    dx, dy = signs[:, 0] * hl, signs[:, 1] * hw  # (4,)
    px = cx[..., None] + dx * c[..., None] - dy * s[..., None]  # (B, K, T, 4)
    py = cy[..., None] + dx * s[..., None] + dy * c[..., None]
    z = torch.tensor(heights, dtype=waypoints.dtype, device=waypoints.device)
    nz = len(heights)
    pts = torch.stack(
        [px[..., None].expand(*px.shape, nz), py[..., None].expand(*py.shape, nz), z.expand(*px.shape, nz)], -1
    )  # (B, K, T, 4, Z, 3)
    b = waypoints.shape[0]
    return pts.reshape(b, -1, 4 * nz, 3)


def project_to_cameras(
    points: torch.Tensor, lidar2img: torch.Tensor, image_hw: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Project ego-frame points into C cameras.

    Args:
        points: (B, Q, P, 3) [m]; ego (= lidar) frame. lidar2img: (B, C, 4, 4) for the resized images. image_hw: (H, W).

    Returns:
        uv (B, C, Q, P, 2) normalised to [0, 1] by the resized image size; valid (B, C, Q, P) in front and inside.
    """
    with torch.autocast(points.device.type, enabled=False):
        pts = torch.cat([points.float(), torch.ones_like(points[..., :1]).float()], -1)  # (B, Q, P, 4)
        cam = torch.einsum("bcij,bqpj->bcqpi", lidar2img.float(), pts)  # (B, C, Q, P, 4)
        depth = cam[..., 2]
        front = depth > 1e-5
        uv = cam[..., :2] / depth.clamp(min=1e-5)[..., None]
        uv = uv / torch.tensor([image_hw[1], image_hw[0]], dtype=uv.dtype, device=uv.device)
        inside = front & (uv > 0).all(-1) & (uv < 1).all(-1)
    return uv, inside


class SpatialCrossAttention(nn.Module):
    """BEVFormer's SpatialCrossAttention + MSDeformableAttention3D with one sample per 3-D reference point.

    Each (token, camera) pair samples ``P`` points (one learned offset around each projected reference point, per
    head and level); softmax over levels x points; the camera outputs are averaged over the cameras that see the token.
    """

    def __init__(self, dim: int, heads: int, levels: int, points: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.dim, self.heads, self.levels, self.points = dim, heads, levels, points
        self.sampling_offsets = nn.Linear(dim, heads * levels * points * 2)
        self.attention_weights = nn.Linear(dim, heads * levels * points)
        self.value_proj = nn.Linear(dim, dim)
        self.output_proj = nn.Linear(dim, dim)
        self.dropout = nn.Dropout(dropout)
        init_deformable(
            self.sampling_offsets,
            self.attention_weights,
            self.value_proj,
            self.output_proj,
            heads,
            levels,
            points,
            ring_scale=False,
        )  # the samples sit around their own projected reference points

    def forward(
        self,
        tokens: torch.Tensor,
        value: torch.Tensor,
        shapes: list[tuple[int, int]],
        uv: torch.Tensor,
        valid: torch.Tensor,
    ) -> torch.Tensor:
        """tokens (B, Q, D); value (B, C, S, D) per camera; uv (B, C, Q, P, 2); valid (B, C, Q, P) -> (B, Q, D)."""
        b, q, d = tokens.shape
        c = value.shape[1]
        v = self.value_proj(value).reshape(b * c, -1, self.heads, d // self.heads)  # (B*C, S, Hd, Dh)
        qq = tokens[:, None].expand(-1, c, -1, -1).reshape(b * c, q, d)
        off = self.sampling_offsets(qq).view(b * c, q, self.heads, self.levels, self.points, 2)
        norm = torch.tensor([[w, h] for h, w in shapes], dtype=off.dtype, device=off.device)  # (L, 2) as (x, y)
        ref = uv.reshape(b * c, q, 1, 1, self.points, 2).to(off.dtype)
        loc = ref + off / norm[None, None, None, :, None, :]  # (B*C, Q, Hd, L, P, 2)
        att = self.attention_weights(qq).view(b * c, q, self.heads, self.levels * self.points).softmax(-1)
        att = att.view(b * c, q, self.heads, self.levels, self.points)
        out = ms_deform_attn(v, shapes, loc, att).view(b, c, q, d)  # (B, C, Q, D)
        seen = valid.any(-1).to(out.dtype)  # (B, C, Q) cameras that see the token
        out = (out * seen[..., None]).sum(1) / seen.sum(1).clamp(min=1.0)[..., None]
        return self.dropout(self.output_proj(out))
