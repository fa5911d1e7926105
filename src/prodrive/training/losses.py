"""Every loss term of ProDrive (docs/model.md), each a pure function on tensors so it can be tested on hand-made inputs.

Shapes: B batch, K proposals, T poses, S = 40 simulation steps (0.1 s), A = 2 key agents, N detection queries.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment


def pose_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Per-waypoint L1 norm over (x, y, heading), averaged over T: (..., T, 3) x (..., T, 3) -> (...)."""
    return (a - b).abs().sum(-1).mean(-1)


def trajectory_loss(
    proposals: list[torch.Tensor], gt: torch.Tensor, gamma: float = 0.1, lambda_div: float = 0.1
) -> tuple[torch.Tensor, torch.Tensor]:
    """Winner-takes-all L1 over K per stage plus the diversity hinge, accumulated as ``loss = gamma * loss + stage``.

    (iPad ``pad_loss`` / ``diversity_loss``; paper L_traj.) Returns (the combined loss, the last stage's diversity
    term).

    Args:
        proposals: L x (B, K, T, 3). gt: (B, T, 3).
    """
    total = gt.new_zeros(())
    div = gt.new_zeros(())
    for tau in proposals:
        wta = pose_distance(tau, gt[:, None]).min(-1).values.mean()
        div = diversity_loss(tau)
        total = gamma * total + wta + lambda_div * div
    return total, div


def diversity_loss(tau: torch.Tensor) -> torch.Tensor:
    """-min(1, closest pair distance) averaged over B (iPad: zero entries, i.e. the diagonal, replaced by 1). (B, K,
    T, 3).
    """
    d = pose_distance(tau[:, :, None], tau[:, None])  # (B, K, K)
    d = torch.where(d == 0, torch.ones_like(d), d)
    return -d.flatten(1).min(-1).values.clamp(max=1.0).mean()


def score_loss(
    logits: torch.Tensor, pdms: torch.Tensor, subscores: torch.Tensor | None = None, sub_weight: float = 0.0
) -> torch.Tensor:
    """BCE of the PDMS logit (last of 6) against the continuous PDMS, plus optional sub-score BCE. (B, K, 6), (B,
    K), (B, K, 5).
    """
    loss = F.binary_cross_entropy_with_logits(logits[..., -1], pdms)
    if sub_weight and subscores is not None:
        loss = loss + sub_weight * F.binary_cross_entropy_with_logits(logits[..., :5], subscores)
    return loss


def key_agent_loss(pred: torch.Tensor, corners: torch.Tensor, valid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(validity BCE, corner L1 on valid entries). pred (B, K, S, A, 9); corners (B, K, S, A, 4, 2); valid (B, K, S,
    A).
    """
    bce = F.binary_cross_entropy_with_logits(pred[..., 8], valid.to(pred.dtype))
    m = valid[..., None, None].to(pred.dtype)
    l1 = ((pred[..., :8].reshape(corners.shape) - corners).abs() * m).sum() / (m.sum() * 8).clamp(min=1.0)
    return bce, l1


def area_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """BCE of the per-step [non-drivable, oncoming] flags. (B, K, S, 2) logits vs {0, 1}."""
    return F.binary_cross_entropy_with_logits(pred, target.to(pred.dtype))


def bev_ce_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-pixel cross-entropy. (B, C, H, W) logits, (B, H, W) class ids."""
    return F.cross_entropy(logits, target.long())


def focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = 0.5, gamma: float = 2.0) -> torch.Tensor:
    """Multi-class focal loss alpha (1 - p_t)^gamma CE, mean over pixels (WoTE ``FocalLoss``; alpha only scales)."""
    ce = F.cross_entropy(logits.float(), target.long(), reduction="none")
    pt = torch.exp(-ce)
    return (alpha * (1 - pt) ** gamma * ce).mean()


def detection_loss(
    states: torch.Tensor,
    logits: torch.Tensor,
    gt_states: torch.Tensor,
    gt_valid: torch.Tensor,
    box_weight: float = 1.0,
    cls_weight: float = 1.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """TransFuser's Hungarian agent loss: (class BCE, box L1 of the matched pairs).

    Cost = box_weight * L1(states) + cls_weight * (-sigmoid(logit)); unmatched predictions are negatives.
    states (B, N, 5), logits (B, N), gt_states (B, G, 5), gt_valid (B, G).
    """
    b, n = logits.shape
    labels = torch.zeros_like(logits)
    box_losses = []
    with torch.no_grad():
        cost_all = (
            box_weight * torch.cdist(states.float(), gt_states.float(), p=1)
            - cls_weight * logits.sigmoid().float()[..., None]
        ).cpu()
    for i in range(b):
        g = torch.nonzero(gt_valid[i], as_tuple=True)[0]
        if len(g) == 0:
            continue
        rows, cols = linear_sum_assignment(cost_all[i][:, g.cpu()].numpy())
        rows_t = torch.as_tensor(rows, device=logits.device)
        labels[i, rows_t] = 1.0
        box_losses.append((states[i, rows_t] - gt_states[i, g[torch.as_tensor(cols, device=g.device)]]).abs().mean())
    cls = F.binary_cross_entropy_with_logits(logits, labels)
    box = torch.stack(box_losses).mean() if box_losses else states.sum() * 0.0
    return cls, box


def imitation_loss(imitation_logits: torch.Tensor, proposals: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """L_im = -sum_k q^k log r_im^k, mean over B, with q = softmax_k(-||tau^k - tau*||_2) (24-d, tau detached)."""
    with torch.no_grad():
        q = torch.softmax(-(proposals.detach() - gt[:, None]).flatten(2).norm(dim=-1), -1)
    return -(q * F.log_softmax(imitation_logits, -1)).sum(-1).mean()


def sim_loss(sim_logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Sum over the 5 metrics of the mean BCE (docs/model.md). (B, K, 5) logits vs targets in [0, 1]."""
    return F.binary_cross_entropy_with_logits(sim_logits, target, reduction="none").mean((0, 1)).sum()


def normalised_reward(
    score: torch.Tensor, sim_logits: torch.Tensor, mode: str = "minmax", eps: float = 1e-6
) -> torch.Tensor:
    """The world model's score mapped to [0, 1] and detached (the teacher of L_align).

    ``minmax``: per-sample min-max of R^k over K. ``pdms``: S_NC S_DAC (5 S_TTC + 2 S_C + 5 S_EP) / 12 of the sim heads.
    """
    with torch.no_grad():
        if mode == "minmax":
            lo = score.min(-1, keepdim=True).values
            hi = score.max(-1, keepdim=True).values
            return (score - lo) / (hi - lo + eps)
        if mode == "pdms":
            p = torch.sigmoid(sim_logits)
            return p[..., 0] * p[..., 1] * (5 * p[..., 3] + 2 * p[..., 4] + 5 * p[..., 2]) / 12.0
    raise ValueError(f"align normalisation must be 'minmax' or 'pdms', got {mode!r}")


def align_loss(ego_pdms_logit: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L_align = mean over (B, K) of (sigmoid(l_ego) - R~)^2 (paper eq. L_align)."""
    return ((torch.sigmoid(ego_pdms_logit) - target) ** 2).mean()


def draw_ego_boxes(
    canvas: torch.Tensor,
    poses: torch.Tensor,
    value: int,
    pixel_size: float,
    length: float = 4.0,
    width: float = 2.0,
    centre_offset: float = 0.0,
) -> torch.Tensor:
    """Paint an oriented box per sample into BEV canvases (docs/model.md, on the proposals' device).

    Pixel (r, c) has its centre at x = (r + 0.5) * pixel_size, y = (c + 0.5 - W / 2) * pixel_size (TransFuser's grid).

    Args:
        canvas: (B, H, W) class ids. poses: (B, 3) x, y [m], heading [rad]; ego frame (detached here).
    """
    b, h, w = canvas.shape
    poses = poses.detach().to(torch.float32)
    xs = (torch.arange(h, device=canvas.device, dtype=torch.float32) + 0.5) * pixel_size
    ys = (torch.arange(w, device=canvas.device, dtype=torch.float32) + 0.5 - w / 2) * pixel_size
    gx, gy = xs[:, None].expand(h, w), ys[None].expand(h, w)
    c, s = torch.cos(poses[:, 2]), torch.sin(poses[:, 2])
    cx = poses[:, 0] + centre_offset * c
    cy = poses[:, 1] + centre_offset * s
    dx, dy = gx[None] - cx[:, None, None], gy[None] - cy[:, None, None]
    along = dx * c[:, None, None] + dy * s[:, None, None]
    across = -dx * s[:, None, None] + dy * c[:, None, None]
    inside = (along.abs() <= length / 2) & (across.abs() <= width / 2)
    return torch.where(inside, torch.full_like(canvas, value), canvas)
