"""Training EgoStatusMLP with Lightning (the navsim baseline; the template the ProDrive trainer extends)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import lightning as L
import torch
from torch.utils.data import DataLoader, Dataset

from prodrive.agents.checkpoint import checkpoint_meta
from prodrive.agents.features import status_feature
from prodrive.data.loader import SceneLoader
from prodrive.models.ego_mlp import EgoMLPConfig, EgoStatusMLP
from prodrive.training.config import ExperimentConfig, to_dict
from prodrive.training.lightning_base import write_train_summary
from prodrive.training.lr_schedule import schedule_callbacks
from prodrive.training.splits import training_tokens
from prodrive.training.targets import trajectory_target


class EgoStatusDataset(Dataset):
    """(ego status (8,), future poses (8, 3)) for the given tokens; computed once, kept in memory (tiny)."""

    def __init__(self, loader: SceneLoader, tokens: list[str]) -> None:
        self.items = []
        for tok in tokens:
            scene = loader.get_scene_from_token(tok)
            self.items.append((status_feature(scene.get_agent_input(), "ego_mlp"), trajectory_target(scene)))

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int):
        return self.items[i]


class EgoMLPModule(L.LightningModule):
    def __init__(
        self, hidden_dim: int = 512, lr: float = 1e-4, config: dict | None = None, status_inputs: str = "full"
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.model = EgoStatusMLP(EgoMLPConfig(hidden_dim=hidden_dim, status_inputs=status_inputs))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.model(x)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        preset = ((self.hparams.get("config") or {}).get("model") or {}).get("preset")
        checkpoint["prodrive"] = checkpoint_meta("ego_status_mlp", preset)

    def _step(self, batch, stage: str) -> torch.Tensor:
        x, y = batch
        loss = torch.nn.functional.l1_loss(self(x), y)
        self.log(f"{stage}/loss", loss, on_step=stage == "train", on_epoch=True, prog_bar=True, batch_size=len(x))
        return loss

    def training_step(self, batch, _):
        return self._step(batch, "train")

    def validation_step(self, batch, _):
        return self._step(batch, "val")

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)


def train_ego_mlp(loader: SceneLoader, cfg: ExperimentConfig, out_dir: Path, progress: bool = True) -> Path:
    """Fit EgoStatusMLP; writes ``config.json``, CSV logs and checkpoints (last.ckpt, resumable) under ``out_dir``."""
    torch.set_num_threads(cfg.train.num_threads)
    L.seed_everything(cfg.train.seed, workers=True, verbose=False)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "config.json").write_text(json.dumps(to_dict(cfg), indent=1) + "\n")
    train_tok, val_tok = training_tokens(loader, cfg.data)
    train_dl = DataLoader(
        EgoStatusDataset(loader, train_tok),
        batch_size=cfg.train.batch_size,
        shuffle=True,
        num_workers=cfg.train.num_workers,
    )
    val_dl = (
        DataLoader(
            EgoStatusDataset(loader, val_tok), batch_size=cfg.train.batch_size, num_workers=cfg.train.num_workers
        )
        if val_tok
        else None
    )
    module = EgoMLPModule(cfg.model.hidden_dim, cfg.train.lr, to_dict(cfg), cfg.model.status_inputs)
    ckpt = L.pytorch.callbacks.ModelCheckpoint(dirpath=out_dir / "checkpoints", save_last=True, every_n_epochs=1)
    trainer = L.Trainer(
        max_epochs=cfg.train.max_epochs,
        accelerator=cfg.train.accelerator,
        devices=cfg.train.devices,
        strategy=cfg.train.strategy,
        precision=cfg.train.precision,
        gradient_clip_val=cfg.train.gradient_clip_val or None,
        default_root_dir=out_dir,
        logger=L.pytorch.loggers.CSVLogger(out_dir, name="logs"),
        callbacks=[ckpt, *schedule_callbacks(cfg.train)],
        enable_progress_bar=progress,
        enable_model_summary=False,
        num_sanity_val_steps=0,
    )
    last = out_dir / "checkpoints" / "last.ckpt"
    t0 = time.perf_counter()
    trainer.fit(module, train_dl, val_dl, ckpt_path=str(last) if last.is_file() else None)
    write_train_summary(out_dir, cfg.model.agent, trainer, time.perf_counter() - t0, len(train_tok), len(val_tok))
    return last
