"""Benchmark: the scorer's collision / TTC contact search and whole calls on the dense scenes, for A/B runs.

Prints (and writes as JSON) two tables, one thread:

* ``first_contacts`` of NC and TTC on the inputs captured from one dense B x K call (``dense_scenes.py``), the minimum
  and median over ``--repeats`` calls; with ``--old PATH`` (a ``scoring/geometry.py`` of another checkout, e.g. a
  ``git worktree``) the old function runs on the same inputs, alternating with the current one in the same process;
* whole ``score_proposals`` calls: ms per trajectory, minimum of ``--calls`` calls after two warm-ups, for dense and
  golden scenes at 16 x 64 and 1 x 1024. For a whole-call A/B, run this script alternately with
  ``PYTHONPATH=OLD/src`` and without, several times, and compare the minima (the host's speed drifts by 10-20 %).

Usage: python benchmarks/bench_contacts.py [--old /tmp/old/src/prodrive/scoring/geometry.py] [--json PATH]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

import prodrive  # noqa: E402
import prodrive.scoring.geometry as geometry  # noqa: E402
import prodrive.scoring.metrics as metrics  # noqa: E402
from bench_scoring import inputs as golden_inputs  # noqa: E402
from dense_scenes import dense_inputs  # noqa: E402
from prodrive.scoring import PDMScorerConfig, score_proposals  # noqa: E402


def load_old(path: str, name: str):
    """The module file of another checkout (e.g. a ``git worktree``) imported as ``name``, beside the current one."""
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses in the module look themselves up there
    spec.loader.exec_module(mod)
    return mod


def contact_table(b: int, k: int, repeats: int, old: str | None) -> list[dict]:
    """Time first_contacts of NC and TTC on the inputs of one dense b x k call."""
    captured = []
    current = geometry.first_contacts

    def capture(*args, **kwargs):
        captured.append((args, kwargs))
        return current(*args, **kwargs)

    metrics.first_contacts = capture
    try:
        props, batch = dense_inputs("cpu", b, k)
        score_proposals(props, batch, PDMScorerConfig())
    finally:
        metrics.first_contacts = current
    versions = [("current", current)] + ([("old", load_old(old, "old_geometry").first_contacts)] if old else [])
    rows = []
    for metric, (args, kwargs) in zip(("NC", "TTC"), captured):
        times: dict[str, list[float]] = {name: [] for name, _ in versions}
        for _ in range(repeats):
            for name, fn in versions:
                t0 = time.perf_counter()
                fn(*args, **kwargs)
                times[name].append(1000 * (time.perf_counter() - t0))
        for name, ts in times.items():
            rows.append(
                {"metric": metric, "B": b, "K": k, "code": name, "min_ms": min(ts), "median_ms": statistics.median(ts)}
            )
    return rows


def call_table(calls: int) -> list[dict]:
    rows = []
    for scenes, make, b, k in (
        ("dense", dense_inputs, 16, 64),
        ("dense", dense_inputs, 1, 1024),
        ("golden", golden_inputs, 16, 64),
        ("golden", golden_inputs, 1, 1024),
    ):
        props, batch = make("cpu", b, k)
        cfg = PDMScorerConfig()
        for _ in range(2):
            score_proposals(props, batch, cfg)
        ts = []
        for _ in range(calls):
            t0 = time.perf_counter()
            score_proposals(props, batch, cfg)
            ts.append(time.perf_counter() - t0)
        rows.append({"scenes": scenes, "B": b, "K": k, "ms_per_trajectory": 1000 * min(ts) / (b * k)})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", default=None, help="scoring/geometry.py of another checkout (first_contacts A/B)")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--calls", type=int, default=7)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    contacts = contact_table(16, 64, args.repeats, args.old)
    print(f"first_contacts on a dense 16 x 64 call ({args.repeats} alternating calls; ms)")
    for r in contacts:
        print(f"  {r['metric']:>4} {r['code']:>8}  min {r['min_ms']:7.1f}  median {r['median_ms']:7.1f}")
    calls = call_table(args.calls)
    print(f"whole calls ({Path(prodrive.__file__).parent}; minimum of {args.calls}; ms per trajectory)")
    for r in calls:
        print(f"  {r['scenes']:>7} {r['B']:>3} x {r['K']:<5} {r['ms_per_trajectory']:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"first_contacts": contacts, "calls": calls}, indent=1) + "\n")


if __name__ == "__main__":
    main()
