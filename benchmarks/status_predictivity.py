"""Diagnostic: how well the ego status alone predicts where the human is 4 s later.

For every scene of a split: the 8 numbers EgoStatusMLP reads (velocity, acceleration, driving command; ego frame) and
the human's position at 4 s. A gradient-boosted regressor per coordinate (scikit-learn, 100 trees of depth 3) is fitted
on 4 of 5 groups of whole logs and predicts the fifth (so no scene is predicted from its own log's neighbours), once
with the whole status and once per ``model.status_inputs`` ablation (``models/status.py``); constant velocity's error
is the reference. The mean 4-s position error [m] is reported over all scenes and over the curated ones (the split's
curated filter). A world whose status predicts the 4-s future to within a few metres is one where a blind planner
does well; docs/benchmarks.md, "What the ego status carries". The curated scenes are also split by what the status
shows at the scene's present: "steady" (|a_x| and |a_y| below STEADY_ACCEL: nothing under way yet) and "under way"
(the ego already brakes, accelerates or turns), with each part's share and errors. ``--accel-noise BIAS,WHITE``
[m/s^2] fits the status as a real accelerometer would log it: a per-log bias on a_x (road grade, uncalibrated
gravity) and white noise on a_x and a_y per scene, both normal (seed 0). ``--pdms`` fits all 8 future poses the same
way (24 regressors; the 4-s position's two are the ones fitted without it) and scores each curated scene's fitted
trajectory with navsim's PDM score against the world's metric cache, beside the human's and constant velocity's
(which reproduce the curation's rows): a blind planner's PDMS on held-out logs, without training one. It is a coarse
proxy (a few hundred training scenes; on the 18-log probes of docs/world.md two worlds of the same maps and events,
one driver against per-log drivers, differ by 5 points), so only a large difference between worlds means something.

Usage: python benchmarks/status_predictivity.py --world W [W ...] [--split synthetic_train] [--curated YAML]
       [--inputs full,no_acceleration] [--folds 5] [--pdms] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from prodrive.cli.main import INPUT_ERRORS, _one_line
from prodrive.data.atomic import atomic_write_text
from prodrive.models.status import STATUS_INPUTS, hidden_entries

sys.path.insert(0, str(Path(__file__).resolve().parent))
from turn_phases import TURN_AY, TURN_DEG  # noqa: E402

CURATED = {"synthetic_train": "synthetic_navtrain", "synthetic_test": "synthetic_navtest"}
STEADY_ACCEL = 0.3  # [m/s^2] below this in both axes the ego is cruising at the scene's present
PDMS_FIELDS = ("no_at_fault_collisions", "drivable_area_compliance", "time_to_collision_within_bound", "ego_progress")
PDMS_FIELDS += ("score",)


def held_out_predictions(
    status: np.ndarray, target: np.ndarray, groups: np.ndarray, status_inputs: str, folds: int = 5
) -> np.ndarray:
    """(N, D) log-held-out prediction of ``target`` (N, D) from ``status`` (N, 8) ``[v, a, command]`` with the
    entries ``status_inputs`` hides left out: one regressor per column, fitted on the other folds' logs."""
    from sklearn.ensemble import GradientBoostingRegressor
    from sklearn.model_selection import GroupKFold

    cols = [i for i in range(status.shape[1]) if i not in hidden_entries("ego_mlp", status_inputs)]
    pred = np.zeros_like(target)
    for train, test in GroupKFold(min(folds, len(set(groups)))).split(status, target, groups):
        for k in range(target.shape[1]):
            model = GradientBoostingRegressor(n_estimators=100, max_depth=3, random_state=0)
            model.fit(status[train][:, cols], target[train, k])
            pred[test, k] = model.predict(status[test][:, cols])
    return pred


def four_second_errors(
    status: np.ndarray, target: np.ndarray, groups: np.ndarray, status_inputs: str, folds: int = 5
) -> np.ndarray:
    """(N,) error [m] of the log-held-out prediction of ``target`` (N, 2), the position at 4 s."""
    return np.linalg.norm(held_out_predictions(status, target, groups, status_inputs, folds) - target, axis=1)


def scored(world: Path, split: str, tokens: list[str], logs: np.ndarray, poses: np.ndarray) -> list[dict]:
    """navsim's PDM sub-scores (``prodrive.scoring``, navsim mode) of ``poses`` (N, 8, 3) [m, rad; ego frame], one
    trajectory per scene of ``split``, against the world's metric cache."""
    import torch

    from prodrive.evaluation.cache import cache_file
    from prodrive.scoring import SceneBatch, score_proposals
    from prodrive.scoring.cache_io import load_manifest, read_verified
    from prodrive.scoring.interchange import scene_from_interchange

    cache = world / "metric_cache" / split
    manifest = load_manifest(cache)
    out = []
    for start in range(0, len(tokens), 32):
        batch = range(start, min(start + 32, len(tokens)))
        blocks = [(read_verified(cache, manifest, str(logs[i]), tokens[i], True), i) for i in batch]
        found = [scene_from_interchange(b, str(cache_file(cache, str(logs[i]), tokens[i]))) for b, i in blocks]
        props = torch.tensor(poses[list(batch)], dtype=torch.float64)[:, None]  # (B, 1, 8, 3); ego frame
        res = score_proposals(props, SceneBatch.collate(found))
        out += [res.result(b, 0) for b in range(len(found))]
    return out


def scenes(world: Path, split: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """status (N, 8), the human's 8 future poses (N, 8, 3) [m, rad] (ego frame), log names (N,), tokens (N)."""
    from prodrive.agents.features import status_feature
    from prodrive.data.loader import SceneLoader
    from prodrive.data.paths import data_paths
    from prodrive.data.scene_filter import load_scene_filter
    from prodrive.datatypes.sensors import SensorConfig
    from prodrive.training.targets import trajectory_target

    paths, yaml_path = data_paths(world, split)
    loader = SceneLoader(
        paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path), SensorConfig.build_no_sensors()
    )
    status, target, logs, tokens = [], [], [], []
    for log, toks in loader.get_tokens_list_per_log().items():
        for tok in toks:
            scene = loader.get_scene_from_token(tok)
            status.append(status_feature(scene.get_agent_input(), "ego_mlp").numpy())
            target.append(trajectory_target(scene).numpy())  # (8, 3) x, y [m], heading [rad] at 0.5-4 s; ego frame
            logs.append(log)
            tokens.append(tok)
    return np.asarray(status, np.float64), np.asarray(target, np.float64), np.asarray(logs), tokens


def with_accel_noise(status: np.ndarray, logs: np.ndarray, bias: float, white: float) -> np.ndarray:
    """``status`` (N, 8) with a per-log normal bias of std ``bias`` on a_x and per-scene normal noise of std ``white``
    on a_x and a_y [m/s^2] (seed 0); unchanged when both are 0."""
    if bias == 0.0 and white == 0.0:
        return status
    rng = np.random.default_rng(0)
    names, index = np.unique(logs, return_inverse=True)
    out = status.copy()
    out[:, 2] += rng.normal(0.0, bias, len(names))[index] + rng.normal(0.0, white, len(out))
    out[:, 3] += rng.normal(0.0, white, len(out))
    return out


def world_row(
    world: Path,
    split: str,
    curated_yaml: Path | None,
    inputs: list[str],
    folds: int,
    accel_noise: tuple[float, float] = (0.0, 0.0),
    pdms: bool = False,
) -> dict:
    from prodrive.data.scene_filter import load_scene_filter

    status, future, logs, tokens = scenes(world, split)
    target = future[:, -1, :2]  # (N, 2) x, y [m] at 4 s; ego frame
    if len(set(logs)) < 2:
        raise ValueError(f"{world}: {split} has {len(set(logs))} log(s); the log-held-out fit needs 2 or more")
    curated_yaml = curated_yaml or world / "scene_filters" / f"{CURATED.get(split, split)}.yaml"
    wanted = set(load_scene_filter(curated_yaml).tokens or ())
    cur = np.array([t in wanted for t in tokens])
    if not cur.any():
        raise ValueError(f"{curated_yaml}: none of its tokens is a scene of {split} of {world}")
    speed = np.linalg.norm(status[:, :2], axis=1)  # [m/s]
    cv = np.linalg.norm(target - np.stack([4.0 * speed, np.zeros(len(status))], 1), axis=1)  # straight at v for 4 s
    steady = cur & (np.abs(status[:, 2:4]) < STEADY_ACCEL).all(1)  # curated scenes with nothing under way yet
    logged = with_accel_noise(status, logs, *accel_noise)  # what the fit reads (steady is the true state)
    row = {"world": str(world), "scenes": len(tokens), "curated": int(cur.sum()), "logs": len(set(logs))}
    row["curated_steady"] = int(steady.sum())

    def parts(err: np.ndarray) -> dict[str, float | None]:
        means = {
            "all": err,
            "curated": err[cur],
            "curated_steady": err[steady],
            "curated_under_way": err[cur & ~steady],
        }
        return {k: float(v.mean()) if len(v) else None for k, v in means.items()}

    row["constant_velocity"] = parts(cv)
    cur_idx = np.nonzero(cur)[0]

    if pdms:  # each curated scene's road type and turn phase (benchmarks/turn_phases.py)
        from turn_phases import scene_phases

        phases, _ = scene_phases(world, CURATED.get(split, split), np.radians(TURN_DEG), TURN_AY)
        keys = [" / ".join(phases.get(tokens[i], ("unknown", "unknown"))) for i in cur_idx]
        row["phase_scenes"] = {k: keys.count(k) for k in sorted(set(keys))}

    def pdms_of(poses: np.ndarray) -> dict[str, float]:  # mean sub-scores [0-100] over the curated scenes
        rows = scored(world, split, [tokens[i] for i in cur_idx], logs[cur_idx], poses[cur_idx])
        out = {k: 100 * float(np.mean([r[k] for r in rows])) for k in PDMS_FIELDS}
        for key in row["phase_scenes"]:  # "<road> / <phase>:<field>": the same means per road type and phase
            part = [r for r, k in zip(rows, keys) if k == key]
            out |= {
                f"{key}:{f}": 100 * float(np.mean([r[f] for r in part])) for f in ("drivable_area_compliance", "score")
            }
        return out

    if pdms:
        row["pdms"] = {"human": pdms_of(future)}
        times = np.arange(1, 9)[:, None] * 0.5  # (8, 1) [s]
        straight = np.zeros_like(future)  # (N, 8, 3) straight on at the present speed; ego frame
        straight[:, :, 0] = speed[:, None] * times[:, 0]
        row["pdms"]["constant_velocity"] = pdms_of(straight)
    for name in inputs:
        if not pdms:
            row[name] = parts(four_second_errors(logged, target, logs, name, folds))
            continue
        n = len(tokens)
        pred = held_out_predictions(logged, future.reshape(n, 24), logs, name, folds).reshape(n, 8, 3)
        row[name] = parts(np.linalg.norm(pred[:, -1, :2] - target, axis=1))  # the same fits as without --pdms
        row["pdms"][name] = pdms_of(pred)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", type=Path, nargs="+", required=True)
    ap.add_argument("--split", default="synthetic_train")
    ap.add_argument("--curated", type=Path, default=None, help="curated scene filter (default: the split's)")
    ap.add_argument("--inputs", default="full,no_acceleration", help=f"comma list of {list(STATUS_INPUTS)}")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument(
        "--accel-noise", default="0,0", metavar="BIAS,WHITE", help="accelerometer error [m/s^2]: per-log bias, white"
    )
    ap.add_argument(
        "--pdms",
        action="store_true",
        help="also fit all 8 future poses and score the fits' trajectories on the curated scenes (navsim PDMS)",
    )
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    inputs = [s for s in args.inputs.split(",") if s]
    try:
        bad = [s for s in inputs if s not in STATUS_INPUTS]
        if bad:
            raise ValueError(f"--inputs: unknown {bad}; choose from {list(STATUS_INPUTS)}")
        noise = tuple(float(x) for x in args.accel_noise.split(","))
        if len(noise) != 2 or min(noise) < 0:
            raise ValueError(f"--accel-noise: two stds >= 0 (BIAS,WHITE), got {args.accel_noise!r}")
        rows = [world_row(w, args.split, args.curated, inputs, args.folds, noise, args.pdms) for w in args.world]
    except INPUT_ERRORS as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2
    names = ["constant_velocity", *inputs]
    print(f"mean error [m] of the human's position at 4 s predicted from the ego status ({args.split}; all / curated)")
    print("| world | scenes (curated) | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    for r in rows:
        cells = " | ".join(f"{r[n]['all']:.2f} / {r[n]['curated']:.2f}" for n in names)
        print(f"| {r['world']} | {r['scenes']} ({r['curated']}) | {cells} |")
    print(
        f"\ncurated scenes by what the status shows at the present (steady: |a_x|, |a_y| < {STEADY_ACCEL} m/s^2; mean"
    )
    print("error [m] steady / under way)")
    print("| world | steady / under way | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    fmt = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
    for r in rows:
        cells = " | ".join(f"{fmt(r[n]['curated_steady'])} / {fmt(r[n]['curated_under_way'])}" for n in names)
        print(f"| {r['world']} | {r['curated_steady']} / {r['curated'] - r['curated_steady']} | {cells} |")
    if args.pdms:
        print("\nPDMS of the log-held-out fits' 4-s trajectories on the curated scenes: NC / DAC / TTC / EP / PDMS")
        print("| world | " + " | ".join(["human", *names]) + " |")
        print("|---|" + "---|" * (len(names) + 1))
        for r in rows:
            cells = " | ".join(" / ".join(f"{r['pdms'][n][k]:.1f}" for k in PDMS_FIELDS) for n in ["human", *names])
            print(f"| {r['world']} | {cells} |")
        print(f"\nthe same fits per road type and turn phase (turn: the human's heading changes by {TURN_DEG} degrees")
        print(f"or more in 4 s; turning: |a_y| >= {TURN_AY} m/s^2 at t = 0; benchmarks/turn_phases.py): DAC / PDMS")
        print("| world | road / phase | scenes | " + " | ".join(["human", *names]) + " |")
        print("|---|---|---|" + "---|" * (len(names) + 1))
        for r in rows:
            for key, n in r["phase_scenes"].items():
                cells = " | ".join(
                    f"{r['pdms'][m][key + ':drivable_area_compliance']:.0f} / {r['pdms'][m][key + ':score']:.0f}"
                    for m in ["human", *names]
                )
                print(f"| {r['world']} | {key} | {n} | {cells} |")
    if args.json:
        record = {"split": args.split, "accel_noise": list(noise), "rows": rows}
        atomic_write_text(args.json, json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
