"""The training cache: features and targets of every scene, built once and rebuilt only when the builders change.

navsim users re-cache for a day after any change ; here the cache lives under
``<root>/<builder hash>/`` where the hash covers every builder setting, so a changed image size or BEV grid builds a
new cache beside the old one and an unchanged config reuses it. One ``<log>/<token>.npz`` per scene (no pickle,
written atomically), resumable (finished scenes are skipped), parallel over logs, with a progress bar and a
``manifest.json`` that lists failures by token — a failed scene is an error for training unless explicitly skipped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset
from tqdm import tqdm

from prodrive import __version__
from prodrive.agents.features import TransfuserFeatureConfig, inputs_to_tensors, model_inputs
from prodrive.data.atomic import atomic_write_bytes, atomic_write_text
from prodrive.data.loader import SceneLoader
from prodrive.data.parallel import map_logs
from prodrive.datatypes.sensors import SensorConfig
from prodrive.errors import DataFormatError
from prodrive.maps.raster import BEVRasterConfig, bev_raster_config
from prodrive.models.prodrive_config import ProDriveConfig
from prodrive.training.targets import agent_targets, bev_semantic_target, future_bev_target, trajectory_target

FEATURE_CACHE_FORMAT = "prodrive-feature-cache/1"


@dataclass(frozen=True)
class FeatureBuilderConfig:
    """Everything the feature and target builders depend on (the cache key)."""

    ego_cameras: tuple[str, ...] = ("cam_b0", "cam_f0", "cam_l0", "cam_r0")
    ego_image_hw: tuple[int, int] = (448, 768)
    env_image_hw: tuple[int, int] = (256, 1024)
    lidar_pixels: int = 256
    bev_map_hw: tuple[int, int] = (128, 256)  # rows x forward over 32 m, columns y over +-32 m
    num_poses: int = 8
    num_boxes: int = 30
    # waypoints ahead of the future BEV map of each world-model iteration (t_i + 1; the last is num_poses)
    future_steps: tuple[int, ...] = (4, 8)
    version: int = 2  # bump when a builder's code changes

    @classmethod
    def from_model(cls, cfg: ProDriveConfig) -> "FeatureBuilderConfig":
        return cls(
            ego_cameras=tuple(cfg.ego_cameras),
            ego_image_hw=tuple(cfg.ego_image_hw),
            env_image_hw=tuple(cfg.env_image_hw),
            lidar_pixels=cfg.lidar_pixels,
            bev_map_hw=tuple(cfg.bev_map_hw),
            num_poses=cfg.num_poses,
            num_boxes=cfg.num_detections,
            future_steps=tuple(t + 1 for t in cfg.state_steps),
        )

    @property
    def key(self) -> str:
        blob = json.dumps(dataclasses.asdict(self), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    @property
    def raster(self) -> BEVRasterConfig:
        return bev_raster_config(self.bev_map_hw)

    @property
    def transfuser(self) -> TransfuserFeatureConfig:
        return TransfuserFeatureConfig(
            camera_width=self.env_image_hw[1], camera_height=self.env_image_hw[0], lidar_pixels=self.lidar_pixels
        )


def build_sample(scene, cfg: FeatureBuilderConfig) -> dict[str, np.ndarray]:
    """Features and targets of one :class:`Scene` (loaded with the current frame's sensors and the map)."""
    states, labels = agent_targets(scene, cfg.num_boxes)
    return {
        **model_inputs(scene.get_agent_input(), cfg.ego_cameras, cfg.ego_image_hw, cfg.transfuser),
        "trajectory": trajectory_target(scene, cfg.num_poses).numpy(),  # (T, 3) ego frame
        "agent_states": states.numpy(),
        "agent_labels": labels.numpy(),  # (N, 5), (N,)
        "bev": bev_semantic_target(scene, cfg.raster).numpy().astype(np.int8),  # (H, W)
        # (N, H, W): the scene at each world-model iteration's horizon, in the current frame; the last is the M_f target
        "bev_future_steps": np.stack(
            [future_bev_target(scene, cfg.raster, n).numpy().astype(np.int8) for n in cfg.future_steps]
        ),
    }


def _sample_path(root: Path, log: str, token: str) -> Path:
    return root / log / f"{token}.npz"


def _cache_log(args) -> list[dict]:
    loader, root, cfg, log, tokens = args
    torch.set_num_threads(1)
    rows = []
    for tok in tokens:
        path = _sample_path(root, log, tok)
        if path.is_file():
            rows.append({"token": tok, "log_name": log, "status": "cached"})
            continue
        try:
            arrays = build_sample(loader.get_scene_from_token(tok), cfg)
            buf = io.BytesIO()
            np.savez_compressed(buf, **arrays)
            atomic_write_bytes(path, buf.getvalue())
            rows.append({"token": tok, "log_name": log, "status": "ok"})
        except Exception as e:  # recorded by token, never dropped
            rows.append(
                {
                    "token": tok,
                    "log_name": log,
                    "status": "failed",
                    "error": f"{type(e).__name__}: {e}",
                    "traceback": traceback.format_exc(limit=3),
                }
            )
    return rows


def build_feature_cache(
    loader: SceneLoader,
    cache_root: str | Path,
    cfg: FeatureBuilderConfig,
    tokens: list[str] | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> Path:
    """Build (or resume) the cache of ``tokens`` (default all of the loader's); returns ``<cache_root>/<key>``.

    The loader must have maps (``maps_root``); sensors of the current frame are requested here.
    """
    root = Path(cache_root) / cfg.key
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        root / "builder.json",
        json.dumps({"format": FEATURE_CACHE_FORMAT, "config": dataclasses.asdict(cfg)}, indent=1) + "\n",
    )
    sensors = SensorConfig.build_all_sensors([loader.scene_filter.num_history_frames - 1])
    wanted = set(loader.tokens if tokens is None else tokens)
    per_log = {log: [t for t in toks if t in wanted] for log, toks in loader.get_tokens_list_per_log().items()}
    t0 = time.perf_counter()
    # cached scenes are counted here; a worker gets only its log's missing scenes (a loader of the whole split sent
    # with every task made the parent the bottleneck: ~3 min to resume a fully cached `small` split)
    rows, tasks = [], []
    for log, toks in sorted(per_log.items()):
        cached = {t for t in toks if _sample_path(root, log, t).is_file()}
        rows += [{"token": t, "log_name": log, "status": "cached"} for t in toks if t in cached]
        todo = [t for t in toks if t not in cached]
        if todo:
            tasks.append((loader.subset(todo, sensors), root, cfg, log, todo))
    bar = tqdm(total=sum(len(t[-1]) for t in tasks), desc="feature cache", unit="scene", disable=not progress)
    rows += map_logs(_cache_log, tasks, workers, bar)
    bar.close()
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "cached", "failed")}
    known: dict[str, str] = {}
    old = root / "manifest.json"
    if old.is_file():  # runs on other token subsets share the cache: keep what they listed
        try:
            known = {
                t: log
                for t, log in json.loads(old.read_text())["tokens"].items()
                if _sample_path(root, log, t).is_file()
            }
        except (ValueError, KeyError):
            known = {}
    known.update({r["token"]: r["log_name"] for r in rows if r["status"] != "failed"})
    manifest = {
        "format": FEATURE_CACHE_FORMAT,
        "prodrive_version": __version__,
        "key": cfg.key,
        "expected": len(wanted),
        "counts": counts,
        "seconds": time.perf_counter() - t0,
        "failed": [{k: r[k] for k in ("token", "log_name", "error")} for r in rows if r["status"] == "failed"],
        "tokens": known,
    }
    atomic_write_text(root / "manifest.json", json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    if counts["failed"]:
        first = manifest["failed"][0]
        raise DataFormatError(
            f"feature cache {root}: {counts['failed']} scene(s) failed, e.g. {first['token']} "
            f"({first['log_name']}): {first['error']} (see manifest.json)"
        )
    return root


class FeatureCacheDataset(Dataset):
    """(features, targets, token) per cached scene; images become float in [0, 1]."""

    def __init__(self, root: str | Path, tokens: list[str]) -> None:
        self.root = Path(root)
        manifest_path = self.root / "manifest.json"
        if not manifest_path.is_file():
            raise DataFormatError(f"{manifest_path}: missing; build the feature cache first")
        index = json.loads(manifest_path.read_text())["tokens"]
        missing = [t for t in tokens if t not in index]
        if missing:
            raise DataFormatError(
                f"{self.root}: {len(missing)} token(s) are not in the feature cache, e.g. {missing[0]}"
            )
        self.items = [(index[t], t) for t in tokens]

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int):
        log, tok = self.items[i]
        path = _sample_path(self.root, log, tok)
        try:
            with np.load(path, allow_pickle=False) as f:
                a = {k: f[k] for k in f.files}
        except Exception as e:
            raise DataFormatError(f"{path}: unreadable feature-cache entry ({type(e).__name__}: {e})") from None
        feats = inputs_to_tensors(a)
        targets = {
            "trajectory": torch.from_numpy(a["trajectory"]).float(),
            "agent_states": torch.from_numpy(a["agent_states"]).float(),
            "agent_labels": torch.from_numpy(a["agent_labels"]),
            "bev": torch.from_numpy(a["bev"].astype(np.int64)),
            "bev_future_steps": torch.from_numpy(a["bev_future_steps"].astype(np.int64)),  # (N, H, W)
        }
        targets["bev_future"] = targets["bev_future_steps"][-1]  # (H, W) at num_poses: M_f's target
        return feats, targets, tok
