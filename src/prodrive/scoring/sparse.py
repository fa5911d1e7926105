"""Dense masks to index lists, fast on the CPU.

torch's CPU ``nonzero`` costs ~9 ns per element on one thread, numpy's ~1.3 ns (10,000 elements: 89 against 24 us;
100,000: 977 against 128 us), and the scorer turns masks of 10^4-10^6 elements into index lists dozens of times per
call. Both give the same int64 indices in the same (row-major) order; CUDA tensors keep torch's kernel.
"""

from __future__ import annotations

import numpy as np
import torch


def nonzero(mask: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``torch.nonzero(mask, as_tuple=True)``: one (P,) int64 index tensor per dim of ``mask``."""
    if mask.device.type != "cpu":
        return torch.nonzero(mask, as_tuple=True)
    return tuple(torch.from_numpy(i) for i in np.nonzero(mask.numpy()))


def flat_nonzero(mask: torch.Tensor) -> torch.Tensor:
    """(P,) int64 indices of the true elements of a 1-D ``mask``."""
    if mask.device.type != "cpu":
        return torch.nonzero(mask, as_tuple=True)[0]
    return torch.from_numpy(np.flatnonzero(mask.numpy()))
