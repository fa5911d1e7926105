"""The learning-rate schedule every trainable agent shares (``train.warmup_steps``, ``train.lr_schedule``).

The factor applied to each parameter group's base rate (``train.lr``, ``train.lr_env``) before every optimiser step:

    f = min(1, (step + 1) / warmup_steps) * d(p),   d = 1 (``constant``) or (1 + cos(pi p)) / 2 (``cosine``)

where ``p`` in [0, 1] is the progress through the run. A run with a wall-clock budget (``train.max_time_minutes``,
as every study trains) measures progress in training time, read from Lightning's Timer (kept across resumes), so the
rate reaches 0 when the budget does and the last checkpoint is taken where the SGD noise has died down; without a
budget, progress is ``step / trainer.estimated_stepping_batches`` (``max_epochs`` epochs). The factor is a function
of the step and the elapsed time only, so a resumed run continues the schedule where it stopped.
"""

from __future__ import annotations

import math

import lightning as L

from prodrive.training.config import TrainConfig


class LRSchedule(L.pytorch.callbacks.Callback):
    """Sets ``lr = base * f`` in every parameter group of every optimiser at the start of each training batch."""

    def __init__(self, cfg: TrainConfig) -> None:
        self.cfg = cfg
        self._base: list[list[float]] | None = None

    def progress(self, trainer: L.Trainer) -> float:
        if self.cfg.max_time_minutes > 0:
            timer = next(c for c in trainer.callbacks if isinstance(c, L.pytorch.callbacks.Timer))
            done = timer.time_elapsed("train") / (60.0 * self.cfg.max_time_minutes)
        else:
            done = trainer.global_step / max(1, trainer.estimated_stepping_batches)
        return min(1.0, max(0.0, done))

    def factor(self, step: int, progress: float) -> float:
        w = self.cfg.warmup_steps
        f = min(1.0, (step + 1) / w) if w > 0 else 1.0
        if self.cfg.lr_schedule == "cosine":
            f *= 0.5 * (1.0 + math.cos(math.pi * progress))
        return f

    def on_train_batch_start(self, trainer: L.Trainer, pl_module, batch, batch_idx: int) -> None:
        if self._base is None:  # the configured rates, as the optimisers were built
            self._base = [[g.get("initial_lr", g["lr"]) for g in opt.param_groups] for opt in trainer.optimizers]
            for opt, base in zip(trainer.optimizers, self._base):
                for g, lr in zip(opt.param_groups, base):
                    g["initial_lr"] = lr
        f = self.factor(trainer.global_step, self.progress(trainer))
        for opt, base in zip(trainer.optimizers, self._base):
            for g, lr in zip(opt.param_groups, base):
                g["lr"] = lr * f


def schedule_callbacks(cfg: TrainConfig) -> list[L.pytorch.callbacks.Callback]:
    """``[LRSchedule]`` where the rate changes during the run, else ``[]`` (the optimisers keep ``train.lr``)."""
    return [LRSchedule(cfg)] if cfg.warmup_steps > 0 or cfg.lr_schedule != "constant" else []
