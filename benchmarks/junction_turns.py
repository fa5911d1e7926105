"""Does the scorer fault the logged human in junction logs? The judge on freshly simulated junction logs.

For each seed and junction family, one 60-frame log (tile seed [seed, 1], traffic seed [seed, 2]; crossing traffic on
even seeds, walkers on the crosswalks on odd ones; attempt 0, before the generator's retries) is simulated and every
scene of it scored with the logged human (navsim mode, ``evaluation.curation.judge_expert``). Per log: the ego's
movement, expert collisions, the scenes faulted on NC / DAC / TTC, the distance driven and how far it turned.
``--old-turns`` replays the expert of 0c5d6be in the same run (no turn speed caps, 7 m/s turning connectors):
docs/world.md, "Junction turns and the tracked replay".

Usage: python benchmarks/junction_turns.py [--seeds 0 12] [--old-turns] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import torch
from tqdm import tqdm

import prodrive.world.network as network
import prodrive.world.scenario as scenario
from prodrive.evaluation.curation import judge_expert
from prodrive.maps.api import MapAPI
from prodrive.world.calibration import build_camera_rig
from prodrive.world.checks import expert_collisions
from prodrive.world.frames import build_frames
from prodrive.world.tiles import build_tile

FAMILIES = ("t_junction", "cross_junction")


def judge_log(family: str, seed: int) -> dict:
    tile = build_tile(np.random.default_rng([seed, 1]), family, np.zeros(2), 10_000, 520.0, "EPSG:32611", "varied")
    api = MapAPI.from_layers("us-ma-boston", tile.layers)
    events = ["crossing_traffic"] if seed % 2 == 0 else ["ped_crosswalk"]
    world = scenario.build_log_world(np.random.default_rng([seed, 2]), tile, api, 60, events)
    frames = build_frames(
        np.random.default_rng([seed, 3]),
        world,
        "2021.05.03.00.47.06_veh-11_00000_00099",
        "us-ma-boston",
        1_620_000_000_000_000,
        build_camera_rig(64, 32),
        vehicle_name="veh-11",
    )
    verdict = judge_expert(frames, api)
    e = world.ego_states
    count = lambda f: sum(f in v for v in verdict.faults.values())  # noqa: E731
    return {
        "family": family,
        "seed": seed,
        "movement": tile.connector_turn[tile.ego_lane_ids[1]],
        "expert_collision_steps": len(expert_collisions(world)),
        "scenes": len(verdict.human_pdms),
        "nc": count("no_at_fault_collisions"),
        "dac": count("drivable_area_compliance"),
        "ttc": count("time_to_collision_within_bound"),
        "travelled_m": round(float(np.linalg.norm(np.diff(e[:, :2], axis=0), axis=1).sum())),
        "turned_deg": round(float(np.degrees(abs(np.unwrap(e[:, 2])[-1] - e[0, 2])))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=(0, 12), metavar=("FIRST", "END"))
    ap.add_argument("--old-turns", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.old_turns:  # the expert and the map before the turn speed caps
        scenario.turn_speed_caps = lambda *a, **k: []
        network.TURN_SPEED_LIMIT = 7.0
    t0 = time.perf_counter()
    jobs = [(f, s) for f in FAMILIES for s in range(*args.seeds)]
    rows = [judge_log(f, s) for f, s in tqdm(jobs, desc="junction logs")]
    print("family          seed movement  coll  scenes  NC DAC TTC  driven [m] turned [deg]")
    for r in rows:
        print(
            f"{r['family']:15s} {r['seed']:4d} {r['movement']:8s} {r['expert_collision_steps']:5d} {r['scenes']:7d}"
            f" {r['nc']:3d} {r['dac']:3d} {r['ttc']:3d} {r['travelled_m']:11d} {r['turned_deg']:12d}"
        )
    turning = [r for r in rows if r["movement"] != "straight" and r["expert_collision_steps"] == 0]
    summary = {
        "logs": len(rows),
        "turning_logs_without_collision": len(turning),
        "turning_logs_with_dac_faults": sum(r["dac"] > 0 for r in turning),
        "dac_faulted_scenes_of_turning_logs": sum(r["dac"] for r in turning),
        "logs_with_any_fault": sum(r["nc"] + r["dac"] + r["ttc"] > 0 for r in rows),
        "old_turns": args.old_turns,
        "seconds": round(time.perf_counter() - t0),
    }
    print(json.dumps(summary))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": platform.processor() or platform.machine(), "summary": summary, "rows": rows}, f)


if __name__ == "__main__":
    main()
