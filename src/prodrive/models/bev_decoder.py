"""BEV semantic decoders and the query heads that read token sets (docs/model.md; WoTE ``_process_map``)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from prodrive.models.layers import decoder, mlp


class BEVSemanticDecoder(nn.Module):
    """(B, h*w, D) BEV tokens -> (B, classes, H_out, W_out) logits (WoTE's upsample head, sizes configurable).

    1x1 conv D -> 64, x2 upsampling with a 3x3 conv, resize to a quarter of the output with a 3x3 conv, then a 3x3 conv,
    ReLU, 1x1 conv to the classes and a bilinear resize to the output grid (rows = x forward, cols = y).
    """

    def __init__(
        self, dim: int, bev_hw: tuple[int, int], classes: int, out_hw: tuple[int, int], width: int = 64
    ) -> None:
        super().__init__()
        self.bev_hw, self.out_hw = bev_hw, out_hw
        self.reduce = nn.Conv2d(dim, width, 1)
        self.up1 = nn.Sequential(nn.Conv2d(width, width, 3, padding=1), nn.ReLU(inplace=True))
        self.up2 = nn.Sequential(nn.Conv2d(width, width, 3, padding=1), nn.ReLU(inplace=True))
        self.head = nn.Sequential(
            nn.Conv2d(width, width, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(width, classes, 1)
        )

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        b, n, d = tokens.shape
        h, w = self.bev_hw
        x = self.reduce(tokens.transpose(1, 2).reshape(b, d, h, w))
        x = self.up1(F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False))
        x = self.up2(
            F.interpolate(x, size=(self.out_hw[0] // 4, self.out_hw[1] // 4), mode="bilinear", align_corners=False)
        )
        return F.interpolate(self.head(x), size=self.out_hw, mode="bilinear", align_corners=False)


class QueryHead(nn.Module):
    """Learnable queries -> 2-layer transformer decoder over a token set -> per-query MLP (iPad MapHead / agent
    head).
    """

    def __init__(self, dim: int, heads: int, ffn: int, num_queries: int, out_dim: int, layers: int = 2) -> None:
        super().__init__()
        self.queries = nn.Embedding(num_queries, dim)
        self.decoder = decoder(dim, heads, ffn, layers)
        self.out = mlp(dim, ffn, out_dim, layers=1, norm=False)

    def forward(self, memory: torch.Tensor) -> torch.Tensor:
        """(B, S, D) -> (B, num_queries, out_dim)."""
        q = self.queries.weight[None].expand(memory.shape[0], -1, -1)
        return self.out(self.decoder(q, memory))


class EgoBEVHead(nn.Module):
    """Auxiliary BEV semantic map from the ego tokens (iPad MapHead): h*w queries decode a BEV grid."""

    def __init__(
        self, dim: int, heads: int, ffn: int, bev_hw: tuple[int, int], classes: int, out_hw: tuple[int, int]
    ) -> None:
        super().__init__()
        self.queries = QueryHead(dim, heads, ffn, bev_hw[0] * bev_hw[1], dim)
        self.decode = BEVSemanticDecoder(dim, bev_hw, classes, out_hw)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.decode(self.queries(tokens))


class DetectionHead(nn.Module):
    """Auxiliary agent detection from a token set: ``num`` queries -> (x, y, heading, length, width) + a label logit."""

    def __init__(self, dim: int, heads: int, ffn: int, num: int) -> None:
        super().__init__()
        self.head = QueryHead(dim, heads, ffn, num, 6)

    def forward(self, tokens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.head(tokens)
        return out[..., :5], out[..., 5]  # (B, N, 5) ego frame [m, rad]; (B, N) logits
