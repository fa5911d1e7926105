"""Benchmark: PDM-score cost per trajectory vs proposals per scene (K) and scenes per batch (B).

Scenes are the golden metric caches (navsim's own inputs); proposals are their trajectories, rescaled at random.
Prints a table and writes JSON. One torch thread unless --threads. Usage:
    python benchmarks/bench_scoring.py [--device cpu|cuda] [--json FILE] [--quick]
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

from prodrive.scoring import PDMScorerConfig, SceneBatch, ScoringMode, score_proposals
from prodrive.scoring.interchange import load_interchange

NAVSIM_REFERENCE_MS = {"pdm_score_call": (27.0, 46.0), "batched_per_candidate": 5.0}  # pdm_score_v1.md §10 (2-core machine)


def _golden() -> Path:
    return Path(os.environ.get("PRODRIVE_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "golden" / "pdm"


def _proposals(names, k, rng):
    out = []
    for n in names:
        base = np.array(list(json.loads((_golden() / "scenes" / f"{n}.json").read_text())["trajectories"].values()))
        out.append(base[rng.integers(len(base), size=k)] * rng.uniform(0.8, 1.2, (k, 1, 1)))
    return np.stack(out)


def run(device: str, b: int, k: int, cfg: PDMScorerConfig, repeats: int) -> dict:
    names = sorted(p.name.replace(".result.json", "") for p in (_golden() / "full").glob("*.result.json"))
    scenes = [load_interchange(_golden() / "full" / f"{names[i % len(names)]}.result.json", device=device) for i in range(b)]
    batch = SceneBatch.collate(scenes)
    props = torch.tensor(_proposals([names[i % len(names)] for i in range(b)], k, np.random.default_rng(0)), device=device)
    score_proposals(props, batch, cfg)  # warm-up
    times = []
    for _ in range(repeats):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        score_proposals(props, batch, cfg)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    t = float(np.median(times))
    row = {"B": b, "K": k, "mode": cfg.mode.value, "solver": cfg.lstsq_solver, "seconds_per_call": t,
           "ms_per_trajectory": 1e3 * t / (b * k), "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if device.startswith("cuda"):
        row["cuda_max_mem_mb"] = torch.cuda.max_memory_allocated() / 2**20
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default="benchmarks/results/scoring.json")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    grid = [(1, 1), (1, 8), (1, 64), (1, 256), (1, 1024), (4, 64), (16, 64)]
    if args.quick:
        grid = [(1, 8), (1, 64), (4, 64), (16, 64)]
    rows = []
    for b, k in grid:
        rows.append(run(args.device, b, k, PDMScorerConfig(), 3 if b * k <= 256 else 1))
    for cfg in (PDMScorerConfig(lstsq_solver="pinv"), PDMScorerConfig(mode=ScoringMode.STABLE)):
        rows.append(run(args.device, 16, 64, cfg, 1))
    print(f"{'B':>3} {'K':>5} {'mode':>7} {'solver':>8} {'s/call':>8} {'ms/traj':>8} {'x navsim call':>14} {'x navsim batched':>17}")
    for r in rows:
        lo, hi = NAVSIM_REFERENCE_MS["pdm_score_call"]
        r["speedup_vs_navsim_call"] = [lo / r["ms_per_trajectory"], hi / r["ms_per_trajectory"]]
        r["speedup_vs_navsim_batched"] = NAVSIM_REFERENCE_MS["batched_per_candidate"] / r["ms_per_trajectory"]
        print(f"{r['B']:>3} {r['K']:>5} {r['mode']:>7} {r['solver']:>8} {r['seconds_per_call']:>8.3f} {r['ms_per_trajectory']:>8.3f} "
              f"{r['speedup_vs_navsim_call'][0]:>6.0f}-{r['speedup_vs_navsim_call'][1]:<6.0f} {r['speedup_vs_navsim_batched']:>17.1f}")
    res = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "device": args.device, "threads": args.threads,
           "torch": torch.__version__, "navsim_reference_ms": NAVSIM_REFERENCE_MS, "rows": rows}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
