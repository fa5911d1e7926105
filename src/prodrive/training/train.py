"""``prodrive train``: one entry point for every trainable agent (ProDrive and its ablations, TransFuser, LTF,
EgoStatusMLP).

Writes under the run folder: ``config.json`` (the resolved config), ``checkpoints/`` (every epoch + ``last.ckpt``;
a rerun resumes from ``last.ckpt``), CSV or TensorBoard logs, and ``train_summary.json``.
"""

from __future__ import annotations

import datetime
import json
import time
from pathlib import Path

import lightning as L
import torch
from torch.utils.data import DataLoader

from prodrive.data.loader import SceneLoader
from prodrive.errors import ConfigError, DataFormatError
from prodrive.models.prodrive_config import prodrive_config
from prodrive.training.config import ExperimentConfig, to_dict
from prodrive.training.ego_mlp import train_ego_mlp
from prodrive.training.feature_cache import FeatureBuilderConfig, FeatureCacheDataset, build_feature_cache
from prodrive.training.lightning_base import write_train_summary
from prodrive.training.lr_schedule import schedule_callbacks
from prodrive.training.splits import training_tokens


def _trainer(cfg: ExperimentConfig, out_dir: Path, callbacks: list) -> L.Trainer:
    t = cfg.train
    if t.logger == "tensorboard":
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ConfigError(
                "train.logger=tensorboard needs the tensorboard package (pip install tensorboard); "
                "the default train.logger=csv needs nothing"
            ) from None
        logger = L.pytorch.loggers.TensorBoardLogger(out_dir, name="logs")
    else:
        logger = L.pytorch.loggers.CSVLogger(out_dir, name="logs")
    max_time = datetime.timedelta(minutes=t.max_time_minutes) if t.max_time_minutes > 0 else None
    devices = int(t.devices) if t.devices.isdigit() else t.devices
    return L.Trainer(
        max_epochs=t.max_epochs,
        max_time=max_time,
        accelerator=t.accelerator,
        devices=devices,
        num_nodes=t.num_nodes,
        strategy=t.strategy,
        precision=t.precision,
        gradient_clip_val=t.gradient_clip_val or None,
        default_root_dir=out_dir,
        logger=logger,
        callbacks=callbacks,
        enable_progress_bar=t.progress,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        log_every_n_steps=t.log_every_n_steps,
        deterministic=False,
    )


def prodrive_datasets(loader: SceneLoader, cfg: ExperimentConfig, out_dir: Path, workers: int | None = None):
    """Split logs into train / val, build (or reuse) the feature cache, check the metric cache covers every token."""
    from prodrive.training.pdm_targets import MetricCacheStore

    train_tok, val_tok = training_tokens(loader, cfg.data)
    if cfg.model.agent == "prodrive":
        if not cfg.data.metric_cache:
            raise ConfigError(
                "ProDrive training needs data.metric_cache=<metric cache of the training split> (prodrive "
                "cache-metrics)"
            )
        store = MetricCacheStore(cfg.data.metric_cache, verify=cfg.data.verify_metric_cache)
        missing = [t for t in train_tok + val_tok if t not in store]
        if missing:
            raise DataFormatError(
                f"{len(missing)} training scene(s) are not in the metric cache {cfg.data.metric_cache}, "
                f"e.g. {missing[0]}"
            )
        if cfg.loss.sim_target == "anchor":
            from prodrive.training.pdm_targets import AnchorTargets

            table = AnchorTargets(cfg.data.anchors, cfg.data.anchor_table).table
            absent = [t for t in train_tok + val_tok if t not in table]
            if absent:
                raise DataFormatError(
                    f"{len(absent)} training scene(s) have no row in the anchor table {cfg.data.anchor_table}, "
                    f"e.g. {absent[0]}"
                )
    if loader.maps_root is None:
        raise ConfigError("ProDrive training needs the maps (BEV targets): pass --maps-root or use the NAVSIM layout")
    # TransFuser / LTF read the cache of ProDrive's preset sizes (one cache serves all agents of a preset)
    builder = FeatureBuilderConfig.from_model(
        cfg.model.prodrive if cfg.model.agent == "prodrive" else prodrive_config(cfg.model.preset)
    )
    root = build_feature_cache(
        loader,
        cfg.data.feature_cache or out_dir / "feature_cache",
        builder,
        train_tok + val_tok,
        workers=workers,
        progress=cfg.train.progress,
    )
    return FeatureCacheDataset(root, train_tok), (FeatureCacheDataset(root, val_tok) if val_tok else None)


def collate(items):
    feats, targets, tokens = zip(*items)
    stack = lambda ds: {k: torch.stack([d[k] for d in ds]) for k in ds[0]}  # noqa: E731
    return stack(feats), stack(targets), list(tokens)


def train(loader: SceneLoader, cfg: ExperimentConfig, out_dir: str | Path, workers: int | None = None) -> Path:
    """Train ``cfg.model.agent``; returns the path of ``last.ckpt``."""
    out_dir = Path(out_dir)
    if cfg.model.agent == "ego_status_mlp":
        return train_ego_mlp(loader, cfg, out_dir, progress=cfg.train.progress)
    from prodrive.training.prodrive_module import ProDriveModule
    from prodrive.training.transfuser_module import TransfuserModule

    torch.set_num_threads(cfg.train.num_threads)
    L.seed_everything(cfg.train.seed, workers=True, verbose=False)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "config.json").write_text(json.dumps(to_dict(cfg), indent=1) + "\n")
    train_ds, val_ds = prodrive_datasets(loader, cfg, out_dir, workers)
    t = cfg.train
    train_dl = DataLoader(
        train_ds,
        batch_size=t.batch_size,
        shuffle=True,
        num_workers=t.num_workers,
        collate_fn=collate,
        drop_last=len(train_ds) > t.batch_size,
    )
    val_dl = (
        DataLoader(val_ds, batch_size=t.batch_size, num_workers=t.num_workers, collate_fn=collate) if val_ds else None
    )
    module = ProDriveModule(to_dict(cfg)) if cfg.model.agent == "prodrive" else TransfuserModule(to_dict(cfg))
    ckpt = L.pytorch.callbacks.ModelCheckpoint(
        dirpath=out_dir / "checkpoints",
        save_last=True,
        every_n_epochs=1,
        save_top_k=-1,
        filename="epoch{epoch:03d}",
        auto_insert_metric_name=False,
    )
    callbacks = [ckpt, *schedule_callbacks(t)]
    if t.checkpoint_every_n_steps > 0:  # survive a kill in the middle of a long epoch
        callbacks.append(
            L.pytorch.callbacks.ModelCheckpoint(
                dirpath=out_dir / "checkpoints",
                save_last=True,
                save_top_k=0,
                every_n_train_steps=t.checkpoint_every_n_steps,
            )
        )
    if t.ema_decay > 0:  # the averaged weights are validated and saved as the checkpoint's state_dict
        callbacks.append(L.pytorch.callbacks.EMAWeightAveraging(decay=t.ema_decay))
    trainer = _trainer(cfg, out_dir, callbacks)
    last = out_dir / "checkpoints" / "last.ckpt"
    t0 = time.perf_counter()
    if last.is_file():
        meta = torch.load(last, map_location="cpu", weights_only=True, mmap=True)  # reads only what is printed
        print(f"resuming from {last} (epoch {meta['epoch']}, step {meta['global_step']})", flush=True)
        del meta
    trainer.fit(module, train_dl, val_dl, ckpt_path=str(last) if last.is_file() else None)
    trainer.save_checkpoint(last, weights_only=False)  # full state, also after a max_time stop; all ranks call it
    if trainer.is_global_zero:
        n_val = len(val_ds) if val_ds else 0
        params = sum(p.numel() for p in module.parameters())
        write_train_summary(
            out_dir, cfg.model.agent, trainer, time.perf_counter() - t0, len(train_ds), n_val, parameters=params
        )
    return last
