"""Diagnostic: what a planner collides with, and how it scores where the leader does not keep its speed.

Part 1, per scene of a split: does a lane leader slow down? A leader is a vehicle seen at t = 0 ahead of the ego
(0 < x < ``--ahead`` m, |y| < ``--lane`` m, heading within 30 deg of the ego's; ego frame) and moving (>= 0.5 m/s);
it *slows* when at 4 s it is ``--lag`` m or more behind where its speed at t = 0 would have taken it (the
constant-velocity forecast that PDM-Closed plans against and that a planner reading one frame sees). Per agent, the
mean PDMS of the scenes with and without such a leader; per group, the share where the ego already brakes at t = 0.

Part 2, per agent: every scene it fails on NC (at-fault collision) or, with NC passed, on TTC is re-scored with the
exact scorer, which names the object and the 0.1-s step of the first event; the object is put in one class by its
type and its pose at t = 0 relative to the ego: stopped / slowing / steady leader, a vehicle standing off the ego's
lane (parked, queued in another lane: "stopped off the lane"), and of the moving ones: cut-in (another lane at t = 0,
within ``--lane`` of the ego's line of t = 0 at the event), adjacent, crossing or turning (heading 30-135 deg off),
oncoming, behind; then appears later, walker, cyclist, static object, red light. Rows are ``prodrive eval``'s
per-scene ``<agent>.jsonl`` (gzipped or not) on the same split. docs/benchmarks.md, "What PDM-Closed collides with".

Usage: python benchmarks/collision_partners.py --world W [--split synthetic_navtest] [--ahead 40] [--lane 1.8]
       [--lag 2] [--agent NAME=ROWS ...] [--json FILE]
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive.cli.main import INPUT_ERRORS, _one_line
from prodrive.data.atomic import atomic_write_text
from prodrive.evaluation.cache import cache_file
from prodrive.evaluation.compare import log_families
from prodrive.scoring import SceneBatch, score_proposals
from prodrive.scoring.cache_io import load_manifest, read_verified
from prodrive.scoring.config import StateIndex
from prodrive.scoring.interchange import scene_from_interchange

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ttc_margin import SOURCE_SPLIT, diagnostic_parser, human_rows, read_agents, require_world  # noqa: E402

CLASSES = (
    "stopped leader",
    "slowing leader",
    "steady leader",
    "cut-in",
    "adjacent",
    "stopped off the lane",
    "crossing or turning",
    "oncoming",
    "behind",
    "appears later",
    "walker",
    "cyclist",
    "static object",
    "red light",
)
STEP_S = 0.1  # the observation's and the scorer's step [s]
HORIZON = 40  # 4 s in steps
MOVING = 0.5  # [m/s]
EGO_BRAKING = 0.3  # [m/s^2] the ego's deceleration at t = 0 from which its status shows it braking


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def track_states(block: dict) -> dict[str, dict]:
    """token -> {type, frames: {step: (x, y, heading, vx, vy)}} of the metric cache's 10-Hz observation (global)."""
    tracks: dict[str, dict] = {}
    for step, frame in enumerate(block["observation_10hz"]):
        for obj in frame:
            tr = tracks.setdefault(obj["token"], {"type": obj["type"], "frames": {}})
            cx, cy = np.mean(np.asarray(obj["polygon"], dtype=np.float64), axis=0)
            vx, vy = obj.get("unique_velocity") or (0.0, 0.0)
            tr["frames"][step] = (float(cx), float(cy), float(obj["unique_heading"]), float(vx), float(vy))
    return tracks


def to_ego(ego: tuple[float, float, float], x: float, y: float) -> tuple[float, float]:
    """A global point in the frame of the ego pose (x, y, heading) [m]."""
    dx, dy = x - ego[0], y - ego[1]
    c, s = math.cos(ego[2]), math.sin(ego[2])
    return dx * c + dy * s, -dx * s + dy * c


def forecast_lag(frames: dict[int, tuple], step: int) -> float:
    """How far [m] the object is behind its constant-velocity forecast from t = 0 at ``step`` (along its velocity)."""
    x0, y0, _, vx, vy = frames[0]
    speed = math.hypot(vx, vy)
    if speed < 1e-6 or step not in frames:
        return 0.0
    xt, yt = frames[step][:2]
    ex, ey = x0 + vx * step * STEP_S - xt, y0 + vy * step * STEP_S - yt
    return (ex * vx + ey * vy) / speed


def is_leader(ego: tuple[float, float, float], state: tuple, ahead: float, lane: float) -> bool:
    """A moving or stopped vehicle in the ego's lane ahead at t = 0, heading within 30 deg of the ego's."""
    x, y = to_ego(ego, state[0], state[1])
    return 0.0 < x < ahead and abs(y) < lane and abs(_wrap(state[2] - ego[2])) < math.radians(30.0)


def leader_slows(block: dict, tracks: dict[str, dict], ahead: float, lane: float, lag: float) -> bool:
    """Part 1's flag: a moving lane leader at t = 0 lags its constant-velocity forecast by ``lag`` m or more at 4 s."""
    ego = tuple(block["ego_state_array"][:3])
    for tr in tracks.values():
        f = tr["frames"]
        if tr["type"] != "vehicle" or 0 not in f or not is_leader(ego, f[0], ahead, lane):
            continue
        if math.hypot(f[0][3], f[0][4]) >= MOVING and forecast_lag(f, max(k for k in f if k <= HORIZON)) >= lag:
            return True
    return False


def partner_class(block: dict, track: dict, step: int, ahead: float, lane: float, lag: float, red_light: bool) -> str:
    """The class of the object a planner's first fault involves (``step``: the scorer's first event step)."""
    if red_light:
        return "red light"
    kind = track["type"]
    if kind == "pedestrian":
        return "walker"
    if kind == "bicycle":
        return "cyclist"
    if kind != "vehicle":
        return "static object"
    f = track["frames"]
    if 0 not in f:
        return "appears later"
    ego = tuple(block["ego_state_array"][:3])
    moving = math.hypot(f[0][3], f[0][4]) >= MOVING
    if is_leader(ego, f[0], ahead, lane):
        if not moving:
            return "stopped leader"
        at = min(max(step, 1), max(f))
        return "slowing leader" if forecast_lag(f, at) >= lag * at / HORIZON else "steady leader"
    if not moving:
        return "stopped off the lane"
    dh = abs(_wrap(f[0][2] - ego[2]))
    if dh > math.radians(135.0):
        return "oncoming"
    if dh > math.radians(30.0):
        return "crossing or turning"
    x = to_ego(ego, f[0][0], f[0][1])[0]
    if x < -2.0:
        return "behind"
    at = f.get(step)
    if at is not None and abs(to_ego(ego, at[0], at[1])[1]) < lane:
        return "cut-in"
    return "adjacent"


def diagnose(
    world: Path, split: str, agents: dict[str, dict[str, dict]], ahead: float, lane: float, lag: float
) -> tuple[dict[str, bool], dict[str, dict[str, list[str]]], dict[str, dict]]:
    """(token -> leader slows, agent -> token -> [fault, class] of its failed scenes, the human's rows)."""
    source = SOURCE_SPLIT.get(split, split)
    human = human_rows(world, split)
    names = ["human", *agents]
    rows = {"human": human, **agents}
    for name in agents:
        missing = set(human) - set(rows[name])
        if missing:
            raise ValueError(f"agent {name}: no row for {len(missing)} scenes of {split} (e.g. {sorted(missing)[0]})")
    cache = world / "metric_cache" / source
    manifest = load_manifest(cache)
    slows: dict[str, bool] = {}
    braking: dict[str, bool] = {}  # the ego decelerates harder than EGO_BRAKING at t = 0 (what its status shows)
    faults: dict[str, dict[str, list[str]]] = {n: {} for n in names}
    for tok, hr in tqdm(sorted(human.items()), desc="collision partners", unit="scene"):
        block = read_verified(cache, manifest, hr["log_name"], tok, True)
        tracks = track_states(block)
        slows[tok] = leader_slows(block, tracks, ahead, lane, lag)
        braking[tok] = float(block["ego_state_array"][StateIndex.ACCELERATION_X]) < -EGO_BRAKING
        failed = [
            n
            for n in names
            if rows[n][tok]["no_at_fault_collisions"] < 1.0 or rows[n][tok]["time_to_collision_within_bound"] < 1.0
        ]
        if not failed:
            continue
        scene = scene_from_interchange(block, str(cache_file(cache, hr["log_name"], tok)))
        props = torch.tensor(np.stack([np.asarray(rows[n][tok]["trajectory"], dtype=np.float64) for n in failed]))
        res = score_proposals(props[None], SceneBatch.collate([scene]))
        for k, n in enumerate(failed):
            nc = float(res.no_at_fault_collisions[0, k]) < 1.0
            idx, step = (
                (res.collision_agent_idx, res.collision_time_idx) if nc else (res.ttc_agent_idx, res.ttc_time_idx)
            )
            obj, t = int(idx[0, k]), int(step[0, k])
            if obj < 0:  # the stored row and the re-score disagree: the rows are of another cache
                raise ValueError(f"agent {n}, scene {tok}: its row fails NC or TTC, the re-score finds no event")
            otok = scene.obs_tokens[obj]
            track = tracks.get(otok, {"type": "static", "frames": {}})
            cls = partner_class(block, track, t, ahead, lane, lag, bool(scene.obs_red_light[obj]))
            faults[n][tok] = ["NC" if nc else "TTC", cls]
    return slows, braking, faults, human


def summary(
    slows: dict[str, bool],
    faults: dict[str, dict],
    rows: dict[str, dict[str, dict]],
    braking: dict[str, bool],
    family_of: dict[str, str] | None = None,
) -> dict:
    """Per agent: PDMS with / without a slowing leader, and fault counts per class (NC, TTC with NC passed), overall
    and, given ``family_of`` (token -> family), per family; the share of the scenes of each group where the ego
    already brakes at t = 0."""
    with_leader = [t for t, s in slows.items() if s]
    without = [t for t, s in slows.items() if not s]
    share = lambda toks: float(np.mean([braking[t] for t in toks])) if toks else None  # noqa: E731
    out = {
        "scenes": len(slows),
        "slowing_leader_scenes": len(with_leader),
        "ego_braking_share": {"slowing_leader": share(with_leader), "other": share(without)},
        "agents": {},
    }
    for name, agent_rows in rows.items():
        mean = lambda toks: 100 * float(np.mean([agent_rows[t]["score"] for t in toks])) if toks else None  # noqa: E731
        counts = {c: {"NC": 0, "TTC": 0} for c in CLASSES}
        by_family: dict[str, dict[str, dict[str, int]]] = {}
        for tok, (fault, cls) in faults.get(name, {}).items():
            counts[cls][fault] += 1
            if family_of is not None:
                fam = by_family.setdefault(family_of.get(tok, "unknown"), {})
                fam.setdefault(cls, {"NC": 0, "TTC": 0})[fault] += 1
        out["agents"][name] = {
            "pdms": mean(list(slows)),
            "pdms_slowing_leader": mean(with_leader),
            "pdms_other": mean(without),
            "faults": {c: v for c, v in counts.items() if v["NC"] or v["TTC"]},
        }
        if family_of is not None:
            out["agents"][name]["faults_by_family"] = dict(sorted(by_family.items()))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = diagnostic_parser(__doc__)
    ap.add_argument("--ahead", type=float, default=40.0, help="how far ahead a leader may be at t = 0 [m]")
    ap.add_argument("--lane", type=float, default=1.8, help="|y| of a leader in the ego's lane at t = 0 [m]")
    ap.add_argument("--lag", type=float, default=2.0, help="lag behind the constant-velocity forecast at 4 s [m]")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        require_world(args.world)
        agents = read_agents(args.agent)
        slows, braking, faults, human = diagnose(args.world, args.split, agents, args.ahead, args.lane, args.lag)
        families = log_families(args.world)
        family_of = {tok: families.get(row["log_name"], "unknown") for tok, row in human.items()}
        report = summary(slows, faults, {"human": human, **agents}, braking, family_of)
        per_family: dict[str, list[int]] = {}  # family -> [scenes, with a slowing leader]
        for tok, flag in slows.items():
            c = per_family.setdefault(family_of[tok], [0, 0])
            c[0] += 1
            c[1] += flag
        report["slowing_leader_by_family"] = dict(sorted(per_family.items()))
    except INPUT_ERRORS as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2
    n, k = report["scenes"], report["slowing_leader_scenes"]
    print(f"{args.split} of {args.world}: {n} scenes, {k} ({100 * k / n:.1f} %) with a lane leader that slows")
    print(f"(>= {args.lag:g} m behind its constant-velocity forecast at 4 s); per family (with / scenes): ", end="")
    print(", ".join(f"{f} {c[1]}/{c[0]}" for f, c in report["slowing_leader_by_family"].items()))
    b = report["ego_braking_share"]
    print(f"the ego brakes (a_x < -{EGO_BRAKING:g} m/s^2) at t = 0 in {100 * (b['slowing_leader'] or 0):.0f} % of the")
    print(f"slowing-leader scenes and {100 * (b['other'] or 0):.0f} % of the others")
    print("| agent | PDMS | slowing leader | other | NC faults by partner | TTC faults (NC passed) by partner |")
    print("|---|---|---|---|---|---|")
    for name, a in report["agents"].items():
        nc = ", ".join(f"{c} {v['NC']}" for c, v in a["faults"].items() if v["NC"]) or "-"
        ttc = ", ".join(f"{c} {v['TTC']}" for c, v in a["faults"].items() if v["TTC"]) or "-"
        cells = " | ".join("-" if v is None else f"{v:.1f}" for v in (a["pdms_slowing_leader"], a["pdms_other"]))
        print(f"| {name} | {a['pdms']:.1f} | {cells} | {nc} | {ttc} |")
    if args.json:
        record = {"world": str(args.world), "split": args.split, "ahead": args.ahead, "lane": args.lane}
        atomic_write_text(args.json, json.dumps({**record, "lag": args.lag, **report}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
