"""benchmarks/ttc_margin.py: the human's TTC margin and where a learned agent loses TTC."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import ttc_margin  # noqa: E402


def _poses(xy: np.ndarray) -> np.ndarray:
    d = np.diff(np.vstack([[0.0, 0.0], xy]), axis=0)
    return np.concatenate([xy, np.arctan2(d[:, 1], d[:, 0])[:, None]], 1)


def test_stretching_by_one_keeps_the_poses_and_by_more_drives_further_along_the_same_path():
    straight = _poses(np.stack([np.arange(1.0, 9.0) * 2.0, np.zeros(8)], 1))
    assert np.allclose(ttc_margin.stretched(straight, 1.0), straight)
    assert np.allclose(ttc_margin.stretched(straight, 1.5)[:, 0], straight[:, 0] * 1.5)  # past the end: straight on
    a = np.linspace(0.1, np.pi / 2, 8)  # a quarter circle of radius 10 m, turning left
    arc = _poses(np.stack([10.0 * np.sin(a), 10.0 * (1 - np.cos(a))], 1))
    half = ttc_margin.stretched(arc, 0.5)
    assert np.allclose(np.hypot(half[:, 0], half[:, 1] - 10.0), 10.0, atol=0.05)  # still on the circle
    assert (np.diff(half[:, 2]) > 0).all() and half[-1, 2] < arc[-1, 2]
