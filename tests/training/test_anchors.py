"""Trajectory anchors: k-means vocabulary of GT futures and the nearest-anchor lookup (docs/model.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from prodrive.cli.common import scene_loader
from prodrive.cli.main import build_parser, main
from prodrive.training.anchors import collect_futures, fit_anchors, load_anchors, nearest_anchor, save_anchors


def _families(rng: np.random.Generator, n_per: int) -> tuple[np.ndarray, np.ndarray]:
    """Three distinct manoeuvres (straight, left, right) with 0.1 m noise: (3*n_per, 8, 3) and their means (3, 8, 3)."""
    t = np.arange(1, 9) * 0.5
    means = []
    for curv in (0.0, 0.05, -0.05):
        s = 8.0 * t
        h = curv * s
        x = s if curv == 0 else np.sin(h) / curv
        y = 0 * s if curv == 0 else (1 - np.cos(h)) / curv
        means.append(np.stack([x, y, h], -1))
    means = np.stack(means)
    futures = np.concatenate([m + rng.normal(0, 0.1, (n_per, 8, 3)) for m in means])
    return futures, means


def test_fit_anchors_recovers_distinct_manoeuvres_and_is_deterministic():
    futures, means = _families(np.random.default_rng(0), 200)
    anchors = fit_anchors(futures, num_anchors=3, seed=0, batch_size=100)
    assert anchors.shape == (3, 8, 3) and anchors.dtype == np.float32
    # every manoeuvre has an anchor within noise of its mean
    d = np.linalg.norm((anchors[:, None] - means[None]).reshape(3, 3, -1), axis=-1)  # (anchor, family)
    assert d.min(0).max() < 0.1
    np.testing.assert_array_equal(anchors, fit_anchors(futures, num_anchors=3, seed=0, batch_size=100))


def test_fit_anchors_refuses_more_anchors_than_trajectories():
    with pytest.raises(ValueError, match="cannot make 256 anchors"):
        fit_anchors(np.zeros((10, 8, 3)), num_anchors=256)


def test_nearest_anchor_matches_brute_force_and_is_batch_polymorphic():
    g = torch.Generator().manual_seed(0)
    anchors = torch.randn(16, 8, 3, generator=g)
    props = torch.randn(2, 5, 8, 3, generator=g, requires_grad=True)
    idx = nearest_anchor(props, anchors)
    assert idx.shape == (2, 5) and not idx.requires_grad
    for b in range(2):
        for k in range(5):
            brute = min(range(16), key=lambda j: float((props[b, k].detach() - anchors[j]).flatten().norm()))
            assert idx[b, k] == brute
    assert torch.equal(nearest_anchor(props[0], anchors), idx[0])


def test_load_anchors_names_the_file_on_a_wrong_shape(tmp_path):
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((4, 6, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="bad.npy.*shape \\(4, 6, 3\\)"):
        load_anchors(bad)
    good = save_anchors(np.ones((4, 8, 3), dtype=np.float32), tmp_path / "a.npy", {"k": 1})
    assert load_anchors(good).shape == (4, 8, 3)
    assert json.loads((tmp_path / "a.json").read_text()) == {"k": 1}


def test_anchors_command_builds_a_vocabulary_from_a_split(ci_world, tmp_path):
    out = tmp_path / "anchors_8.npy"
    assert (
        main(
            ["anchors", "--data", str(ci_world), "--split", "synthetic_train", "--num-anchors", "8", "--out", str(out)]
        )
        == 0
    )
    anchors = load_anchors(out)
    meta = json.loads(out.with_suffix(".json").read_text())
    assert anchors.shape == (8, 8, 3) and meta["num_anchors"] == 8 and meta["scenes"] >= 8
    # 8 anchors summarise the futures better than their single mean does
    args = build_parser().parse_args(["anchors", "--data", str(ci_world), "--split", "synthetic_train"])
    futures = collect_futures(scene_loader(args), progress=False)
    mean_fde = float(np.linalg.norm(futures[:, -1, :2] - futures.mean(0)[-1, :2], axis=-1).mean())
    assert meta["mean_final_displacement_to_nearest_m"] < mean_fde
