"""The Lightning plumbing the trainable agents share: train/val steps and per-term logging."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L
import torch

from prodrive.agents.checkpoint import checkpoint_meta
from prodrive.data.atomic import atomic_write_text
from prodrive.training.pdm_targets import MetricCacheStore


class TermLoggingModule(L.LightningModule):
    """Subclasses implement ``_step(batch, stage) -> loss`` and report with :meth:`log_terms`; they set ``self.cfg``
    (an :class:`~prodrive.training.config.ExperimentConfig`)."""

    _store: MetricCacheStore | None = None

    @property
    def store(self) -> MetricCacheStore:
        """The training split's metric cache (``data.metric_cache``), opened on first use."""
        if self._store is None:
            if not self.cfg.data.metric_cache:
                raise ValueError(f"{self.cfg.model.agent} training needs data.metric_cache (the split's metric cache)")
            self._store = MetricCacheStore(self.cfg.data.metric_cache, verify=self.cfg.data.verify_metric_cache)
        return self._store

    def on_validation_epoch_end(self) -> None:
        """``val/train_minutes``: the training wall time so far (Lightning's Timer, kept across resumes), the x axis
        of the study's validation curves; logged only where ``train.max_time_minutes`` set a Timer."""
        timer = next((c for c in self.trainer.callbacks if isinstance(c, L.pytorch.callbacks.Timer)), None)
        if timer is not None and not self.trainer.sanity_checking:
            elapsed = torch.tensor(timer.time_elapsed("train") / 60.0, dtype=torch.float32)
            self.log("val/train_minutes", elapsed, on_epoch=True, sync_dist=True)

    def _step(self, batch, stage: str) -> torch.Tensor:
        raise NotImplementedError

    def log_terms(
        self, stage: str, total: torch.Tensor, terms: dict, metrics: dict | None = None, batch_size: int = 1
    ) -> None:
        """``<stage>/loss``, ``<stage>/loss_<term>`` for every term and ``<stage>/<metric>``; per step in training,
        per epoch (synchronised across DDP ranks) in validation."""
        on_step = stage == "train"
        kw = dict(on_step=on_step, on_epoch=True, batch_size=batch_size, sync_dist=not on_step)
        for k, v in terms.items():
            self.log(f"{stage}/loss_{k}", v.detach(), **kw)
        for k, v in (metrics or {}).items():
            self.log(f"{stage}/{k}", v, prog_bar=k == "pdms_selected", **kw)
        self.log(f"{stage}/loss", total.detach(), prog_bar=True, **kw)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        """Record what the checkpoint is (agent, preset, format), checked by ``agents.checkpoint.read_checkpoint``."""
        checkpoint["prodrive"] = checkpoint_meta(self.cfg.model.agent, self.cfg.model.preset)

    def training_step(self, batch, _):
        return self._step(batch, "train")

    def validation_step(self, batch, _):
        return self._step(batch, "val")


def write_train_summary(
    out_dir: Path, agent: str, trainer: L.Trainer, seconds: float, train_scenes: int, val_scenes: int, **extra
) -> None:
    """``train_summary.json``: steps, time, data sizes and the last logged metrics; written last and atomically, so
    its presence marks a finished run (benchmarks/bench_learning.py skips those)."""
    summary = {
        "agent": agent,
        "epochs_done": trainer.current_epoch,
        "global_step": trainer.global_step,
        "seconds": seconds,
        "train_scenes": train_scenes,
        "val_scenes": val_scenes,
        **extra,
        "metrics": {k: float(v) for k, v in trainer.callback_metrics.items()},
    }
    atomic_write_text(Path(out_dir) / "train_summary.json", json.dumps(summary, indent=1) + "\n")
