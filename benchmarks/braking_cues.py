"""Diagnostic: when the ego already brakes at t = 0, does anything its sensors show at t = 0 explain it?

The logged expert knows the scripted actors' futures (docs/world.md, "How the expert drives"): it may brake for a
leader that will brake, or a car that will cut in, before either does. Then the deceleration is in the ego status
(which a blind agent reads) but not yet in any picture (which a perception-based planner must read). Per scene of a
split, the ego is *braking* when its longitudinal acceleration at t = 0 is below -``--brake`` m/s^2, and the first
cue present at t = 0 names the scene's class (ego frame, objects of the metric cache's observation at t = 0):

* red light: a red-light stop line ahead (0 < x < ``--ahead`` m, |y| < ``--lane`` m);
* walker: a pedestrian or cyclist ahead (0 < x < ``--walker-ahead`` m, |y| < ``--walker-side`` m);
* slower leader: a lane vehicle ahead (as in collision_partners.py) at least ``--slower`` m/s slower than the ego,
  or closer than the expert's following distance (1.5 s of the ego's speed + 2 m);
* static object in the lane: a static object ahead within |y| < ``--lane`` m;
* bend or turn ahead: the route's centre line turns by ``--bend`` degrees or more within ``--bend-ahead`` m of the
  ego (the expert slows for curves and junction turns; the road's shape is in every sensor);
* no cue at t = 0: none of these; split by whether a lane leader slows later (collision_partners.py's flag) or a
  vehicle from another lane comes within ``--lane`` m of the ego's line within 4 s (a cut-in to come).

Per agent, the mean PDMS of each class and of the non-braking scenes. Rows are ``prodrive eval``'s per-scene
``<agent>.jsonl`` (gzipped or not) on the same split. docs/benchmarks.md, "What the ego's braking tells".

Usage: python benchmarks/braking_cues.py --world W [--split synthetic_navtest] [--brake 0.3] [--agent NAME=ROWS ...]
       [--json FILE]
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from prodrive.cli.main import INPUT_ERRORS, _one_line
from prodrive.data.atomic import atomic_write_text
from prodrive.scoring.cache_io import load_manifest, read_verified
from prodrive.scoring.config import StateIndex
from prodrive.scoring.scene import RED_LIGHT_TOKEN

sys.path.insert(0, str(Path(__file__).resolve().parent))
from collision_partners import HORIZON, MOVING, is_leader, leader_slows, to_ego, track_states  # noqa: E402
from ttc_margin import SOURCE_SPLIT, diagnostic_parser, human_rows, read_agents, require_world  # noqa: E402

CLASSES = (
    "not braking",
    "red light",
    "walker",
    "slower leader",
    "static object in the lane",
    "bend or turn ahead",
    "no cue: a leader slows later",
    "no cue: a cut-in comes",
    "no cue: other",
)
HEADWAY_S = 1.5  # the expert's time headway [s] (docs/world.md)
JAM_M = 2.0  # the expert's jam distance [m]
VEHICLE_HALF_LENGTH = 2.5  # centre-to-bumper of a car [m], to turn centre distances into gaps


def cue(block: dict, tracks: dict[str, dict], args) -> str:
    """The class of one scene (module docstring)."""
    ego = tuple(float(v) for v in block["ego_state_array"][:3])
    speed = float(block["ego_state_array"][StateIndex.VELOCITY_X])
    if float(block["ego_state_array"][StateIndex.ACCELERATION_X]) >= -args.brake:
        return "not braking"
    found = set()
    for token, tr in tracks.items():
        state = tr["frames"].get(0)
        if state is None:
            continue
        x, y = to_ego(ego, state[0], state[1])
        if RED_LIGHT_TOKEN in token:
            if 0.0 < x < args.ahead and abs(y) < args.lane:
                found.add("red light")
        elif tr["type"] in ("pedestrian", "bicycle"):
            if 0.0 < x < args.walker_ahead and abs(y) < args.walker_side:
                found.add("walker")
        elif tr["type"] == "vehicle":
            if is_leader(ego, state, args.ahead, args.lane):
                gap = x - 2 * VEHICLE_HALF_LENGTH
                lead_speed = math.hypot(state[3], state[4])
                if lead_speed < speed - args.slower or gap < HEADWAY_S * speed + JAM_M:
                    found.add("slower leader")
        elif 0.0 < x < args.ahead and abs(y) < args.lane:
            found.add("static object in the lane")
    if bend_ahead(np.asarray(block["centerline"], dtype=np.float64), ego, args.bend_ahead) >= math.radians(args.bend):
        found.add("bend or turn ahead")
    for name in CLASSES[1:6]:
        if name in found:
            return name
    if leader_slows(block, tracks, args.ahead, args.lane, args.lag):
        return "no cue: a leader slows later"
    if cut_in_comes(ego, tracks, args.ahead, args.lane):
        return "no cue: a cut-in comes"
    return "no cue: other"


def bend_ahead(centerline: np.ndarray, ego: tuple[float, float, float], distance: float) -> float:
    """The largest heading change [rad] of the (N, >= 2) route centre line (global x, y [m]) from the point nearest
    the ego to ``distance`` m of arc length past it."""
    xy = centerline[:, :2]
    seg = np.diff(xy, axis=0)  # (N - 1, 2)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])  # (N,) arc length [m]
    i = int(np.argmin(np.linalg.norm(xy - np.array(ego[:2]), axis=1)))
    j = min(i, len(heading) - 1)
    ahead = (s[:-1] >= s[i]) & (s[:-1] <= s[i] + distance)
    return float(np.max(np.abs(heading[ahead] - heading[j]))) if ahead.any() else 0.0


def cut_in_comes(ego: tuple[float, float, float], tracks: dict[str, dict], ahead: float, lane: float) -> bool:
    """A moving vehicle off the ego's lane at t = 0 (|y| >= ``lane``) is within ``lane`` of the ego's line of t = 0,
    ahead of the ego, at some step of the 4 s."""
    for tr in tracks.values():
        f = tr["frames"]
        if tr["type"] != "vehicle" or 0 not in f or math.hypot(f[0][3], f[0][4]) < MOVING:
            continue
        x0, y0 = to_ego(ego, f[0][0], f[0][1])
        if abs(y0) < lane or not -5.0 < x0 < ahead:
            continue
        for step in range(1, HORIZON + 1):
            if step in f:
                x, y = to_ego(ego, f[step][0], f[step][1])
                if 0.0 < x < ahead + 20.0 and abs(y) < lane:
                    return True
    return False


def classify(world: Path, split: str, args) -> tuple[dict[str, str], dict[str, dict]]:
    """(token -> class, the human's rows) of every scene of ``split``."""
    source = SOURCE_SPLIT.get(split, split)
    human = human_rows(world, split)
    cache = world / "metric_cache" / source
    manifest = load_manifest(cache)
    classes = {}
    for tok, hr in tqdm(sorted(human.items()), desc="braking cues", unit="scene"):
        block = read_verified(cache, manifest, hr["log_name"], tok, True)
        classes[tok] = cue(block, track_states(block), args)
    return classes, human


def summary(classes: dict[str, str], rows: dict[str, dict[str, dict]]) -> dict:
    """Scenes per class, and per agent its mean PDMS per class (None where a class is empty)."""
    members = {c: [t for t, k in classes.items() if k == c] for c in CLASSES}
    out = {"scenes": len(classes), "per_class": {c: len(v) for c, v in members.items()}, "agents": {}}
    for name, agent_rows in rows.items():
        missing = set(classes) - set(agent_rows)
        if missing:
            raise ValueError(f"agent {name}: no row for {len(missing)} scenes (e.g. {sorted(missing)[0]})")
        out["agents"][name] = {
            c: (100 * float(np.mean([agent_rows[t]["score"] for t in v])) if v else None) for c, v in members.items()
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = diagnostic_parser(__doc__)
    ap.add_argument("--brake", type=float, default=0.3, help="the ego brakes below -BRAKE m/s^2 at t = 0")
    ap.add_argument("--ahead", type=float, default=40.0, help="how far ahead a leader or stop line counts [m]")
    ap.add_argument("--lane", type=float, default=1.8, help="|y| of the ego's lane [m]")
    ap.add_argument("--walker-ahead", type=float, default=30.0, help="how far ahead a walker counts [m]")
    ap.add_argument("--walker-side", type=float, default=5.0, help="|y| within which a walker counts [m]")
    ap.add_argument("--bend", type=float, default=15.0, help="a bend or turn: heading change of the route [deg]")
    ap.add_argument("--bend-ahead", type=float, default=40.0, help="how far along the route a bend counts [m]")
    ap.add_argument("--slower", type=float, default=1.0, help="a leader this much slower than the ego [m/s]")
    ap.add_argument("--lag", type=float, default=2.0, help="a leader slows later: lag at 4 s [m] (collision_partners)")
    args = ap.parse_args(argv)
    try:
        require_world(args.world)
        agents = read_agents(args.agent)
        classes, human = classify(args.world, args.split, args)
        report = summary(classes, {"human": human, **agents})
    except INPUT_ERRORS as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2
    n = report["scenes"]
    braking = n - report["per_class"]["not braking"]
    print(f"{args.split} of {args.world}: {n} scenes; the ego brakes (a_x < -{args.brake:g} m/s^2) at t = 0 in")
    print(f"{braking} ({100 * braking / max(n, 1):.1f} %); the first cue at t = 0 that explains it:")
    shown = [c for c in CLASSES if report["per_class"][c]]
    print("| agent | " + " | ".join(f"{c} ({report['per_class'][c]})" for c in shown) + " |")
    print("|---|" + "---|" * len(shown))
    for name, per in report["agents"].items():
        print(f"| {name} | " + " | ".join(f"{per[c]:.1f}" for c in shown) + " |")
    if args.json:
        record = {
            "world": str(args.world),
            "split": args.split,
            "settings": {k: v for k, v in vars(args).items() if k not in ("world", "split", "agent", "json")},
        }
        atomic_write_text(args.json, json.dumps({**record, **report}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
