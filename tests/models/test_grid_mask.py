import numpy as np
import pytest
import torch

from prodrive.models.grid_mask import GridMask
from prodrive.models.prodrive_config import prodrive_config


def _reference_mask(h, w, d, width, st_h, st_w):
    """The loop construction of BEVFormer / iPad grid_mask.py (mode 1, no rotation)."""
    hh, ww = int(1.5 * h), int(1.5 * w)
    mask = np.ones((hh, ww), np.float32)
    for i in range(hh // d):
        s = d * i + st_h
        mask[s : min(s + width, hh), :] *= 0
    for i in range(ww // d):
        s = d * i + st_w
        mask[:, s : min(s + width, ww)] *= 0
    mask = mask[(hh - h) // 2 : (hh - h) // 2 + h, (ww - w) // 2 : (ww - w) // 2 + w]
    return 1 - mask


@pytest.mark.parametrize("seed,hw", [(0, (64, 128)), (1, (32, 64)), (7, (448, 768)), (3, (5, 9))])
def test_mask_matches_the_loop_reference_for_the_same_draws(seed, hw):
    h, w = hw
    torch.manual_seed(seed)
    got = GridMask(1.0, 0.5, 1).mask(h, w).numpy()
    torch.manual_seed(seed)  # replay the same draws
    d = int(torch.randint(2, max(3, h), ()))
    st_h, st_w = (int(v) for v in torch.randint(d, (2,)))
    width = min(max(int(d * 0.5 + 0.5), 1), d - 1)
    np.testing.assert_array_equal(got, _reference_mask(h, w, d, width, st_h, st_w))


def test_identity_in_eval_mode_and_when_off_and_masking_in_training():
    x = torch.rand(6, 3, 32, 64)
    g = GridMask(1.0, 0.5, 1)
    assert torch.equal(g.eval()(x), x)
    assert torch.equal(GridMask(0.0).train()(x), x)
    y = g.train()(x)
    zeroed = (y == 0).all(0).all(0)  # one mask for the whole batch
    assert 0.05 < zeroed.float().mean() < 0.6 and torch.equal(y[:, :, ~zeroed], x[:, :, ~zeroed])


def test_mode_zero_keeps_the_complement_and_bad_settings_fail():
    torch.manual_seed(5)
    m1 = GridMask(1.0, 0.5, 1).mask(40, 80)
    torch.manual_seed(5)
    m0 = GridMask(1.0, 0.5, 0).mask(40, 80)
    assert torch.equal(m0, 1 - m1)
    with pytest.raises(ValueError, match="GridMask"):
        GridMask(1.5)


def test_paper_preset_uses_ipads_grid_mask_and_cpu_presets_leave_it_off():
    assert prodrive_config("paper").grid_mask_prob == 0.7
    assert prodrive_config("small").grid_mask_prob == 0.0 and prodrive_config("ci").grid_mask_prob == 0.0
    assert prodrive_config("small", grid_mask_prob=0.7).grid_mask_prob == 0.7


def test_grid_mask_is_a_config_switch_and_old_saved_configs_keep_it_off():
    from dataclasses import asdict

    from prodrive.models.prodrive_config import config_from_dict
    from prodrive.training.config import ExperimentConfig, apply_overrides, from_dict, to_dict

    cfg = apply_overrides(ExperimentConfig(), ["model=prodrive", "model.preset=small", "model.grid_mask_prob=0.7"])
    assert cfg.model.prodrive.grid_mask_prob == 0.7 and from_dict(to_dict(cfg)) == cfg
    old = asdict(prodrive_config("paper"))
    del old["grid_mask_prob"]  # a config saved before GridMask existed
    assert config_from_dict(old).grid_mask_prob == 0.0
    saved = to_dict(ExperimentConfig())
    del saved["model"]["prodrive"]["grid_mask_prob"]
    assert from_dict(saved).model.prodrive.grid_mask_prob == 0.0
