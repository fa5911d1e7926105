"""Benchmark: ProDrive vs TransFuser — parameters, training step time and memory, inference latency per scene.

The training step is the real one of :class:`ProDriveModule` (every loss term, online PDM targets from our scorer
against the golden metric caches, backward, Adam); inputs are random tensors of the preset's shapes. TransFuser runs
in the same process on the same inputs, so the ratio is a same-run comparison. Prints a table and writes JSON.
    python benchmarks/bench_model.py [--presets small,paper] [--device cpu|cuda] [--threads 1] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import time
from pathlib import Path

import numpy as np
import torch

from prodrive.models.prodrive_config import prodrive_config
from prodrive.scoring.interchange import load_interchange
from prodrive.training.config import ExperimentConfig, apply_overrides, to_dict
from prodrive.training.prodrive_module import ProDriveModule
from prodrive.training.transfuser_module import TransfuserModule


class GoldenStore:
    """Metric caches of the golden scenes, cycled over the batch (stands in for a training split's cache)."""

    def __init__(self) -> None:
        root = Path(__file__).resolve().parents[1] / "tests" / "data" / "golden_pdm" / "full"
        self.scenes = [load_interchange(p) for p in sorted(root.glob("*.result.json"))]
        if not self.scenes:
            raise FileNotFoundError(f"no golden metric caches under {root}")

    def get(self, token: str):
        return self.scenes[int(token) % len(self.scenes)]


def batch(cfg, b: int, device: str, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    c = len(cfg.ego_cameras)
    h, w = cfg.ego_image_hw
    k = torch.tensor([[w / 2, 0, w / 2, 0], [0, w / 2, h / 2, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    rot = torch.tensor([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    e2c = torch.eye(4)
    e2c[:3, :3] = rot.T
    e2c[:3, 3] = -rot.T @ torch.tensor([1.0, 0, 1.5])
    feats = {
        "ego_images": torch.rand(b, c, 3, h, w, generator=g),
        "lidar2img": (k @ e2c)[None, None].expand(b, c, 4, 4).contiguous(),
        "ego_status": torch.randn(b, 11, generator=g),
        "env_status": torch.randn(b, 8, generator=g),
        "env_image": torch.rand(b, 3, *cfg.env_image_hw, generator=g),
        "lidar": torch.rand(b, 1, cfg.lidar_pixels, cfg.lidar_pixels, generator=g),
    }
    t = torch.arange(1, 9) * 0.5
    targets = {
        "trajectory": torch.stack([5.0 * t, torch.zeros(8), torch.zeros(8)], -1)[None].expand(b, 8, 3).contiguous(),
        "agent_states": torch.randn(b, cfg.num_detections, 5, generator=g),
        "agent_labels": torch.rand(b, cfg.num_detections, generator=g) > 0.7,
        "bev": torch.randint(0, 7, (b, *cfg.bev_map_hw), generator=g),
        "bev_future": torch.randint(0, 7, (b, *cfg.bev_map_hw), generator=g),
    }
    mv = lambda d: {n: v.to(device) for n, v in d.items()}  # noqa: E731
    return mv(feats), mv(targets), [str(i) for i in range(b)]


def _sync(device):
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def time_train(module, data, device, steps: int, warmup: int = 3) -> tuple[float, float]:
    """Median and min seconds per full training step after ``warmup`` steps (TorchScript's profiling executor and
    the allocator settle over the first few calls)."""
    opt = module.configure_optimizers()
    opt = opt["optimizer"] if isinstance(opt, dict) else opt
    module.log = lambda *a, **k: None  # outside a Trainer
    times = []
    for i in range(steps + warmup):
        _sync(device)
        t0 = time.perf_counter()
        loss = module._step(data, "train")
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        _sync(device)
        if i >= warmup:
            times.append(time.perf_counter() - t0)
    return float(np.median(times)), float(np.min(times))


@torch.no_grad()
def time_infer(model, feats, device, repeats: int) -> float:
    model.eval()
    one = {k: v[:1] for k, v in feats.items()}
    model(one)
    times = []
    for _ in range(repeats):
        _sync(device)
        t0 = time.perf_counter()
        model(one)
        _sync(device)
        times.append(time.perf_counter() - t0)
    model.train()
    return float(np.median(times))


def training_module(agent: str, preset: str, device: str, store: GoldenStore | None = None):
    """The Lightning module of ``agent`` (prodrive or transfuser) at ``preset``; ProDrive's online PDM targets come
    from the golden metric caches (``store``)."""
    over = [f"model={agent}", f"model.preset={preset}"] + (["loss.sim_target=online"] if agent == "prodrive" else [])
    cfg = apply_overrides(ExperimentConfig(), over)
    module = (ProDriveModule if agent == "prodrive" else TransfuserModule)(to_dict(cfg)).to(device)
    if agent == "prodrive":
        module._store = store or GoldenStore()
    return module


def run(preset: str, b: int, device: str, steps: int) -> list[dict]:
    rows = []
    pcfg = prodrive_config(preset)
    feats, targets, toks = batch(pcfg, b, device)
    store = GoldenStore()
    for agent in ("prodrive", "transfuser"):
        module = training_module(agent, preset, device, store)
        if device.startswith("cuda"):
            torch.cuda.reset_peak_memory_stats()
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        med, best = time_train(module, (feats, targets, toks), device, steps)
        infer = time_infer(module.model, feats, device, 3 if preset == "paper" else 10)
        row = {
            "preset": preset,
            "agent": agent,
            "batch": b,
            "params_M": sum(p.numel() for p in module.parameters()) / 1e6,
            "train_step_s": med,
            "train_step_min_s": best,
            "infer_ms_per_scene": 1e3 * infer,
            "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "rss_before_mb": rss0,
        }
        if device.startswith("cuda"):
            row["cuda_peak_mb"] = torch.cuda.max_memory_allocated() / 2**20
        rows.append(row)
        del module
    rows[0]["vs_transfuser_train"] = rows[0]["train_step_s"] / rows[1]["train_step_s"]
    rows[0]["vs_transfuser_infer"] = rows[0]["infer_ms_per_scene"] / rows[1]["infer_ms_per_scene"]
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default="small,paper")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--paper-batch", type=int, default=1, help="batch of the paper preset (16 per GPU in the paper)")
    ap.add_argument("--json", default="benchmarks/results/model.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rows = []
    for preset in args.presets.split(","):
        b = {"paper": args.paper_batch, "small": 8, "ci": 4}[preset]
        rows += run(preset, b, args.device, args.steps if preset != "paper" else 3)
    print(
        f"{'preset':>7} {'agent':>11} {'B':>3} {'params':>8} {'step s':>8} {'infer ms':>9} {'max RSS MB':>10} "
        f"{'ratio':>6}"
    )
    for r in rows:
        ratio = f"{r['vs_transfuser_train']:.2f}" if "vs_transfuser_train" in r else ""
        print(
            f"{r['preset']:>7} {r['agent']:>11} {r['batch']:>3} {r['params_M']:>7.2f}M {r['train_step_s']:>8.3f} "
            f"{r['infer_ms_per_scene']:>9.1f} {r['max_rss_mb']:>10.0f} {ratio:>6}"
        )
    res = {
        "machine": f"{platform.machine()} {os.cpu_count()} cores",
        "device": args.device,
        "threads": args.threads,
        "torch": torch.__version__,
        "rows": rows,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
