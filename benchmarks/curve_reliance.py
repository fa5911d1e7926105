"""Diagnostic: where a planner takes a curve from, its sensors or the ego's lateral acceleration.

In a steady curve the ego's lateral acceleration at t = 0 (a_y = v^2 kappa, part of every navsim agent's ego status)
predicts most of the 4-s lateral offset, so a planner that sees nothing can follow a curve it is already in. For the
scenes of one family (default: curves) of a curated split, each agent plans twice: with the true ego status and with
a_y set to 0 (everything else equal). Reported per agent: the mean |y| of its 4-s pose, the slope of that y on the
human's (1 = as far round the curve as the expert), the mean |y - human|, and the part of |y| that goes when a_y is
hidden. What is left with a_y = 0 is what the agent takes from its sensors (and the rest of its status).
docs/benchmarks.md, "Twice the budget, and where the planners take a curve from".

Usage: python benchmarks/curve_reliance.py --world W --agent NAME=AGENT:CHECKPOINT ... [--split synthetic_navtest]
       [--scene-filter YAML] [--family curve] [--limit N] [--json FILE]
(AGENT: an agent of ``prodrive eval --agent``, e.g. transfuser, ltf, ego_status_mlp; CHECKPOINT may be empty for
agents without weights, e.g. ``cv=constant_velocity:``.)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive.agents import build_agent
from prodrive.cli.main import INPUT_ERRORS, _one_line
from prodrive.data.atomic import atomic_write_text
from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.datatypes import AgentInput, SensorConfig
from prodrive.evaluation.compare import log_families


def without_lateral_acceleration(agent_input: AgentInput) -> AgentInput:
    """The same input with the current frame's lateral acceleration (ego frame) set to 0."""
    st = agent_input.ego_statuses[-1]
    acc = np.array(st.ego_acceleration)  # a copy, dtype kept (float32 in an AgentInput)
    acc[1] = 0.0
    return dataclasses.replace(
        agent_input, ego_statuses=[*agent_input.ego_statuses[:-1], dataclasses.replace(st, ego_acceleration=acc)]
    )


def merged_sensors(configs: list[SensorConfig]) -> SensorConfig:
    """One loader for several agents: each sensor at every frame any of them reads."""

    def union(values):
        if any(v is True for v in values):
            return True
        frames = sorted({i for v in values if isinstance(v, tuple) for i in v})
        return tuple(frames) if frames else False

    names = [f.name for f in dataclasses.fields(SensorConfig)]
    return SensorConfig(**{n: union([getattr(c, n) for c in configs]) for n in names})


@dataclasses.dataclass(frozen=True)
class Reliance:
    """One agent on the family's scenes: lateral offsets of the 4-s pose [m] (ego frame, left positive)."""

    scenes: int
    abs_y: float  # mean |y|
    slope_on_human: float  # least-squares slope of y on the human's y through 0
    abs_error: float  # mean |y - human y|
    abs_y_without_ay: float  # mean |y| with a_y = 0
    share_from_ay: float  # sum |y - y(a_y = 0)| / sum |y|


def reliance(y: np.ndarray, y0: np.ndarray, human: np.ndarray) -> Reliance:
    """From (N,) 4-s lateral offsets with the true status (``y``), with a_y = 0 (``y0``) and the human's."""
    return Reliance(
        scenes=len(y),
        abs_y=float(np.abs(y).mean()),
        slope_on_human=float(y @ human / (human @ human)),
        abs_error=float(np.abs(y - human).mean()),
        abs_y_without_ay=float(np.abs(y0).mean()),
        share_from_ay=float(np.abs(y - y0).sum() / max(np.abs(y).sum(), 1e-9)),
    )


def curve_reliance(
    world: Path, split: str, family: str, agents: dict, limit: int = 0, scene_filter: Path | None = None
) -> dict:
    """The scenes of ``family`` in ``split`` (a split name of ``prodrive eval --split``; its scene filter, or
    ``scene_filter`` in its place, e.g. the study's ``synthetic_navval`` with ``split=synthetic_train``)."""
    paths, yaml = data_paths(world, split)
    yaml = scene_filter or yaml
    if yaml is None or not Path(yaml).is_file():
        raise FileNotFoundError(f"{yaml or world / 'scene_filters' / (split + '.yaml')}: no such scene filter")
    families = log_families(world)
    built = {}
    for name, (agent, ckpt) in agents.items():
        built[name] = build_agent(agent, ckpt or None)
        built[name].initialize()
    sensors = merged_sensors([a.get_sensor_config() for a in built.values()])
    loader = SceneLoader(
        paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml), sensors, maps_root=paths.maps_root
    )
    tokens = [t for t in loader.tokens if families.get(loader.get_scene_metadata(t).log_name) == family]
    tokens = tokens[:limit] if limit else tokens
    if not tokens:
        raise ValueError(f"{yaml}: no scenes of family {family!r}")
    human, ay = [], []
    ys = {n: ([], []) for n in built}
    for t in tqdm(tokens, desc=f"{family} scenes", unit="scene"):
        scene = loader.get_scene_from_token(t)
        ai = scene.get_agent_input()
        ai0 = without_lateral_acceleration(ai)
        human.append(scene.get_future_trajectory(8).poses[-1][1])  # (8, 3) poses at 0.5 .. 4 s; ego frame
        ay.append(float(ai.ego_statuses[-1].ego_acceleration[1]))
        for n, a in built.items():
            ys[n][0].append(a.compute_trajectory(ai, scene).poses[-1][1])
            ys[n][1].append(a.compute_trajectory(ai0, scene).poses[-1][1])
    h = np.asarray(human)
    return {
        "world": str(world),
        "split": split,
        "family": family,
        "scenes": len(tokens),
        "mean_abs_ay": float(np.abs(ay).mean()),
        "human_abs_y": float(np.abs(h).mean()),
        "corr_ay_human_y": float(np.corrcoef(ay, h)[0, 1]),
        "agents": {n: dataclasses.asdict(reliance(np.asarray(y), np.asarray(y0), h)) for n, (y, y0) in ys.items()},
    }


def _agent_arg(text: str) -> tuple[str, tuple[str, str]]:
    name, sep, rest = text.partition("=")
    agent, sep2, ckpt = rest.partition(":")
    if not (sep and sep2 and name and agent):
        raise argparse.ArgumentTypeError(f"--agent {text!r}: expected NAME=AGENT:CHECKPOINT")
    return name, (agent, ckpt)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", required=True, type=Path)
    ap.add_argument("--agent", action="append", type=_agent_arg, required=True, help="NAME=AGENT:CHECKPOINT")
    ap.add_argument("--split", default="synthetic_navtest")
    ap.add_argument("--scene-filter", type=Path, default=None, help="a scene-filter YAML in place of the split's own")
    ap.add_argument("--family", default="curve")
    ap.add_argument("--limit", type=int, default=0, help="the first N scenes of the family (0 = all)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    try:
        res = curve_reliance(args.world, args.split, args.family, dict(args.agent), args.limit, args.scene_filter)
    except INPUT_ERRORS as e:  # a missing or altered world or checkpoint: one line, exit status 2
        print(f"curve_reliance: {_one_line(e)}", file=sys.stderr)
        raise SystemExit(2) from None
    if args.json:
        atomic_write_text(Path(args.json), json.dumps(res, indent=1))
    print(
        f"{res['world']} {res['split']}, {res['scenes']} {res['family']} scenes: mean |a_y| {res['mean_abs_ay']:.2f}"
        f" m/s^2, human |y(4 s)| {res['human_abs_y']:.2f} m, corr(a_y, human y) {res['corr_ay_human_y']:.2f}"
    )
    cols = ("|y(4 s)| [m]", "slope on human", "|y - human| [m]", "|y| with a_y = 0", "share of |y| from a_y")
    cols = [c.replace("|", "\\|") for c in cols]  # markdown cells
    print("| agent | " + " | ".join(cols) + " |")
    print("|---|---|---|---|---|---|")
    for n, r in res["agents"].items():
        print(
            f"| {n} | {r['abs_y']:.2f} | {r['slope_on_human']:.2f} | {r['abs_error']:.2f} | "
            f"{r['abs_y_without_ay']:.2f} | {r['share_from_ay']:.2f} |"
        )


if __name__ == "__main__":
    main()
