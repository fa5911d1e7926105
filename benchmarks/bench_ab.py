"""Benchmark: whole ``score_proposals`` calls of two checkouts in one process, alternating call by call.

The host's speed drifts by 10-20 % between processes and within minutes, more than most single changes save, so a
separate-process A/B needs many alternating runs. Here the old checkout's package is copied under another name
(``prodrive_old``, its imports rewritten), both build the same scenes from the same files, and their calls alternate:
drift hits both alike. Each row: the minimum and median over ``--calls`` calls of each, after ``--warmup`` calls each
(the warm-up builds the scenes' cell grids, as a long-lived cache of scenes holds them), ms per trajectory, the
new / old ratio of the minima and the median over the pairs of adjacent calls of new / old (the steadiest figure
when the host's speed changes from second to second).

Usage: python benchmarks/bench_ab.py --old /tmp/old/src [--calls 15] [--fresh-batch] [--json PATH]
(``--fresh-batch``: every call gets a new SceneBatch of the same prepared scenes, as each training or evaluation step
collates its own, so nothing a batch caches carries over.)
(``git worktree add /tmp/old <rev>`` makes the old checkout.)
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_scoring import _golden, _proposals  # noqa: E402
from dense_scenes import dense_proposals, dense_scene_paths  # noqa: E402

ROWS = (("dense", 16, 64), ("dense", 1, 1024), ("golden", 16, 64), ("golden", 1, 1024))


def import_renamed(src: str, name: str = "prodrive_old"):
    """The package ``prodrive`` under ``src`` imported as ``name`` (a copy with its imports rewritten)."""
    tmp = Path(tempfile.mkdtemp(prefix="bench_ab_"))
    shutil.copytree(Path(src) / "prodrive", tmp / name)
    pattern = re.compile(r"\bprodrive(?=[.\s])")
    for f in (tmp / name).rglob("*.py"):
        text = f.read_text()
        lines = [pattern.sub(name, ln) if re.match(r"\s*(from|import)\s", ln) else ln for ln in text.split("\n")]
        f.write_text("\n".join(lines))
    sys.path.insert(0, str(tmp))
    return importlib.import_module(name)


def make_inputs(pkg: str, scenes: str, b: int, k: int, seed: int = 0):
    """(B, K, 8, 3) proposals and the scene batch, built by package ``pkg`` (the same files and random draws)."""
    scoring = importlib.import_module(f"{pkg}.scoring")
    interchange = importlib.import_module(f"{pkg}.scoring.interchange")
    rng = np.random.default_rng(seed)
    if scenes == "dense":
        paths = dense_scene_paths()
        blocks = [json.loads(paths[i % len(paths)].read_text()) for i in range(b)]
        objs = [interchange.scene_from_interchange(bl) for bl in blocks]
        props = np.stack([dense_proposals(s, k, rng) for s in objs])
    else:
        names = sorted(p.name.replace(".result.json", "") for p in (_golden() / "full").glob("*.result.json"))
        chosen = [names[i % len(names)] for i in range(b)]
        objs = [interchange.load_interchange(_golden() / "full" / f"{n}.result.json") for n in chosen]
        props = _proposals(chosen, k, rng)
    return torch.tensor(props), scoring.SceneBatch.collate(objs), scoring


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", required=True, help="src/ of the old checkout (e.g. a git worktree)")
    ap.add_argument("--calls", type=int, default=15)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--rows", default="all", help="comma-separated scenes:BxK, e.g. dense:16x64 (default all)")
    ap.add_argument(
        "--fresh-batch", action="store_true", help="a new SceneBatch of the same scenes per call (no per-batch caches)"
    )
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    import_renamed(args.old)
    rows = ROWS
    if args.rows != "all":
        rows = [(r.split(":")[0], *map(int, r.split(":")[1].split("x"))) for r in args.rows.split(",")]
    out = []
    print(
        f"{'scenes':>7} {'B x K':>10}  {'old min / median':>18}  {'new min / median':>18}  new/old  [ms per trajectory]"
    )
    for scenes, b, k in rows:
        versions = {}
        for code, pkg in (("old", "prodrive_old"), ("new", "prodrive")):
            props, batch, scoring = make_inputs(pkg, scenes, b, k)
            cfg = scoring.PDMScorerConfig()
            for _ in range(args.warmup):
                scoring.score_proposals(props, batch, cfg)
            versions[code] = (props, batch, scoring, cfg)
        times: dict[str, list[float]] = {"old": [], "new": []}
        for _ in range(args.calls):
            for code, (props, batch, scoring, cfg) in versions.items():
                if args.fresh_batch:  # the same (prepared) scenes, a new batch: what a training step collates
                    batch = type(batch)(**{f.name: getattr(batch, f.name) for f in dataclasses.fields(batch)})
                t0 = time.perf_counter()
                scoring.score_proposals(props, batch, cfg)
                times[code].append(1000 * (time.perf_counter() - t0) / (b * k))
        row = {"scenes": scenes, "B": b, "K": k}
        for code, ts in times.items():
            row[f"{code}_min"], row[f"{code}_median"] = min(ts), statistics.median(ts)
        row["ratio"] = row["new_min"] / row["old_min"]
        row["paired_ratio"] = statistics.median(n / o for n, o in zip(times["new"], times["old"]))
        out.append(row)
        print(
            f"{scenes:>7} {f'{b} x {k}':>10}  {row['old_min']:8.3f} / {row['old_median']:7.3f}  "
            f"{row['new_min']:8.3f} / {row['new_median']:7.3f}  {row['ratio']:7.3f}  {row['paired_ratio']:7.3f}"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
