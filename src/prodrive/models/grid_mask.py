"""GridMask image augmentation (Chen et al., 2020) as BEVFormer / iPad apply it to the camera images in training.

Follows the behaviour of ``grid_mask.py`` in those repositories (docs/model.md: p = 0.7, ratio 0.5, mode 1, horizontal
and vertical stripes, one mask for all images of a batch, rotation drawn from ``randint(1)`` i.e. none), with the mask
built by tensor arithmetic instead of Python loops and drawn from torch's RNG, so ``train.seed`` makes it repeatable.
"""

from __future__ import annotations

import torch
from torch import nn


class GridMask(nn.Module):
    """Masks a regular grid of squares out of images in training; the identity in eval mode or with ``prob = 0``.

    Args:
        prob: probability that a batch is masked at all. ratio: stripe width as a fraction of the grid period d.
        mode: 0 keeps the squares between the stripes and drops the stripes; 1 (iPad's) keeps the stripes.
    """

    def __init__(self, prob: float = 0.7, ratio: float = 0.5, mode: int = 1) -> None:
        super().__init__()
        if not 0.0 <= prob <= 1.0 or not 0.0 < ratio < 1.0 or mode not in (0, 1):
            raise ValueError(
                f"GridMask needs 0 <= prob <= 1, 0 < ratio < 1, mode in (0, 1); got {prob}, {ratio}, {mode}"
            )
        self.prob, self.ratio, self.mode = prob, ratio, mode

    def mask(self, h: int, w: int, device=None) -> torch.Tensor:
        """One random (h, w) {0, 1} mask: period d in [2, h), stripes of width l = round(d * ratio) at random
        offsets.
        """
        hh, ww = int(1.5 * h), int(1.5 * w)  # drawn on a larger canvas and centre-cropped, as the reference
        d = int(torch.randint(2, max(3, h), ()))
        width = min(max(int(d * self.ratio + 0.5), 1), d - 1)
        st_h, st_w = (int(v) for v in torch.randint(d, (2,)))

        def stripes(n: int, start: int) -> torch.Tensor:  # (n,) True inside stripe i: [d i + start, d i + start + l)
            r = torch.arange(n, device=device) - start
            return (r >= 0) & (r % d < width) & (torch.div(r, d, rounding_mode="floor") < n // d)

        dropped = stripes(hh, st_h)[:, None] | stripes(ww, st_w)[None, :]  # (hh, ww)
        top, left = (hh - h) // 2, (ww - w) // 2
        dropped = dropped[top : top + h, left : left + w]
        return (dropped if self.mode == 1 else ~dropped).float()

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) -> the same, masked in training with probability ``prob`` (one mask for the whole batch)."""
        if not self.training or self.prob <= 0.0 or float(torch.rand(())) >= self.prob:
            return images
        return images * self.mask(images.shape[-2], images.shape[-1], images.device).to(images.dtype)
