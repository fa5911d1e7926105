"""Diagnostic: how the planners score where a turn lies ahead and the ego status does not announce it.

Each scene of a split is put in one phase by the human's own 4-s future and the ego status at t = 0 (the log's
``ego_dynamic_state``): ``turn ahead`` (the human's heading changes by ``--turn-deg`` or more within 4 s, the ego's
lateral acceleration |a_y| is below ``--ay``: nothing an agent is given besides its sensors says a turn comes, and the
driving command turns only when the route 20 m ahead is 2 m off the heading), ``turning`` (the same heading change,
|a_y| at or above ``--ay``: the ego is already in the bend) and ``no turn``. Per phase and road type (road tiles:
curve / straight / car park; junctions together), the scenes and each agent's mean PDMS and DAC from ``prodrive
eval``'s per-scene rows (``<agent>.jsonl``, gzipped or not). docs/benchmarks.md, "Where a turn lies ahead".

Usage: python benchmarks/turn_phases.py --world W [--split synthetic_navtest] [--turn-deg 15] [--ay 0.3]
       [--agent NAME=ROWS ...] [--json FILE]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from prodrive.cli.main import INPUT_ERRORS, _one_line
from prodrive.data.atomic import atomic_write_text
from prodrive.data.pickle_io import load_pickle
from prodrive.evaluation.compare import log_families

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ttc_margin import diagnostic_parser, human_rows, read_agents, require_world  # noqa: E402

PHASES = ("turn ahead", "turning", "no turn")
TURN_DEG = 15.0  # [deg] heading change within 4 s that makes a turn (the defaults of --turn-deg and --ay)
TURN_AY = 0.3  # [m/s^2] |a_y| at t = 0 from which the ego is turning


def phase(heading_4s: float, a_y: float, turn_rad: float, ay_min: float) -> str:
    """The phase of a scene from the human's heading at 4 s [rad, ego frame] and the ego's a_y at t = 0 [m/s^2]."""
    if abs(heading_4s) < turn_rad:
        return "no turn"
    return "turning" if abs(a_y) >= ay_min else "turn ahead"


def scene_phases(world: Path, split: str, turn_rad: float, ay_min: float) -> tuple[dict[str, tuple[str, str]], dict]:
    """token -> (road type, phase) for every scene of ``split``, and the human's rows of it."""
    human = human_rows(world, split)
    families = log_families(world)
    a_y: dict[str, float] = {}
    for log in sorted({r["log_name"] for r in human.values()}):
        path = next((world / "navsim_logs").glob(f"*/{log}.pkl"), None)
        if path is None:
            raise FileNotFoundError(f"{world}/navsim_logs: no log {log}")
        for frame in load_pickle(path):
            a_y[frame["token"]] = float(frame["ego_dynamic_state"][3])  # [m/s^2] lateral; ego frame
    out = {}
    for tok, r in human.items():
        fam = families.get(r["log_name"], "unknown")
        road = "junction" if fam.endswith("junction") else fam
        out[tok] = (road, phase(float(r["trajectory"][-1][2]), a_y[tok], turn_rad, ay_min))
    return out, human


def table(phases: dict[str, tuple[str, str]], agents: dict[str, dict[str, dict]]) -> list[dict]:
    """One row per (road type, phase) and per phase over all roads: scenes, and per agent mean PDMS and DAC [0-100]."""
    groups: dict[tuple[str, str], list[str]] = {}
    for tok, (road, ph) in phases.items():
        groups.setdefault((road, ph), []).append(tok)
        groups.setdefault(("all", ph), []).append(tok)
    rows = []
    for (road, ph), toks in sorted(
        groups.items(), key=lambda kv: (kv[0][0] == "all", kv[0][0], PHASES.index(kv[0][1]))
    ):
        row = {"road": road, "phase": ph, "scenes": len(toks)}
        for name, agent_rows in agents.items():
            missing = [t for t in toks if t not in agent_rows]
            if missing:
                raise ValueError(f"agent {name}: no row for {len(missing)} scenes of the split (e.g. {missing[0]})")
            row[name] = {
                "pdms": 100 * float(np.mean([agent_rows[t]["score"] for t in toks])),
                "dac": 100 * float(np.mean([agent_rows[t]["drivable_area_compliance"] for t in toks])),
            }
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = diagnostic_parser(__doc__)
    ap.add_argument(
        "--turn-deg", type=float, default=TURN_DEG, help="heading change within 4 s that makes a turn [deg]"
    )
    ap.add_argument("--ay", type=float, default=TURN_AY, help="|a_y| at t = 0 from which the ego is turning [m/s^2]")
    args = ap.parse_args(argv)
    try:
        require_world(args.world)
        agents = read_agents(args.agent)
        phases, human = scene_phases(args.world, args.split, np.radians(args.turn_deg), args.ay)
        rows = table(phases, {"human": human, **agents})
    except INPUT_ERRORS as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2
    names = ["human", *agents]
    print(f"{args.split} of {args.world}: turn = the human's heading change >= {args.turn_deg:g} deg in 4 s,")
    print(f"ahead = |a_y| < {args.ay:g} m/s^2 at t = 0")
    print("| road | phase | scenes | " + " | ".join(f"{n} PDMS / DAC" for n in names) + " |")
    print("|---|---|---|" + "---|" * len(names))
    for r in rows:
        cells = " | ".join(f"{r[n]['pdms']:.1f} / {r[n]['dac']:.1f}" for n in names)
        print(f"| {r['road']} | {r['phase']} | {r['scenes']} | {cells} |")
    if args.json:
        record = {"world": str(args.world), "split": args.split, "turn_deg": args.turn_deg, "ay": args.ay, "rows": rows}
        atomic_write_text(args.json, json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
