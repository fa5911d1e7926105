"""Small building blocks shared by the ProDrive modules and the TransFuser baselines."""

from __future__ import annotations

import torch
from torch import nn


def mlp(in_dim: int, hidden: int, out_dim: int, layers: int = 2, norm: bool = True) -> nn.Sequential:
    """iPad's head MLP: ``layers`` x (Linear - LayerNorm - ReLU), then Linear (``norm=False`` drops the LayerNorms)."""
    mods: list[nn.Module] = []
    d = in_dim
    for _ in range(layers):
        mods += [nn.Linear(d, hidden)] + ([nn.LayerNorm(hidden)] if norm else []) + [nn.ReLU(inplace=True)]
        d = hidden
    mods.append(nn.Linear(d, out_dim))
    return nn.Sequential(*mods)


def encoder(dim: int, heads: int, ffn: int, layers: int, dropout: float = 0.1) -> nn.TransformerEncoder:
    """Post-norm ReLU transformer encoder, batch first (WoTE's world model / action encoder layout)."""
    layer = nn.TransformerEncoderLayer(dim, heads, ffn, dropout, batch_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


def decoder(dim: int, heads: int, ffn: int, layers: int, dropout: float = 0.0) -> nn.TransformerDecoder:
    """Post-norm ReLU transformer decoder, batch first (query heads over tokens)."""
    return nn.TransformerDecoder(nn.TransformerDecoderLayer(dim, heads, ffn, dropout, batch_first=True), layers)


class GridPositionalEncoding(nn.Module):
    """mmdet ``LearnedPositionalEncoding``: a row and a column embedding, each D/2, concatenated -> (rows*cols, D)."""

    def __init__(self, dim: int, rows: int, cols: int) -> None:
        super().__init__()
        self.rows, self.cols = rows, cols
        self.row_embed = nn.Embedding(rows, dim // 2)
        self.col_embed = nn.Embedding(cols, dim - dim // 2)

    def forward(self) -> torch.Tensor:
        r = self.row_embed.weight[:, None].expand(-1, self.cols, -1)
        c = self.col_embed.weight[None].expand(self.rows, -1, -1)
        return torch.cat([c, r], -1).reshape(self.rows * self.cols, -1)  # (rows*cols, D), row-major
