"""Trajectory anchors: a k-means vocabulary of GT futures, and the nearest anchor of each proposal.

Implements docs/model.md "Anchors" (WoTE ``scripts/miscs/k_means_trajs.py``): every future of a split,
(8, 3) x, y [m], heading [rad] in the current rear-axle frame, flattened to 24 values, clustered with
``MiniBatchKMeans(n_clusters=256, random_state=0, batch_size=1000)``; the centres (read from ``cluster_centers_``,
the attribute WoTE's script misses) are saved as ``(N, 8, 3)`` float32. The world model's simulation reward uses
π(k) = argmin_j ‖τ^k − τ̄^j‖₂ over the same 24-vector (``nearest_anchor``).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive.data.atomic import atomic_write_bytes, atomic_write_text
from prodrive.data.loader import SceneLoader


def collect_futures(loader: SceneLoader, num_poses: int = 8, progress: bool = True) -> np.ndarray:
    """(S, num_poses, 3) GT futures of every scene the loader's filter selects; errors name the token."""
    out = np.empty((len(loader), num_poses, 3), dtype=np.float64)
    for i, tok in enumerate(tqdm(loader.tokens, desc="collecting futures", unit="scene", disable=not progress)):
        poses = loader.get_scene_from_token(tok).get_future_trajectory(num_poses).poses
        if poses.shape != (num_poses, 3) or not np.isfinite(poses).all():
            raise ValueError(
                f"scene {tok} ({loader.source_of(tok)}): future trajectory has shape {poses.shape} "
                f"or non-finite values; expected ({num_poses}, 3)"
            )
        out[i] = poses
    return out


def fit_anchors(futures: np.ndarray, num_anchors: int = 256, seed: int = 0, batch_size: int = 1000) -> np.ndarray:
    """(N, T, 3) float32 k-means centres of ``futures`` (S, T, 3), flattened to T*3 values as in WoTE.

    Raises:
        ValueError: fewer scenes than anchors (k-means would return duplicated or empty centres).
    """
    from sklearn.cluster import MiniBatchKMeans

    s, t, c = futures.shape
    if s < num_anchors:
        raise ValueError(f"{s} trajectories cannot make {num_anchors} anchors; use a larger split or fewer anchors")
    km = MiniBatchKMeans(n_clusters=num_anchors, random_state=seed, batch_size=batch_size, n_init=3)
    km.fit(futures.reshape(s, t * c))
    return km.cluster_centers_.reshape(num_anchors, t, c).astype(np.float32)


def save_anchors(anchors: np.ndarray, out: str | Path, meta: dict) -> Path:
    """Atomically write ``anchors`` as ``.npy`` and ``meta`` beside it as ``<name>.json``."""
    out = Path(out)
    buf = io.BytesIO()
    np.save(buf, anchors, allow_pickle=False)
    atomic_write_bytes(out, buf.getvalue())
    atomic_write_text(out.with_suffix(".json"), json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return out


def load_anchors(path: str | Path, num_poses: int = 8) -> torch.Tensor:
    """(N, T, 3) float32 anchors from an ``.npy`` file (never unpickled); errors name the file and the shape."""
    arr = np.load(path, allow_pickle=False)
    if arr.ndim != 3 or arr.shape[1:] != (num_poses, 3) or not np.isfinite(arr).all():
        raise ValueError(f"{path}: anchors must be a finite (N, {num_poses}, 3) array, got shape {arr.shape}")
    return torch.from_numpy(arr.astype(np.float32))


def nearest_anchor(proposals: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
    """π(k) = argmin_j ‖τ^k − τ̄^j‖₂ on the flattened (T*3) vectors; gradients do not flow (detached).

    Args:
        proposals: (..., K, T, 3) x, y [m], heading [rad]; ego frame.
        anchors: (N, T, 3), same frame.

    Returns:
        (..., K) long anchor indices.
    """
    p = proposals.detach().flatten(-2)  # (..., K, T*3)
    a = anchors.to(p).flatten(-2)  # (N, T*3)
    d2 = (p.unsqueeze(-2) - a).square().sum(-1)  # (..., K, N)
    return d2.argmin(-1)
