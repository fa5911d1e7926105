"""Per-anchor PDM sub-scores of every cached scene: the world model's simulation-reward table.

Implements the anchor table of docs/model.md (WoTE ``scripts/miscs/gen_multi_trajs_pdm_score.py``) with
the proposal fixes adopted there: the standard 4 s / 40 x 0.1 s simulation and ego progress normalised against
PDM-Closed per anchor, exactly as one navsim ``pdm_score`` call per anchor would (``score_proposals``).

Output: one ``<log>.npz`` per log in ``out_dir`` (resumable: finished logs are skipped; atomic writes) with
``tokens`` (S,), ``metrics`` (S, 5, N) float32 in WoTE's order ``METRICS`` and ``score`` (S, N) float32 PDMS; then
``anchor_scores.json`` with the counts and the anchors' and metric cache's hashes.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive.data.atomic import atomic_write_bytes, atomic_write_text
from prodrive.scoring import PDMScorerConfig, SceneBatch, score_proposals
from prodrive.scoring.anchor_table import METRICS, load_anchor_table  # noqa: F401 (re-exported)
from prodrive.scoring.cache_io import load_manifest, read_verified
from prodrive.scoring.interchange import scene_from_interchange


def _load_manifest(cache_dir: Path) -> dict:
    return load_manifest(cache_dir, require_complete=True)


def score_log(
    cache_dir: Path,
    log: str,
    tokens: list[str],
    anchors: torch.Tensor,
    config: PDMScorerConfig,
    batch_scenes: int = 4,
    manifest: dict | None = None,
) -> dict[str, np.ndarray]:
    """Score all anchors (N, 8, 3) in every scene of one log; returns the arrays of its ``.npz``."""
    n = anchors.shape[0]
    manifest = _load_manifest(cache_dir) if manifest is None else manifest
    metrics = np.empty((len(tokens), len(METRICS), n), dtype=np.float32)
    score = np.empty((len(tokens), n), dtype=np.float32)
    for i in range(0, len(tokens), batch_scenes):
        chunk = tokens[i : i + batch_scenes]
        scenes = [scene_from_interchange(read_verified(cache_dir, manifest, log, t)) for t in chunk]
        props = anchors.to(torch.float64)[None].expand(len(chunk), -1, -1, -1)  # (b, N, 8, 3) ego frame
        res = score_proposals(props, SceneBatch.collate(scenes), config)
        for j, name in enumerate(METRICS):
            metrics[i : i + len(chunk), j] = getattr(res, name).float().numpy()
        score[i : i + len(chunk)] = res.score.float().numpy()
    return {"tokens": np.array(tokens), "metrics": metrics, "score": score}


def score_anchors(
    cache_dir: str | Path,
    anchors: torch.Tensor,
    out_dir: str | Path,
    config: PDMScorerConfig = PDMScorerConfig(),
    progress: bool = True,
) -> dict:
    """Build (or resume) the anchor table of every scene in a complete metric cache; returns the summary."""
    cache_dir, out_dir = Path(cache_dir), Path(out_dir)
    manifest = _load_manifest(cache_dir)
    anchors = anchors.detach().cpu()
    if anchors.ndim != 3 or anchors.shape[1:] != (8, 3):
        raise ValueError(f"anchors must have shape (N, 8, 3), got {tuple(anchors.shape)}")
    anchor_hash = hashlib.sha256(anchors.numpy().astype(np.float32).tobytes()).hexdigest()[:16]
    out_dir.mkdir(parents=True, exist_ok=True)
    per_log: dict[str, list[str]] = {}
    for tok, log in sorted(manifest["tokens"].items()):
        per_log.setdefault(log, []).append(tok)
    done = skipped = 0
    for log in tqdm(sorted(per_log), desc="scoring anchors", unit="log", disable=not progress):
        path = out_dir / f"{log}.npz"
        if path.is_file():
            with np.load(path, allow_pickle=False) as f:
                if sorted(f["tokens"].tolist()) == sorted(per_log[log]) and f["metrics"].shape[-1] == anchors.shape[0]:
                    skipped += 1
                    continue
        arrays = score_log(cache_dir, log, per_log[log], anchors, config)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(path, buf.getvalue())
        done += 1
    summary = {
        "metrics": list(METRICS),
        "num_anchors": int(anchors.shape[0]),
        "anchors_sha256_16": anchor_hash,
        "metric_cache_hash": manifest["hash"],
        "scenes": len(manifest["tokens"]),
        "logs": len(per_log),
        "logs_scored": done,
        "logs_reused": skipped,
        "mode": config.mode.value,
    }
    atomic_write_text(out_dir / "anchor_scores.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return summary
