"""The Lightning plumbing the trainable agents share: train/val steps and per-term logging."""

from __future__ import annotations

import lightning as L
import torch

from prodrive.agents.checkpoint import checkpoint_meta


class TermLoggingModule(L.LightningModule):
    """Subclasses implement ``_step(batch, stage) -> loss`` and report with :meth:`log_terms`."""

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
