"""Benchmark: PDM-score cost per trajectory vs proposals per scene (K) and scenes per batch (B), golden and dense
scenes.

Golden scenes are the golden metric caches (navsim's own inputs; proposals are their trajectories, rescaled at
random). Dense scenes come from ``dense_scenes.py`` (generated 4-way / T junctions, car parks and straights with 61-69
objects, 2,950-3,200 observation boxes over the 51 frames, up to 41 map polygons; proposals are rescaled PDM-Closed
references and arcs). Per-scene preparation (the polygon index and its cell grid, built once per scene and cached on
it) is timed apart: "s/call" is a call on prepared scenes, "cold s/call" the first call on fresh ones. The scaling
section scores the dense scenes with their objects thinned out and plots cost against objects and map polygons.
Prints tables and writes JSON (and a PNG with --plot). One torch thread unless --threads. Usage:
    python benchmarks/bench_scoring.py [--device cpu|cuda] [--json FILE] [--quick] [--no-memory] [--plot FILE]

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

from dense_scenes import dense_inputs, dense_scene_paths
from prodrive.scoring import PDMScorerConfig, SceneBatch, ScoringMode, score_proposals
from prodrive.scoring.interchange import load_interchange

# navsim v1.1 on the project's 2-core machine, one thread: per pdm_score call and per candidate of its batched path, on
# the golden scenes and on dense scenes of the kind dense_scenes.py builds (45-55 objects, junction maps); recorded
# when the scorer was built (navsim is not a dependency, so it cannot run in this benchmark)
NAVSIM_REFERENCE_MS = {
    "pdm_score_call": (27.0, 46.0),
    "batched_per_candidate": 5.0,
    "dense_pdm_score_call": 25.7,
    "dense_batched_per_candidate": 5.65,
}


def _golden() -> Path:
    """navsim v1.1's golden scenes and results, kept as test data."""
    return Path(__file__).resolve().parents[1] / "tests" / "data" / "golden_pdm"


def _proposals(names, k, rng):
    out = []
    for n in names:
        base = np.array(list(json.loads((_golden() / "scenes" / f"{n}.json").read_text())["trajectories"].values()))
        out.append(base[rng.integers(len(base), size=k)] * rng.uniform(0.8, 1.2, (k, 1, 1)))
    return np.stack(out)


def inputs(device: str, b: int, k: int, seed: int = 0) -> tuple[torch.Tensor, SceneBatch]:
    """(B, K, 8, 3) proposals and the batch of B golden scenes (cycled) they are scored against."""
    names = sorted(p.name.replace(".result.json", "") for p in (_golden() / "full").glob("*.result.json"))
    scenes = [
        load_interchange(_golden() / "full" / f"{names[i % len(names)]}.result.json", device=device) for i in range(b)
    ]
    props = torch.tensor(
        _proposals([names[i % len(names)] for i in range(b)], k, np.random.default_rng(seed)), device=device
    )
    return props, SceneBatch.collate(scenes)


def _timed(props, batch, cfg, device) -> float:
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    score_proposals(props, batch, cfg)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return time.perf_counter() - t0


def run(device: str, b: int, k: int, cfg: PDMScorerConfig, repeats: int, dense: bool = False) -> dict:
    make = dense_inputs if dense else inputs
    props, batch = make(device, b, k)
    cold = _timed(props, batch, cfg, device)  # fresh scenes: builds their polygon indices (and grids if asked enough)
    props, batch = make(device, b, k)
    for idx, ego in zip(batch.polygon_indices, batch.ego_state.tolist()):
        idx.grid((ego[0], ego[1]))  # prepared scenes (what a long-lived cache of scenes holds)
    score_proposals(props, batch, cfg)  # warm-up
    t = float(np.median([_timed(props, batch, cfg, device) for _ in range(repeats)]))
    row = {
        "scenes": "dense" if dense else "golden",
        "B": b,
        "K": k,
        "mode": cfg.mode.value,
        "solver": cfg.lstsq_solver,
        "seconds_per_call": t,
        "cold_seconds_per_call": cold,
        "ms_per_trajectory": 1e3 * t / (b * k),
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if device.startswith("cuda"):
        row["cuda_max_mem_mb"] = torch.cuda.max_memory_allocated() / 2**20
    return row


def preparation(dense: bool) -> dict:
    """Per-scene preparation [ms]: loading the interchange file, the slab polygon index, the cell grid (median of
    the scenes).
    """
    paths = dense_scene_paths() if dense else sorted((_golden() / "full").glob("*.result.json"))
    rows = []
    for p in paths:
        t0 = time.perf_counter()
        scene = load_interchange(p)
        t1 = time.perf_counter()
        idx = scene.polygon_index()
        t2 = time.perf_counter()
        idx.grid((float(scene.ego_state[0]), float(scene.ego_state[1])))
        t3 = time.perf_counter()
        g = idx.grid((0.0, 0.0))
        rows.append((t1 - t0, t2 - t1, t3 - t2, (g.start.numel() * 4 + g.polys.numel() * 3) / 1e3))
    med = np.median(np.array(rows), 0)
    return {
        "scenes": "dense" if dense else "golden",
        "load_ms": 1e3 * med[0],
        "polygon_index_ms": 1e3 * med[1],
        "grid_ms": 1e3 * med[2],
        "grid_kb": med[3],
    }


def scaling(device: str, cfg: PDMScorerConfig, b: int = 10, k: int = 64) -> list[dict]:
    """ms per trajectory of the dense scenes (prepared) with their objects thinned to a fraction, and per scene."""
    from dense_scenes import thin_objects

    rows = []
    for keep in (0.0, 0.25, 0.5, 0.75, 1.0):
        props, batch = dense_inputs(device, b, k, transform=lambda block: thin_objects(block, keep))
        for idx, ego in zip(batch.polygon_indices, batch.ego_state.tolist()):
            idx.grid((ego[0], ego[1]))
        score_proposals(props, batch, cfg)
        t = min(_timed(props, batch, cfg, device) for _ in range(3))
        rows.append(
            {
                "kind": "objects",
                "keep": keep,
                "objects": float(batch.obs_valid.any(1).sum(-1).float().mean()),
                "polygons": float((batch.map_types >= 0).sum(-1).float().mean()),
                "ms_per_trajectory": 1e3 * t / (b * k),
            }
        )
    for i in range(b):  # one scene at a time: cost against its own polygons and objects
        props, batch = dense_inputs(device, 1, 256, scene_offset=i)
        batch.polygon_indices[0].grid(tuple(batch.ego_state[0, :2].tolist()))
        score_proposals(props, batch, cfg)
        t = min(_timed(props, batch, cfg, device) for _ in range(3))
        rows.append(
            {
                "kind": "scene",
                "scene": i,
                "objects": int(batch.obs_valid.any(1).sum()),
                "polygons": int((batch.map_types >= 0).sum()),
                "ms_per_trajectory": 1e3 * t / 256,
            }
        )
    return rows


def _status_mb(field: str) -> float:
    """A memory field of /proc/self/status (VmRSS: resident now; VmHWM: peak since start or the last reset) [MB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return float(line.split()[1]) / 1024
    raise KeyError(field)


def _call_memory(device: str, b: int, k: int, cfg: PDMScorerConfig, dense: bool = False) -> float:
    """Peak extra resident memory [MB] of one score_proposals call, scenes loaded and collated beforehand.

    Resets the kernel's peak-RSS counter (``/proc/self/clear_refs`` = 5, Linux) before the call; NaN elsewhere.
    """
    torch.set_num_threads(1)
    props, batch = (dense_inputs if dense else inputs)(device, b, k)
    try:
        Path("/proc/self/clear_refs").write_text("5")
        before = _status_mb("VmRSS")
    except (OSError, KeyError):
        return float("nan")
    score_proposals(props, batch, cfg)
    return _status_mb("VmHWM") - before


def call_memory(device: str, b: int, k: int, cfg: PDMScorerConfig, dense: bool = False) -> float:
    """:func:`_call_memory` in a fresh process: memory an earlier call freed but kept mapped would hide the peak."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(_call_memory, device, b, k, cfg, dense).result()


def _plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    obj = [r for r in rows if r["kind"] == "objects"]
    axes[0].plot([r["objects"] for r in obj], [r["ms_per_trajectory"] for r in obj], "o-")
    axes[0].set(xlabel="objects per scene (dense scenes thinned)", ylabel="ms per trajectory", title="B x K = 10 x 64")
    sc = [r for r in rows if r["kind"] == "scene"]
    pts = axes[1].scatter(
        [r["polygons"] for r in sc], [r["ms_per_trajectory"] for r in sc], c=[r["objects"] for r in sc], cmap="viridis"
    )
    fig.colorbar(pts, ax=axes[1], label="objects")
    axes[1].set(xlabel="map polygons of the scene", ylabel="ms per trajectory", title="one dense scene x 256")
    for ax in axes:
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default="benchmarks/results/scoring.json")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-memory", action="store_true", help="skip the per-call peak memory")
    ap.add_argument("--plot", default=None, help="PNG of the cost against objects and polygons")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    grid = [(1, 1), (1, 8), (1, 64), (1, 256), (1, 1024), (4, 64), (16, 64)]
    dense_grid = [(1, 64), (1, 256), (1, 1024), (4, 64), (16, 64), (16, 256)]
    if args.quick:
        grid, dense_grid = [(1, 8), (1, 64), (4, 64), (16, 64)], [(1, 64), (16, 64)]
    rows = []
    for b, k in grid:
        rows.append(run(args.device, b, k, PDMScorerConfig(), 5 if b * k <= 256 else 3))
    for b, k in dense_grid:
        rows.append(run(args.device, b, k, PDMScorerConfig(), 5 if b * k <= 256 else 3, dense=True))
    for cfg in (PDMScorerConfig(lstsq_solver="pinv"), PDMScorerConfig(mode=ScoringMode.STABLE)):
        rows.append(run(args.device, 16, 64, cfg, 1))
    if not args.no_memory:
        cfgs = {
            ("navsim", "cholesky"): PDMScorerConfig(),
            ("navsim", "pinv"): PDMScorerConfig(lstsq_solver="pinv"),
            ("stable", "cholesky"): PDMScorerConfig(mode=ScoringMode.STABLE),
        }
        for r in rows:
            r["call_peak_mb"] = call_memory(
                args.device, r["B"], r["K"], cfgs[(r["mode"], r["solver"])], r["scenes"] == "dense"
            )
    print(
        f"{'scenes':>7} {'B':>3} {'K':>5} {'mode':>7} {'solver':>8} {'s/call':>8} {'cold s/call':>11} {'ms/traj':>8} "
        f"{'x navsim call':>14} {'x navsim batched':>17} {'peak MB':>8}"
    )
    for r in rows:
        if r["scenes"] == "dense":
            lo = hi = NAVSIM_REFERENCE_MS["dense_pdm_score_call"]
            batched = NAVSIM_REFERENCE_MS["dense_batched_per_candidate"]
        else:
            lo, hi = NAVSIM_REFERENCE_MS["pdm_score_call"]
            batched = NAVSIM_REFERENCE_MS["batched_per_candidate"]
        r["speedup_vs_navsim_call"] = [lo / r["ms_per_trajectory"], hi / r["ms_per_trajectory"]]
        r["speedup_vs_navsim_batched"] = batched / r["ms_per_trajectory"]
        span = f"{r['speedup_vs_navsim_call'][0]:.0f}" + (f"-{r['speedup_vs_navsim_call'][1]:.0f}" if hi != lo else "")
        print(
            f"{r['scenes']:>7} {r['B']:>3} {r['K']:>5} {r['mode']:>7} {r['solver']:>8} {r['seconds_per_call']:>8.3f} "
            f"{r['cold_seconds_per_call']:>11.3f} {r['ms_per_trajectory']:>8.3f} {span:>14} "
            f"{r['speedup_vs_navsim_batched']:>17.1f}"
            f" {r.get('call_peak_mb', float('nan')):>8.0f}"
        )
    prep = [preparation(False), preparation(True)]
    print("\nper-scene preparation (median): scenes, load ms, polygon index ms, cell grid ms, grid KB")
    for p in prep:
        print(
            f"  {p['scenes']:>7} {p['load_ms']:8.1f} {p['polygon_index_ms']:8.1f} {p['grid_ms']:8.1f} "
            f"{p['grid_kb']:8.0f}"
        )
    scale = [] if args.quick else scaling(args.device, PDMScorerConfig())
    if scale:
        print("\ncost against objects (dense scenes thinned, 10 x 64) and per dense scene (1 x 256)")
        for r in scale:
            what = f"keep {r['keep']:.2f}" if r["kind"] == "objects" else f"scene {r['scene']}"
            print(
                f"  {what:>10}  objects {r['objects']:5.1f}  polygons {r['polygons']:5.1f}  ms/traj "
                f"{r['ms_per_trajectory']:.3f}"
            )
        if args.plot:
            _plot(scale, args.plot)
            print(f"wrote {args.plot}")
    res = {
        "machine": f"{platform.machine()} {os.cpu_count()} cores",
        "device": args.device,
        "threads": args.threads,
        "torch": torch.__version__,
        "navsim_reference_ms": NAVSIM_REFERENCE_MS,
        "rows": rows,
        "preparation": prep,
        "scaling": scale,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
