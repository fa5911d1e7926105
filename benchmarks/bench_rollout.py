"""Benchmark: the closed-loop re-simulation (``scoring/simulate.py: simulate``) of N proposals, for A/B runs.

PDM-Closed's metric caching simulates 15 proposals per scene, where the cost is the tracker step's ~100 small
kernels per step times 40 steps; a dense scoring call simulates ~1,000. With ``--old PATH`` (a ``scoring/simulate.py``
of another checkout, e.g. a ``git worktree``) the old function runs on the same inputs, alternating with the current
one in the same process (the host's speed drifts between processes), and both must give the same bits.

Usage: python benchmarks/bench_rollout.py [--old /tmp/old/src/prodrive/scoring/simulate.py] [--repeats 25]
    [--json PATH]
Prints the minimum and median ms per call for N = 15 and N = 1040 (the golden scenes' PDM-Closed references and
jittered golden trajectories, 1 thread).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

import prodrive.scoring.simulate as current  # noqa: E402
from bench_contacts import load_old  # noqa: E402
from bench_scoring import inputs as golden_inputs  # noqa: E402
from prodrive.scoring.interpolate import reference_poses  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", default=None, help="scoring/simulate.py of another checkout")
    ap.add_argument("--repeats", type=int, default=25)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    versions = [("current", current.simulate)] + (
        [("old", load_old(args.old, "old_simulate").simulate)] if args.old else []
    )
    props, batch = golden_inputs("cpu", 16, 64)
    refs = torch.cat(
        [batch.pdm_closed_reference[:, None], reference_poses(props, batch.ego_state, batch.time_us)], 1
    ).reshape(-1, 41, 3)  # (16 * 65, 41, 3) rear-axle poses, global
    init = batch.ego_state[:, None].expand(16, 65, 11).reshape(-1, 11)
    rows = []
    for n in (15, 1040):
        ref, ini = refs[:n].contiguous(), init[:n].contiguous()
        outs = [fn(ref, ini) for _, fn in versions]
        if any(not torch.equal(outs[0].view(torch.int64), o.view(torch.int64)) for o in outs[1:]):
            raise SystemExit(f"N = {n}: the two versions' simulated states differ")
        times: dict[str, list[float]] = {name: [] for name, _ in versions}
        for _ in range(args.repeats if n == 15 else max(3, args.repeats // 3)):
            for name, fn in versions:
                t0 = time.perf_counter()
                fn(ref, ini)
                times[name].append(1000 * (time.perf_counter() - t0))
        for name, ts in times.items():
            rows.append({"N": n, "code": name, "min_ms": min(ts), "median_ms": statistics.median(ts)})
            print(f"  N = {n:>4} {name:>8}  min {min(ts):7.2f}  median {statistics.median(ts):7.2f} ms")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
