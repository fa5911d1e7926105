"""Diagnostic: how much margin the logged human keeps on TTC and NC, and where a learned agent loses it.

The human of a curated split is never faulted (the expert check), but a planner that imitates it slightly badly may
be, if the human drives at the edge of the time-to-collision bound. Part 1 drives the human's own path further or
less far in the same 4 s (every waypoint moved to ``factor`` times its arc length along the path, headings taken
from the path; past its end the path is extended along the last heading) and counts the scenes where TTC or NC
fail. Part 2, for each agent's per-scene rows (``prodrive eval``'s ``<agent>.jsonl``, gzipped or not, on the same
split), gives per family the share of scenes failing TTC and NC, and in the TTC-failing scenes the median error of
the agent's x along each waypoint against the human's (positive: ahead of the human). docs/benchmarks.md, "Where
TransFuser loses TTC".

Usage: python benchmarks/ttc_margin.py --world W [--split synthetic_navtest] [--factors 0.97,1.03,1.05,1.1]
       [--agent NAME=ROWS ...] [--json FILE]
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive.cli.main import INPUT_ERRORS, _one_line
from prodrive.data.atomic import atomic_write_text
from prodrive.data.scene_filter import load_scene_filter
from prodrive.evaluation.cache import cache_file
from prodrive.evaluation.compare import log_families
from prodrive.scoring import SceneBatch, score_proposals
from prodrive.scoring.cache_io import load_manifest, read_verified
from prodrive.scoring.interchange import scene_from_interchange

SOURCE_SPLIT = {"synthetic_navtest": "synthetic_test", "synthetic_navtrain": "synthetic_train"}


def stretched(poses: np.ndarray, factor: float) -> np.ndarray:
    """(8, 3) ego-frame poses moved to ``factor`` times their arc length along their own path (from the origin).

    Positions are interpolated on the polyline origin -> poses (extended past its end along the last heading),
    headings on the same arc lengths (unwrapped).
    """
    pts = np.vstack([[0.0, 0.0], poses[:, :2]])  # (9, 2) x, y [m]; ego frame
    heading = np.unwrap(np.concatenate([[0.0], poses[:, 2]]))  # (9,) [rad]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])  # (9,) arc length [m]
    target = s[1:] * factor
    out = np.empty_like(poses)
    for i, t in enumerate(target):
        if t <= s[-1] or s[-1] == 0.0:
            out[i, 0] = np.interp(t, s, pts[:, 0])
            out[i, 1] = np.interp(t, s, pts[:, 1])
            out[i, 2] = np.interp(t, s, heading)
        else:  # beyond the path's end: straight on along the last heading
            extra = t - s[-1]
            out[i, :2] = pts[-1] + extra * np.array([np.cos(heading[-1]), np.sin(heading[-1])])
            out[i, 2] = heading[-1]
    return out


def diagnostic_parser(doc: str) -> argparse.ArgumentParser:
    """The arguments the per-scene diagnostics share: --world, --split, --agent NAME=ROWS (repeatable), --json."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--world", required=True, type=Path)
    ap.add_argument("--split", default="synthetic_navtest")
    ap.add_argument("--agent", action="append", default=[], help="NAME=ROWS (prodrive eval's <agent>.jsonl[.gz])")
    ap.add_argument("--json", type=Path)
    return ap


def require_world(world: Path) -> None:
    """Refuse a folder that is not a generated world (the caller turns it into one line and exit status 2)."""
    if not (world / "world.json").is_file():
        raise FileNotFoundError(f"{world}: no world.json (not a generated world)")


def read_rows(path: Path) -> dict[str, dict]:
    """token -> row of the scored scenes of ``prodrive eval``'s per-scene ``<agent>.jsonl`` (gzipped or not)."""
    raw = gzip.decompress(path.read_bytes()) if path.name.endswith(".gz") else path.read_bytes()
    return {r["token"]: r for r in map(json.loads, raw.decode().splitlines()) if r.get("status") == "ok"}


def read_agents(specs: list[str]) -> dict[str, dict[str, dict]]:
    """``--agent NAME=ROWS`` arguments -> name -> :func:`read_rows` of ROWS."""
    agents = {}
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep or not name:
            raise ValueError(f"--agent {spec!r}: expected NAME=ROWS")
        agents[name] = read_rows(Path(path))
    return agents


def human_rows(world: Path, split: str) -> dict[str, dict]:
    """The human's rows (the curation's evaluation of the source split) of every scene of ``split``."""
    source = SOURCE_SPLIT.get(split, split)
    tokens = set(load_scene_filter(world / "scene_filters" / f"{split}.yaml").tokens or ())
    rows = read_rows(world / "curation" / source / "human.jsonl")
    human = {t: r for t, r in rows.items() if not tokens or t in tokens}
    if tokens - set(human):
        raise ValueError(f"{world}/curation/{source}/human.jsonl lacks {len(tokens - set(human))} scenes of {split}")
    return human


def human_margin(
    world: Path, split: str, factors: list[float], families: dict[str, str]
) -> tuple[dict, dict[str, dict]]:
    """Part 1; returns (per factor: counts overall and per family, the human's rows of the split)."""
    source = SOURCE_SPLIT.get(split, split)
    human = human_rows(world, split)
    cache = world / "metric_cache" / source
    manifest = load_manifest(cache)
    out = {f: {"all": [0, 0, 0]} for f in factors}  # [scenes, TTC fails, NC fails]
    for tok, r in tqdm(sorted(human.items()), desc="human stretched", unit="scene"):
        block = read_verified(cache, manifest, r["log_name"], tok, True)
        scene = scene_from_interchange(block, str(cache_file(cache, r["log_name"], tok)))
        poses = np.asarray(r["trajectory"], dtype=np.float64)
        props = torch.tensor(np.stack([stretched(poses, f) for f in factors]))[None]  # (1, F, 8, 3)
        res = score_proposals(props, SceneBatch.collate([scene]))
        for k, f in enumerate(factors):
            m = res.result(0, k)
            for key in ("all", families.get(r["log_name"], "unknown")):
                c = out[f].setdefault(key, [0, 0, 0])
                c[0] += 1
                c[1] += m["time_to_collision_within_bound"] < 1.0
                c[2] += m["no_at_fault_collisions"] < 1.0
    return out, human


def agent_losses(rows: dict[str, dict], human: dict[str, dict], families: dict[str, str]) -> dict:
    """Part 2 for one agent: per family TTC / NC fail shares and the median x error per waypoint where TTC fails."""
    missing = set(human) - set(rows)
    if missing:
        raise ValueError(f"the agent's rows lack {len(missing)} scenes of the split (e.g. {sorted(missing)[0]})")
    per: dict[str, dict] = {}
    for key in ["all", *sorted({families.get(r["log_name"], "unknown") for r in human.values()})]:
        toks = [t for t in human if key == "all" or families.get(human[t]["log_name"], "unknown") == key]
        fail = [t for t in toks if rows[t]["time_to_collision_within_bound"] < 1.0]
        err = [np.asarray(rows[t]["trajectory"])[:, 0] - np.asarray(human[t]["trajectory"])[:, 0] for t in fail]
        per[key] = {
            "scenes": len(toks),
            "ttc_fail_share": len(fail) / len(toks),
            "nc_fail_share": sum(rows[t]["no_at_fault_collisions"] < 1.0 for t in toks) / len(toks),
            "median_x_error_where_ttc_fails": np.median(err, axis=0).round(3).tolist() if err else None,
            "median_human_x4_where_ttc_fails": float(np.median([human[t]["trajectory"][-1][0] for t in fail]))
            if fail
            else None,
        }
    return per


def main(argv: list[str] | None = None) -> int:
    ap = diagnostic_parser(__doc__)
    ap.add_argument("--factors", default="0.97,1.03,1.05,1.1")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        require_world(args.world)
        factors = [float(f) for f in args.factors.split(",")]
        agents = read_agents(args.agent)
        families = log_families(args.world)
        margin, human = human_margin(args.world, args.split, [1.0, *factors], families)
        losses = {name: agent_losses(rows, human, families) for name, rows in agents.items()}
    except INPUT_ERRORS as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2
    print(f"The human of {args.split} ({len(human)} scenes) driven f times as far along its own path:")
    print("| f | TTC fails | NC fails | per family (TTC fails / scenes) |\n|---|---|---|---|")
    for f, c in margin.items():
        fam = ", ".join(f"{k} {v[1]}/{v[0]}" for k, v in sorted(c.items()) if k != "all")
        print(f"| {f:.2f} | {c['all'][1]} ({100 * c['all'][1] / c['all'][0]:.1f} %) | {c['all'][2]} | {fam} |")
    for name, per in losses.items():
        print(f"\n{name}: | family | scenes | TTC fails | NC fails | median x error per waypoint where TTC fails [m] |")
        for key, p in per.items():
            err = " ".join(f"{v:+.2f}" for v in p["median_x_error_where_ttc_fails"] or [])
            print(
                f"| {key} | {p['scenes']} | {100 * p['ttc_fail_share']:.1f} % | {100 * p['nc_fail_share']:.1f} % "
                f"| {err} (human x(4 s) {p['median_human_x4_where_ttc_fails'] or 0:.1f} m) |"
            )
    if args.json:
        record = {"world": str(args.world), "split": args.split, "human_margin": margin, "agents": losses}
        atomic_write_text(
            args.json, json.dumps({**record, "human_margin": {str(k): v for k, v in margin.items()}}, indent=1) + "\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
