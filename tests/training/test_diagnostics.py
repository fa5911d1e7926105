"""World-model diagnostics: rank correlation with ties, reranking PDMS, per-class IoU."""

import numpy as np
import torch
from scipy.stats import spearmanr

from prodrive.training.diagnostics import average_ranks, class_iou, reranking, spearman


def test_spearman_with_ties_matches_scipy_and_is_nan_for_constant_rows():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(6, 16))
    b = np.round(rng.uniform(0, 1, size=(6, 16)) * 3) / 3  # PDMS-like, many ties
    got = spearman(torch.tensor(a), torch.tensor(b)).numpy()
    ref = np.array([spearmanr(x, y).statistic for x, y in zip(a, b)])
    np.testing.assert_allclose(got, ref, atol=1e-12)
    assert torch.isnan(spearman(torch.tensor(a[:1]), torch.ones(1, 16, dtype=torch.float64)))[0]
    assert average_ranks(torch.tensor([[3.0, 1.0, 3.0]])).tolist() == [[2.5, 1.0, 2.5]]


def test_reranking_reports_each_choice_and_iou_per_class():
    pdms = torch.tensor([[0.2, 0.9, 0.5]], dtype=torch.float64)
    r = reranking(torch.tensor([[0.0, 2.0, 1.0]]), torch.tensor([[3.0, 0.0, 1.0]]), pdms)
    assert float(r["pdms_world_model_choice"]) == 0.9 and float(r["pdms_ego_scorer_choice"]) == 0.2
    assert float(r["pdms_best_of_k"]) == 0.9 and abs(float(r["pdms_random_proposal"]) - 1.6 / 3) < 1e-12
    assert float(r["wm_rank_corr"]) == 1.0
    logits = torch.zeros(1, 3, 2, 2)
    logits[0, 1, 0, :] = 1.0  # predicts class 1 on the top row, class 0 elsewhere
    target = torch.tensor([[[1, 0], [0, 0]]])
    iou = class_iou(logits, target, 3)
    assert float(iou[1]) == 0.5 and abs(float(iou[0]) - 2 / 3) < 1e-12 and torch.isnan(iou[2])
