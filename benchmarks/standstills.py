"""Diagnostic: the scenes constant velocity solves, and where a learned agent collides in them.

NAVSIM's curation drops the scenes a constant-velocity agent already solves (its PDMS above ``--threshold``), so an
agent is never scored on them on the curated split, but it is on the unfiltered one. Per agent (``prodrive eval``'s
per-scene ``<agent>.jsonl``, gzipped or not, on the unfiltered ``--split``), this counts the solved scenes it fails
on NC (an at-fault collision), per family, and how many of those are *standstills*: the logged human moves less
than ``--still`` m in the 4 s (it waits, behind an obstacle or for a walker) while the agent drives off. For those it
gives the median distance the agent's last waypoint lies ahead of the human's. Constant velocity's and the human's
rows are the curation's (``W/curation/<split>/``). docs/benchmarks.md, "Winding roads".

Usage: python benchmarks/standstills.py --world W [--split synthetic_test] [--threshold 0.8] [--still 1.0]
       [--agent NAME=ROWS ...] [--json FILE]
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from prodrive.cli.main import INPUT_ERRORS, _one_line  # noqa: E402
from prodrive.data.atomic import atomic_write_text  # noqa: E402
from prodrive.evaluation.compare import log_families  # noqa: E402
from ttc_margin import diagnostic_parser, read_agents, read_rows, require_world  # noqa: E402


def standstill_collisions(
    rows: dict[str, dict],
    human: dict[str, dict],
    cv: dict[str, dict],
    families: dict[str, str],
    threshold: float = 0.8,
    still: float = 1.0,
) -> dict:
    """NC failures of one agent's ``rows`` on the scenes whose constant-velocity PDMS exceeds ``threshold``.

    Returns ``{"solved": n, "nc_fails": n, "standstills": n, "by_family": {family: nc_fails}, "median_ahead_m": m}``
    where a standstill is an NC failure in which the human's last waypoint lies within ``still`` m of the origin and
    ``median_ahead_m`` is the median distance of the agent's last waypoint from the human's over those.
    """
    solved = [t for t, r in cv.items() if r["score"] > threshold and t in human]
    missing = [t for t in solved if t not in rows]
    if missing:
        raise ValueError(f"the agent's rows lack {len(missing)} of the {len(solved)} solved scenes (e.g. {missing[0]})")
    fails = [t for t in solved if rows[t]["no_at_fault_collisions"] < 1.0]
    ahead = []
    for t in fails:
        h_end = np.asarray(human[t]["trajectory"], dtype=float)[-1, :2]  # (2,) x, y [m] at 4 s; ego frame
        if np.hypot(*h_end) < still:
            ahead.append(float(np.hypot(*(np.asarray(rows[t]["trajectory"], dtype=float)[-1, :2] - h_end))))
    return {
        "solved": len(solved),
        "nc_fails": len(fails),
        "standstills": len(ahead),
        "by_family": dict(sorted(Counter(families.get(human[t]["log_name"], "unknown") for t in fails).items())),
        "median_ahead_m": float(np.median(ahead)) if ahead else None,
    }


def main(argv: list[str] | None = None) -> int:
    ap = diagnostic_parser(__doc__)
    ap.set_defaults(split="synthetic_test")
    ap.add_argument("--threshold", type=float, default=0.8, help="constant-velocity PDMS above which a scene is solved")
    ap.add_argument("--still", type=float, default=1.0, help="the human's 4-s displacement below which it waits [m]")
    args = ap.parse_args(argv)
    try:
        require_world(args.world)
        curation = args.world / "curation" / args.split
        human, cv = read_rows(curation / "human.jsonl"), read_rows(curation / "constant_velocity.jsonl")
        families = log_families(args.world)
        agents = read_agents(args.agent)
        result = {
            name: standstill_collisions(rows, human, cv, families, args.threshold, args.still)
            for name, rows in agents.items()
        }
    except INPUT_ERRORS as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2
    print(f"{args.split}: scenes constant velocity solves (PDMS > {args.threshold}) and the agents' NC failures there")
    print("| agent | solved | NC fails | standstills (human < still) | median ahead of the human [m] | per family |")
    print("|---|---|---|---|---|---|")
    for name, r in result.items():
        ahead = f"{r['median_ahead_m']:.1f}" if r["median_ahead_m"] is not None else "-"
        fam = ", ".join(f"{k} {v}" for k, v in r["by_family"].items())
        print(f"| {name} | {r['solved']} | {r['nc_fails']} | {r['standstills']} | {ahead} | {fam} |")
    if args.json:
        record = {"world": str(args.world), "split": args.split, "threshold": args.threshold, "still": args.still}
        atomic_write_text(args.json, json.dumps({**record, "agents": result}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
