"""Training curves of a run folder (Lightning CSV logs): the loss terms and the PDMS of the proposals per epoch."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from prodrive.viz.figure import save_figure  # noqa: E402


def _epoch_series(rows: list[dict], key: str) -> tuple[list[int], list[float]]:
    xs, ys = [], []
    for r in rows:
        if r.get(key) not in (None, ""):
            xs.append(int(r["epoch"]))
            ys.append(float(r[key]))
    return xs, ys


def save_training_curves(run_dir: str | Path, path: str | Path) -> Path:
    """Plot ``<run>/logs/version_*/metrics.csv`` (all versions: a resumed run continues the curves); returns the
    file.
    """
    files = sorted(Path(run_dir).glob("logs/version_*/metrics.csv"))
    if not files:
        raise FileNotFoundError(f"no CSV logs under {run_dir}/logs (train with train.logger=csv)")
    rows = [r for f in files for r in csv.DictReader(f.open())]
    terms = sorted({k for r in rows for k in r if k.startswith("train/loss_") and k.endswith("_epoch")})
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    colors = plt.get_cmap("tab20")
    for i, k in enumerate(terms):
        xs, ys = _epoch_series(rows, k)
        if xs:
            axes[0].plot(xs, ys, color=colors(i % 20), label=k[len("train/loss_") : -len("_epoch")])
    axes[0].set_yscale("log")
    axes[0].set_xlabel("epoch")
    axes[0].set_title("training loss terms (unweighted)")
    axes[0].legend(fontsize=7, ncol=2)
    for k, label in (
        ("val/pdms_selected", "driven (world-model argmax)"),
        ("val/pdms_ego_scorer", "ego scorer's choice"),
        ("val/pdms_best_proposal", "best of K (oracle)"),
        ("val/pdms_mean_proposal", "mean proposal"),
    ):
        xs, ys = _epoch_series(rows, k)
        if xs:
            axes[1].plot(xs, [100 * y for y in ys], marker="o", ms=3, label=label)
    axes[1].set_xlabel("epoch")
    axes[1].set_ylabel("PDMS (online scorer, validation logs)")
    axes[1].set_title("validation PDMS of the proposals")
    axes[1].legend(fontsize=8)
    return save_figure(fig, path)
