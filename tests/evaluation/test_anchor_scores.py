"""The anchor table (docs/model.md): per-anchor PDM sub-scores of every cached scene, resumable, never partial."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.errors import DataFormatError
from prodrive.evaluation.anchor_scores import METRICS, load_anchor_table, score_anchors
from prodrive.evaluation.cache import CacheJob, cache_metrics, read_cache
from prodrive.scoring import SceneBatch, score_proposals
from prodrive.scoring.interchange import scene_from_interchange


def _anchors() -> torch.Tensor:
    """(3, 8, 3): standing still, straight at 8 m/s, a left arc; ego frame."""
    t = torch.arange(1, 9, dtype=torch.float64) * 0.5
    still = torch.zeros(8, 3, dtype=torch.float64)
    straight = torch.stack([8 * t, 0 * t, 0 * t], -1)
    h = 0.08 * 6 * t
    left = torch.stack([torch.sin(h) / 0.08, (1 - torch.cos(h)) / 0.08, h], -1)
    return torch.stack([still, straight, left])


@pytest.fixture(scope="module")
def cache_dir(ci_world, tmp_path_factory):
    paths, yaml_path = data_paths(ci_world, "synthetic_test")
    out = tmp_path_factory.mktemp("anchor_cache")
    cache_metrics(CacheJob(paths, load_scene_filter(yaml_path), out), workers=2, progress=False)
    return out


def test_table_matches_one_scoring_call_per_anchor_and_resumes(cache_dir, tmp_path):
    anchors = _anchors()
    summary = score_anchors(cache_dir, anchors, tmp_path, progress=False)
    table = load_anchor_table(tmp_path)
    manifest = json.loads((cache_dir / "manifest.json").read_text())
    assert summary["scenes"] == len(table) == manifest["expected"] and summary["logs_scored"] == summary["logs"]
    for tok in sorted(table)[:3]:
        metrics, score = table[tok]
        assert metrics.shape == (len(METRICS), 3) and score.shape == (3,)
        scene = SceneBatch.collate(
            [scene_from_interchange(read_cache(cache_dir / manifest["tokens"][tok] / f"{tok}.json.gz"))]
        )
        for k in range(3):
            res = score_proposals(anchors[k][None, None], scene)
            for j, name in enumerate(METRICS):
                assert metrics[j, k] == pytest.approx(float(getattr(res, name)[0, 0]), abs=1e-6), (tok, k, name)
            assert score[k] == pytest.approx(float(res.score[0, 0]), abs=1e-6)
    # every row is a valid PDM result: discrete multipliers/weights, EP in [0, 1], PDMS by navsim's formula
    m = np.stack([v[0] for v in table.values()]).astype(np.float64)  # (S, 5, 3)
    nc, dac, ep, ttc, c = (m[:, METRICS.index(n)] for n in METRICS)
    for x in (nc, dac, ttc, c):
        assert np.isin(x, (0.0, 0.5, 1.0)).all()
    assert ((ep >= 0) & (ep <= 1)).all()
    pdms = np.stack([v[1] for v in table.values()])
    np.testing.assert_allclose(pdms, nc * dac * (5 * ep + 5 * ttc + 2 * c) / 12, atol=1e-6)
    assert len(np.unique(pdms.round(3))) > 3  # the three anchors are told apart across scenes
    before = {p.name: p.read_bytes() for p in tmp_path.glob("*.npz")}
    again = score_anchors(cache_dir, anchors, tmp_path, progress=False)
    assert again["logs_reused"] == again["logs"] and again["logs_scored"] == 0
    assert before == {p.name: p.read_bytes() for p in tmp_path.glob("*.npz")}


def test_an_incomplete_metric_cache_is_refused(cache_dir, tmp_path):
    broken = tmp_path / "cache"
    shutil.copytree(cache_dir, broken)
    manifest = json.loads((broken / "manifest.json").read_text())
    manifest["counts"]["failed"] = 1
    (broken / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DataFormatError, match="incomplete"):
        score_anchors(broken, _anchors(), tmp_path / "out", progress=False)


def test_a_missing_log_file_is_reported_when_loading(cache_dir, tmp_path):
    score_anchors(cache_dir, _anchors(), tmp_path, progress=False)
    next(tmp_path.glob("*.npz")).unlink()
    with pytest.raises(DataFormatError, match="scenes in the anchor table"):
        load_anchor_table(tmp_path)


def test_anchor_scores_command_writes_a_loadable_table(cache_dir, tmp_path):
    from prodrive.cli.main import main
    from prodrive.training.anchors import save_anchors

    a = save_anchors(_anchors().numpy().astype(np.float32), tmp_path / "a.npy", {})
    assert (
        main(["anchor-scores", "--metric-cache", str(cache_dir), "--anchors", str(a), "--out", str(tmp_path / "t")])
        == 0
    )
    table = load_anchor_table(tmp_path / "t")
    assert len(table) == json.loads((cache_dir / "manifest.json").read_text())["expected"]
