"""Reading the per-scene anchor metric table written by ``prodrive anchor-scores`` (docs/model.md, WoTE's sim targets).

One ``<log>.npz`` per log (tokens, (S, 5, N) metrics in ``METRICS`` order, (S, N) PDMS) and ``anchor_scores.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from prodrive.errors import DataFormatError

METRICS = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "ego_progress",
    "time_to_collision_within_bound",
    "comfort",
)


def load_anchor_table(out_dir: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """token -> ((5, N) metrics, (N,) PDMS) from a finished table; errors name a missing or unreadable log file."""
    out_dir = Path(out_dir)
    summary_path = out_dir / "anchor_scores.json"
    if not summary_path.is_file():
        raise DataFormatError(f"{summary_path}: missing; the anchor table was not finished")
    table: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for path in sorted(out_dir.glob("*.npz")):
        try:
            with np.load(path, allow_pickle=False) as f:
                for i, tok in enumerate(f["tokens"].tolist()):
                    table[tok] = (f["metrics"][i], f["score"][i])
        except (OSError, ValueError, KeyError) as e:
            raise DataFormatError(f"{path}: unreadable anchor table ({type(e).__name__}: {e})") from None
    expected = json.loads(summary_path.read_text())["scenes"]
    if len(table) != expected:
        raise DataFormatError(f"{out_dir}: {len(table)} scenes in the anchor table, the summary says {expected}")
    return table
