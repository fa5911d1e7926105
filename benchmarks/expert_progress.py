"""Diagnostic: where the world's expert ("human") loses ego progress (EP) against PDM-Closed, on a curated split.

navsim's EP divides the human's progress by the best PDM-Closed proposal's, so a human slower than PDM-Closed's IDM at
the lane's limit loses EP even where it drives well. This reads what world generation already wrote (the curation's
human and constant-velocity evaluations in ``W/curation/<split>/`` and the metric caches) and prints, for the curated
scenes (constant velocity <= threshold, human >= threshold, the rule of ``synthetic_navtrain`` / ``synthetic_navtest``):
EP and PDMS per family and per event, EP quantiles, and by initial speed the 4-s distance of PDM-Closed's chosen
proposal against the human's. Choose expert settings on the training split (the default), never on the test split.

Usage: python benchmarks/expert_progress.py --world W [--split synthetic_train] [--threshold 0.8] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from prodrive.cli.main import INPUT_ERRORS, _one_line
from prodrive.data.atomic import atomic_write_text
from prodrive.evaluation.curation import curated_tokens
from prodrive.scoring.cache_io import load_manifest, read_verified

SPEED_BANDS = ((0.0, 1.0), (1.0, 4.0), (4.0, 8.0), (8.0, 40.0))  # [m/s] initial ego speed


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _mean(values) -> float:
    return float(100.0 * statistics.mean(values))


def expert_progress(world: Path, split: str, threshold: float) -> dict:
    logs = json.loads((world / "world.json").read_text())["logs"]
    human, cv = (
        {r["token"]: r for r in _jsonl(world / "curation" / split / f"{agent}.jsonl") if r["status"] == "ok"}
        for agent in ("human", "constant_velocity")
    )
    kept = [human[t] for t in curated_tokens(human, cv, threshold)]
    if not kept:
        raise ValueError(f"{world / 'curation' / split}: no curated scenes at threshold {threshold}")
    cache_dir = world / "metric_cache" / split
    manifest = load_manifest(cache_dir)  # every block read below is checked against its SHA-256
    by_family, by_event = defaultdict(list), defaultdict(list)
    rows = []  # (EP, initial speed [m/s], PDM-Closed 4-s distance [m], human 4-s distance [m])
    for h in kept:
        info = logs[h["log_name"]]
        by_family[info["family"]].append(h)
        for e in info["events"]:
            by_event[e].append(h)
        block = read_verified(cache_dir, manifest, h["log_name"], h["token"])
        pdm = np.asarray(block["pdm_closed_states_10hz"])  # (41, 11) x, y, heading first; global
        traj = np.asarray(h["trajectory"])  # (8, 3) the human's poses at 0.5 s .. 4 s; ego frame
        v0 = float(np.hypot(*block["ego_state_array"][3:5]))
        rows.append(
            (h["ego_progress"], v0, float(np.hypot(*(pdm[40, :2] - pdm[0, :2]))), float(np.hypot(*traj[-1, :2])))
        )
    r = np.asarray(rows)
    eps = np.sort(r[:, 0])
    bands = []
    for lo, hi in SPEED_BANDS:
        m = (r[:, 1] >= lo) & (r[:, 1] < hi)
        if m.any():
            bands.append(
                {
                    "speed_mps": [lo, hi],
                    "scenes": int(m.sum()),
                    "ep": float(100 * r[m, 0].mean()),
                    "pdm_closed_4s_m": float(r[m, 2].mean()),
                    "human_4s_m": float(r[m, 3].mean()),
                }
            )
    group = lambda d: {  # noqa: E731
        k: {"scenes": len(v), "ep": _mean(x["ego_progress"] for x in v), "pdms": _mean(x["score"] for x in v)}
        for k, v in sorted(d.items())
    }
    return {
        "world": str(world),
        "split": split,
        "threshold": threshold,
        "scenes": len(kept),
        "pdms": _mean(h["score"] for h in kept),
        "ep": _mean(h["ego_progress"] for h in kept),
        "ep_quantiles": {q: float(eps[min(len(eps) - 1, int(q * len(eps)))]) for q in (0.1, 0.25, 0.5, 0.75, 0.9)},
        "families": group(by_family),
        "events": group(by_event),
        "speed_bands": bands,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", required=True, type=Path)
    ap.add_argument("--split", default="synthetic_train", help="a split of W/curation (default: the training split)")
    ap.add_argument("--threshold", type=float, default=0.8)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    try:
        res = expert_progress(args.world, args.split, args.threshold)
    except INPUT_ERRORS as e:  # a missing or altered world: one line, exit status 2
        print(f"expert_progress: {_one_line(e)}", file=sys.stderr)
        raise SystemExit(2) from None
    if args.json:
        atomic_write_text(Path(args.json), json.dumps(res, indent=1))
    print(
        f"{res['world']} {res['split']}: {res['scenes']} curated scenes, "
        f"human PDMS {res['pdms']:.1f}, EP {res['ep']:.1f}"
    )
    print("EP quantiles " + " / ".join(f"{q}: {v:.2f}" for q, v in res["ep_quantiles"].items()))
    for name, label in (("families", "family"), ("events", "event")):
        print(f"| {label} | scenes | EP | PDMS |\n|---|---|---|---|")
        for k, v in res[name].items():
            print(f"| {k} | {v['scenes']} | {v['ep']:.1f} | {v['pdms']:.1f} |")
    print("| initial speed [m/s] | scenes | EP | PDM-Closed 4 s [m] | human 4 s [m] |\n|---|---|---|---|---|")
    for b in res["speed_bands"]:
        lo, hi = b["speed_mps"]
        print(f"| {lo:g}-{hi:g} | {b['scenes']} | {b['ep']:.1f} | {b['pdm_closed_4s_m']:.1f} | {b['human_4s_m']:.1f} |")


if __name__ == "__main__":
    main()
