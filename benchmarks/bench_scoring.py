"""Benchmark: PDM-score cost per trajectory vs proposals per scene (K) and scenes per batch (B).

Scenes are the golden metric caches (navsim's own inputs); proposals are their trajectories, rescaled at random.
Prints a table and writes JSON. One torch thread unless --threads. Usage:
    python benchmarks/bench_scoring.py [--device cpu|cuda] [--json FILE] [--quick] [--no-memory]

"peak MB" is the peak extra resident memory of one call (scenes loaded beforehand; a fresh process per row; Linux).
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


def inputs(device: str, b: int, k: int, seed: int = 0) -> tuple[torch.Tensor, SceneBatch]:
    """(B, K, 8, 3) proposals and the batch of B golden scenes (cycled) they are scored against."""
    names = sorted(p.name.replace(".result.json", "") for p in (_golden() / "full").glob("*.result.json"))
    scenes = [load_interchange(_golden() / "full" / f"{names[i % len(names)]}.result.json", device=device) for i in range(b)]
    props = torch.tensor(_proposals([names[i % len(names)] for i in range(b)], k, np.random.default_rng(seed)), device=device)
    return props, SceneBatch.collate(scenes)


def run(device: str, b: int, k: int, cfg: PDMScorerConfig, repeats: int) -> dict:
    props, batch = inputs(device, b, k)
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


def _status_mb(field: str) -> float:
    """A memory field of /proc/self/status (VmRSS: resident now; VmHWM: peak since start or the last reset) [MB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return float(line.split()[1]) / 1024
    raise KeyError(field)


def _call_memory(device: str, b: int, k: int, cfg: PDMScorerConfig) -> float:
    """Peak extra resident memory [MB] of one score_proposals call, scenes loaded and collated beforehand.

    Resets the kernel's peak-RSS counter (``/proc/self/clear_refs`` = 5, Linux) before the call; NaN elsewhere.
    """
    torch.set_num_threads(1)
    props, batch = inputs(device, b, k)
    try:
        Path("/proc/self/clear_refs").write_text("5")
        before = _status_mb("VmRSS")
    except (OSError, KeyError):
        return float("nan")
    score_proposals(props, batch, cfg)
    return _status_mb("VmHWM") - before


def call_memory(device: str, b: int, k: int, cfg: PDMScorerConfig) -> float:
    """:func:`_call_memory` in a fresh process: memory an earlier call freed but kept mapped would hide the peak."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(_call_memory, device, b, k, cfg).result()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default="benchmarks/results/scoring.json")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-memory", action="store_true", help="skip the per-call peak memory")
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
    if not args.no_memory:
        cfgs = {("navsim", "cholesky"): PDMScorerConfig(), ("navsim", "pinv"): PDMScorerConfig(lstsq_solver="pinv"),
                ("stable", "cholesky"): PDMScorerConfig(mode=ScoringMode.STABLE)}
        for r in rows:
            r["call_peak_mb"] = call_memory(args.device, r["B"], r["K"], cfgs[(r["mode"], r["solver"])])
    print(f"{'B':>3} {'K':>5} {'mode':>7} {'solver':>8} {'s/call':>8} {'ms/traj':>8} {'x navsim call':>14} {'x navsim batched':>17}"
          f" {'peak MB':>8}")
    for r in rows:
        lo, hi = NAVSIM_REFERENCE_MS["pdm_score_call"]
        r["speedup_vs_navsim_call"] = [lo / r["ms_per_trajectory"], hi / r["ms_per_trajectory"]]
        r["speedup_vs_navsim_batched"] = NAVSIM_REFERENCE_MS["batched_per_candidate"] / r["ms_per_trajectory"]
        print(f"{r['B']:>3} {r['K']:>5} {r['mode']:>7} {r['solver']:>8} {r['seconds_per_call']:>8.3f} {r['ms_per_trajectory']:>8.3f} "
              f"{r['speedup_vs_navsim_call'][0]:>6.0f}-{r['speedup_vs_navsim_call'][1]:<6.0f} {r['speedup_vs_navsim_batched']:>17.1f}"
              f" {r.get('call_peak_mb', float('nan')):>8.0f}")
    res = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "device": args.device, "threads": args.threads,
           "torch": torch.__version__, "navsim_reference_ms": NAVSIM_REFERENCE_MS, "rows": rows}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
