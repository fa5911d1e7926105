"""Each ProDrive loss term on hand-made inputs (docs/model.md)."""

import math

import pytest
import torch
import torch.nn.functional as F

from prodrive.training import losses as Ls


def traj(x_end: float, y: float = 0.0) -> torch.Tensor:
    t = torch.arange(1, 9, dtype=torch.float32) / 8
    return torch.stack([x_end * t, torch.full_like(t, y), torch.zeros_like(t)], -1)


def test_wta_takes_the_best_proposal_and_weights_earlier_stages_by_gamma():
    gt = traj(20.0)[None]
    stage1 = torch.stack([traj(20.0, 1.0), traj(10.0)])[None]  # best: 1 m lateral everywhere -> L1 1.0
    stage2 = torch.stack([traj(20.0), traj(0.0)])[None]  # exact
    total, _ = Ls.trajectory_loss([stage1, stage2], gt, gamma=0.1, lambda_div=0.0)
    assert float(total) == pytest.approx(0.1 * 1.0 + 0.0)


def test_diversity_is_a_hinge_on_the_closest_pair():
    a = torch.stack([traj(20.0), traj(20.0, 0.5), traj(20.0, 5.0)])[None]
    assert float(Ls.diversity_loss(a)) == pytest.approx(-0.5)
    far = torch.stack([traj(20.0), traj(20.0, 3.0)])[None]
    assert float(Ls.diversity_loss(far)) == pytest.approx(-1.0)  # saturated at margin 1


def test_score_key_agent_and_area_losses():
    logits = torch.zeros(1, 2, 6)
    assert float(Ls.score_loss(logits, torch.tensor([[1.0, 0.0]]))) == pytest.approx(math.log(2))
    pred = torch.zeros(1, 1, 40, 2, 9)
    pred[..., :8] = 1.0
    corners = torch.zeros(1, 1, 40, 2, 4, 2)
    valid = torch.zeros(1, 1, 40, 2, dtype=torch.bool)
    valid[0, 0, :5, 0] = True
    bce, l1 = Ls.key_agent_loss(pred, corners, valid)
    assert float(l1) == pytest.approx(1.0)  # only valid entries count
    assert float(bce) == pytest.approx(math.log(2))
    assert float(Ls.area_loss(torch.full((1, 1, 40, 2), 20.0), torch.ones(1, 1, 40, 2))) < 1e-6


def test_focal_loss_reduces_to_scaled_ce_without_focusing_and_vanishes_when_confident():
    logits = torch.randn(2, 8, 4, 4)
    target = torch.randint(0, 8, (2, 4, 4))
    assert torch.allclose(Ls.focal_loss(logits, target, alpha=0.5, gamma=0.0), 0.5 * F.cross_entropy(logits, target))
    sure = F.one_hot(target, 8).permute(0, 3, 1, 2).float() * 50
    assert float(Ls.focal_loss(sure, target)) < 1e-12


def test_detection_loss_matches_boxes_one_to_one():
    gt = torch.tensor([[[5.0, 0.0, 0.0, 4.0, 2.0], [-8.0, 3.0, 1.0, 4.5, 2.0], [0.0, 0.0, 0.0, 0.0, 0.0]]])
    valid = torch.tensor([[True, True, False]])
    pred = torch.stack([gt[0, 1], torch.zeros(5), gt[0, 0], torch.full((5,), 9.0)])[None]
    logits = torch.tensor([[10.0, -10.0, 10.0, -10.0]])
    cls, box = Ls.detection_loss(pred, logits, gt, valid)
    assert float(box) == 0.0 and float(cls) < 1e-3


def test_imitation_loss_targets_the_proposal_nearest_to_gt():
    gt = traj(20.0)[None]
    props = torch.stack([traj(20.0), traj(0.0), traj(40.0)])[None]
    good = Ls.imitation_loss(torch.tensor([[10.0, 0.0, 0.0]]), props, gt)
    bad = Ls.imitation_loss(torch.tensor([[0.0, 10.0, 0.0]]), props, gt)
    assert float(good) < 0.01 < float(bad)


def test_sim_loss_sums_the_five_metric_bces():
    logits = torch.zeros(2, 3, 5)
    assert float(Ls.sim_loss(logits, torch.ones(2, 3, 5))) == pytest.approx(5 * math.log(2))


def test_align_targets_are_detached_and_normalised():
    score = torch.tensor([[-3.0, -1.0, 0.0]], requires_grad=True)
    sim = torch.zeros(1, 3, 5, requires_grad=True)
    mm = Ls.normalised_reward(score, sim, "minmax")
    assert not mm.requires_grad and torch.allclose(mm, torch.tensor([[0.0, 2 / 3, 1.0]]), atol=1e-5)
    pd = Ls.normalised_reward(score, sim, "pdms")
    assert torch.allclose(pd, torch.full((1, 3), 0.25 * 6 / 12))
    logit = torch.zeros(1, 3, requires_grad=True)
    loss = Ls.align_loss(logit, mm)
    loss.backward()
    assert float(loss.detach()) == pytest.approx(((0.5 - mm) ** 2).mean().item()) and logit.grad is not None
    with pytest.raises(ValueError):
        Ls.normalised_reward(score, sim, "rank")


def test_ego_box_is_drawn_at_the_pose_on_transfusers_grid():
    canvas = torch.zeros(1, 128, 256, dtype=torch.long)
    out = Ls.draw_ego_boxes(canvas, torch.tensor([[8.0, 0.0, 0.0]]), 7, 0.25)
    rows, cols = torch.nonzero(out[0] == 7, as_tuple=True)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (24, 39, 124, 131)  # x 6..10 m, y -1..1 m
    turned = Ls.draw_ego_boxes(canvas, torch.tensor([[8.0, 0.0, math.pi / 2]]), 7, 0.25)
    r2, c2 = torch.nonzero(turned[0] == 7, as_tuple=True)
    assert int(r2.max() - r2.min()) + 1 == 8 and int(c2.max() - c2.min()) + 1 == 16
