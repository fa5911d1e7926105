"""Masks to index lists through numpy give torch's indices, in torch's order."""

import torch

from prodrive.scoring.sparse import flat_nonzero, nonzero


def test_nonzero_equals_torch_for_every_shape_including_empty_and_non_contiguous_masks():
    g = torch.Generator().manual_seed(0)
    masks = [torch.rand(shape, generator=g) < 0.3 for shape in ((0,), (7,), (5, 0), (3, 4, 5), (2, 3, 4, 6))]
    masks += [torch.zeros(9, dtype=torch.bool), torch.ones(4, 3, dtype=torch.bool)]
    masks.append((torch.rand(6, 8, generator=g) < 0.5).t())  # a transposed view
    for m in masks:
        got, want = nonzero(m), torch.nonzero(m, as_tuple=True)
        assert len(got) == len(want)
        for a, b in zip(got, want):
            assert a.dtype == torch.long and torch.equal(a, b)
        if m.ndim == 1:
            assert torch.equal(flat_nonzero(m), want[0])
