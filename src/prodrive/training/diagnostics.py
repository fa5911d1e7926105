"""World-model diagnostics: does R^k rank the K proposals the way their true PDMS does, and what does reranking gain.

Used by ProDrive's training logs (``train/`` and ``val/wm_rank_corr``, ``rerank_gain``, ``bev_future_miou``; per
iteration and class ``val/bev_future_iou_it<i>_<class>``) and by
``prodrive eval`` for agents with a world model (per scene, and averaged in the summary).
"""

from __future__ import annotations

import torch


def average_ranks(x: torch.Tensor) -> torch.Tensor:
    """(B, K) values -> (B, K) ranks 1..K along the last dim; ties get their average rank (scipy's ``rankdata``)."""
    less = (x[..., None, :] < x[..., :, None]).sum(-1).to(torch.float64)  # (B, K) how many are smaller
    equal = (x[..., None, :] == x[..., :, None]).sum(-1).to(torch.float64)  # including itself
    return less + (equal + 1.0) / 2.0


def spearman(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, K), (B, K) -> (B,) Spearman rank correlation per row (NaN where either row is constant)."""
    ra, rb = average_ranks(a.double()), average_ranks(b.double())
    ra, rb = ra - ra.mean(-1, keepdim=True), rb - rb.mean(-1, keepdim=True)
    den = torch.sqrt((ra * ra).sum(-1) * (rb * rb).sum(-1))
    return torch.where(den > 0, (ra * rb).sum(-1) / torch.where(den > 0, den, torch.ones_like(den)), torch.nan)


def reranking(reward: torch.Tensor, ego_score: torch.Tensor, pdms: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per row (B,): the true PDMS of the R-argmax, of the ego scorer's argmax, the best and the mean of the K (a
    random proposal's expected PDMS), and the Spearman correlation of R with the true PDMS.

    Args:
        reward: (B, K) R^k. ego_score: (B, K) the ego scorer's PDMS logit. pdms: (B, K) true PDMS of the proposals.
    """
    bi = torch.arange(pdms.shape[0], device=pdms.device)
    return {
        "pdms_world_model_choice": pdms[bi, reward.argmax(-1)],
        "pdms_ego_scorer_choice": pdms[bi, ego_score.argmax(-1)],
        "pdms_best_of_k": pdms.max(-1).values,
        "pdms_random_proposal": pdms.mean(-1),
        "wm_rank_corr": spearman(reward, pdms),
    }


def class_counts(logits: torch.Tensor, target: torch.Tensor, num_classes: int) -> torch.Tensor:
    """(B, C, H, W) logits, (B, H, W) labels -> (C, 2) float64 [intersection, union] cell counts of the argmax per
    class (summed over batches, they give the IoU over a whole split)."""
    pred = logits.argmax(1)
    out = torch.zeros(num_classes, 2, dtype=torch.float64, device=logits.device)
    for c in range(num_classes):
        p, t = pred == c, target == c
        out[c, 0], out[c, 1] = (p & t).sum(), (p | t).sum()
    return out


def iou_from_counts(counts: torch.Tensor) -> torch.Tensor:
    """(C, 2) [intersection, union] counts -> (C,) IoU per class (NaN where the class is absent from both)."""
    return torch.where(counts[:, 1] > 0, counts[:, 0] / counts[:, 1].clamp(min=1.0), torch.nan)


def class_iou(logits: torch.Tensor, target: torch.Tensor, num_classes: int) -> torch.Tensor:
    """(B, C, H, W) logits, (B, H, W) labels -> (C,) IoU of the argmax per class over the batch (NaN if absent)."""
    return iou_from_counts(class_counts(logits, target, num_classes))
