"""``prodrive``: the command-line interface."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from prodrive import __version__
from prodrive.cli.common import add_data_args, resolve_data, scene_loader
from prodrive.errors import ProdriveError


def _cmd_world(args: argparse.Namespace) -> int:
    from prodrive.evaluation.curation import generate_benchmark_world
    from prodrive.world.config import PRESETS, parse_family_weights, world_config
    from prodrive.world.generator import generate_world

    overrides = {}
    if args.train_logs is not None:
        overrides["num_train_logs"] = args.train_logs
    if args.test_logs is not None:
        overrides["num_test_logs"] = args.test_logs
    if args.width is not None:
        overrides["camera_width"], overrides["camera_height"] = args.width, round(args.width * 9 / 16)
    if args.road_shapes is not None:
        overrides["road_shapes"] = args.road_shapes
    if args.expert_curve_inside:
        overrides["expert_curve_inside"] = True
    if args.expert_anticipation is not None:
        overrides["expert_anticipation"] = args.expert_anticipation
    if args.expert_style is not None:
        overrides["expert_style"] = args.expert_style
    if args.junction_size is not None:
        overrides["junction_size"] = args.junction_size
    if args.junction_turn_share is not None:
        overrides["junction_turn_share"] = args.junction_turn_share
    if args.junction_turn_speed is not None:
        overrides["junction_turn_speed"] = args.junction_turn_speed
    if args.leader_braking is not None:
        overrides["leader_braking"] = args.leader_braking
    if args.family_weights is not None:
        overrides["family_weights"] = parse_family_weights(args.family_weights, PRESETS[args.preset].family_weights)
    cfg = world_config(args.preset, **overrides)
    t0 = time.perf_counter()
    if args.no_curate:
        manifest = generate_world(cfg, args.out, seed=args.seed, workers=args.workers)
    else:
        manifest = generate_benchmark_world(
            cfg, args.out, seed=args.seed, workers=args.workers, threshold=args.threshold
        )
    dt = time.perf_counter() - t0
    scenes = sum(manifest["splits"][s]["num_scenes"] for s in manifest["mix"])
    print(f"wrote {args.out}: {scenes} scenes in {dt:.1f} s ({scenes / dt:.1f} scenes/s)")
    for split, mix in manifest["mix"].items():
        s = manifest["splits"][split]
        print(f"  {split} ({s['data_split']}): {s['num_logs']} logs, {s['num_scenes']} scenes")
        print(f"    families: {mix['families']}")
        print(f"    events:   {mix['events']}")
    if "curation" in manifest:
        for name, c in manifest["curation"]["splits"].items():
            print(
                f"  {name}: {c['num_scenes']} of {c['of']} scenes of {c['from']} (constant velocity solves "
                f"{c['dropped_cv_solves']}, "
                f"human below {manifest['curation']['threshold']} on {c['dropped_human_fails']}); human faults on "
                f"the unfiltered "
                f"split: {c['human_faults_unfiltered']}"
            )
        repaired = [n for n, r in manifest["logs"].items() if r["repairs"]]
        inside = sum(bool(manifest["logs"][n].get("expert_curve_inside")) for n in repaired)
        extra = (
            ""
            if manifest["config"].get("expert_curve_inside") or not inside
            else f" ({inside} on the line through bends)"
        )
        print(f"  expert repaired in {len(repaired)} log(s) by re-simulation{extra}")
    bad = [n for n, r in manifest["logs"].items() if r["expert_collision_steps"]]
    if bad:
        print(f"WARNING: the expert collides in {len(bad)} log(s) after all attempts: {bad}", file=sys.stderr)
    faulted = [n for n, r in manifest["logs"].items() if r.get("expert_check") and not r["expert_check"]["accepted"]]
    if faulted:
        print(
            f"WARNING: the scorer still faults the expert in {len(faulted)} log(s) after all attempts (see "
            f"world.json): "
            f"{faulted}",
            file=sys.stderr,
        )
    return 0


def _cmd_viz_scene(args: argparse.Namespace) -> int:
    from prodrive.datatypes.sensors import SensorConfig
    from prodrive.viz.scene import save_scene_png

    loader = scene_loader(args, SensorConfig.build_all_sensors([3]))
    token = args.token or loader.tokens[0]
    out = save_scene_png(loader.get_scene_from_token(token), args.out)
    print(f"wrote {out}")
    return 0


def _cmd_viz_families(args: argparse.Namespace) -> int:
    from prodrive.viz.families import save_family_pictures

    for p in save_family_pictures(Path(args.data), Path(args.out_dir), args.split):
        print(f"wrote {p}")
    return 0


def _cmd_viz_training(args: argparse.Namespace) -> int:
    from prodrive.viz.training import save_training_curves

    print(f"wrote {save_training_curves(Path(args.run), Path(args.out))}")
    return 0


def _cmd_viz_proposals(args: argparse.Namespace) -> int:
    from prodrive.agents.prodrive_agent import ProDriveAgent
    from prodrive.cli.common import scene_loader
    from prodrive.scoring.cache_io import load_manifest, read_cache
    from prodrive.viz.proposals import save_agent_proposals

    agent = ProDriveAgent(args.checkpoint)
    loader = scene_loader(args, agent.get_sensor_config())
    tok = args.token or loader.tokens[0]
    log = load_manifest(args.metric_cache, require_complete=False)["tokens"].get(tok)
    if log is None:
        raise ProdriveError(f"token {tok} is not in the metric cache {args.metric_cache}")
    block = read_cache(Path(args.metric_cache) / log / f"{tok}.json.gz")
    print(f"wrote {save_agent_proposals(agent, loader, block, tok, args.out)}")
    return 0


def _cmd_viz_rollout(args: argparse.Namespace) -> int:
    from prodrive.agents.prodrive_agent import ProDriveAgent
    from prodrive.data.loader import SceneLoader
    from prodrive.viz.rollout import save_rollout

    agent = ProDriveAgent(args.checkpoint)
    agent.initialize()
    paths, scene_filter = resolve_data(args)
    loader = SceneLoader(
        paths.navsim_logs, paths.sensor_blobs, scene_filter, agent.get_sensor_config(), maps_root=paths.maps_root
    )
    tok = args.token or loader.tokens[0]
    if tok not in loader.tokens:
        raise ProdriveError(f"token {tok} is not a scene of {args.split}")
    print(f"wrote {save_rollout(agent, loader, tok, args.out)}")
    return 0


def _cmd_viz_scored(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from prodrive.evaluation.cache import read_cache
    from prodrive.viz.scored import save_scored_scene

    cache = Path(args.metric_cache)
    hits = sorted(cache.rglob(f"{args.token}.json.gz"))
    if not hits:
        raise FileNotFoundError(f"no metric cache for token {args.token} under {cache}")
    block = read_cache(hits[0])
    trajs = {}
    for res in args.results:
        p = Path(res)
        for line in p.read_text().splitlines():
            row = json.loads(line)
            if row["token"] == args.token and row.get("status") == "ok":
                trajs[p.stem] = np.asarray(row["trajectory"])
    if not trajs:
        raise FileNotFoundError(f"no scored trajectory for token {args.token} in {args.results}")
    out = save_scored_scene(block, trajs, args.out, title=f"{hits[0].parent.name}  {args.token}")
    print(f"wrote {out}")
    return 0


def _cmd_doctor(args: argparse.Namespace) -> int:
    from prodrive.data.doctor import run_doctor

    paths, scene_filter = resolve_data(args)
    print(
        f"checking {paths.navsim_logs} with scene filter {args.scene_filter or args.split} (sensors: {args.sensors}, "
        f"maps: {paths.maps_root})"
    )
    report = run_doctor(paths, scene_filter, sensors=args.sensors, deep=args.deep)
    print(report.format())
    return 0 if report.ok else 1


def _cmd_score(args: argparse.Namespace) -> int:
    import json

    import numpy as np
    import torch

    from prodrive.data.atomic import atomic_write_text
    from prodrive.scoring import PDMScorerConfig, SceneBatch, ScoringMode, score_proposals
    from prodrive.scoring.interchange import load_interchange, load_trajectories

    scene = load_interchange(args.metric_cache, device=args.device)
    trajs = load_trajectories(args.trajectories)
    names = list(trajs)
    props = torch.tensor(np.stack([trajs[n] for n in names]), dtype=torch.float64, device=args.device)[None]
    cfg = PDMScorerConfig(mode=ScoringMode(args.mode), lstsq_solver=args.solver)
    res = score_proposals(props, SceneBatch.collate([scene]), cfg)
    out = {n: res.result(0, k) for k, n in enumerate(names)}
    atomic_write_text(args.out, json.dumps(out, indent=2) + "\n")
    width = max(len(n) for n in names)
    print(f"{'trajectory':<{width}}    NC   DAC   DDC   TTC     EP     C   PDMS")
    for n, r in out.items():
        print(
            f"{n:<{width}} {r['no_at_fault_collisions']:5.2f} {r['drivable_area_compliance']:5.2f} "
            f"{r['driving_direction_compliance']:5.2f} {r['time_to_collision_within_bound']:5.2f} "
            f"{r['ego_progress']:6.4f} "
            f"{r['comfort']:5.2f} {r['score']:6.4f}"
        )
    print(f"wrote {args.out}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from prodrive.cli.demo import run_demo

    run_demo(
        Path(args.out), quick=args.quick, seed=args.seed, workers=args.workers, prodrive_minutes=args.prodrive_minutes
    )
    return 0


def _out_dir(args: argparse.Namespace, default_leaf: str) -> Path:
    """``--out``, else ``<--exp-root or $NAVSIM_EXP_ROOT>/<default_leaf>`` (navsim's experiment root)."""
    import os

    if getattr(args, "out", None):
        return Path(args.out)
    root = getattr(args, "exp_root", None) or os.environ.get("NAVSIM_EXP_ROOT")
    if not root:
        raise ProdriveError("no output folder: pass --out DIR, --exp-root DIR or set NAVSIM_EXP_ROOT")
    return Path(root) / default_leaf


def _cmd_cache_metrics(args: argparse.Namespace) -> int:
    from prodrive.evaluation.cache import CacheJob, cache_metrics

    args.out = str(_out_dir(args, "metric_cache"))
    paths, scene_filter = resolve_data(args)
    m = cache_metrics(CacheJob(paths, scene_filter, Path(args.out)), workers=args.workers, backend=args.backend)
    c = m["counts"]
    print(
        f"{m['expected']} scenes: {c['ok']} cached now, {c['cached']} already cached, {c['failed']} failed "
        f"({m['seconds']:.1f} s); manifest {Path(args.out) / 'manifest.json'}"
    )
    for f in m["failed"][:10]:
        print(f"  failed {f['log_name']}/{f['token']}: {f['error']}", file=sys.stderr)
    return 1 if c["failed"] else 0


def _cmd_submission(args: argparse.Namespace) -> int:
    import torch

    from prodrive.agents import build_agent
    from prodrive.evaluation.submission import create_submission

    torch.set_num_threads(args.threads)
    agent = build_agent(args.agent, args.checkpoint)
    loader = scene_loader(args, agent.get_sensor_config())
    if agent.requires_map:
        paths, scene_filter = resolve_data(args)
        from prodrive.data.loader import SceneLoader

        loader = SceneLoader(
            paths.navsim_logs, paths.sensor_blobs, scene_filter, agent.get_sensor_config(), maps_root=paths.maps_root
        )
    authors = [a.strip() for a in args.authors.split(",") if a.strip()]
    res = create_submission(agent, loader, args.out, args.team, authors, args.email, args.institution, args.country)
    print(f"wrote {res['out']}: {res['scenes']} scenes of {args.split} driven by {agent.name()}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    import torch

    from prodrive.agents import build_agent
    from prodrive.evaluation.evaluate import EvalJob, evaluate_agent, format_table
    from prodrive.scoring import PDMScorerConfig, ScoringMode

    torch.set_num_threads(args.threads)  # 2-thread torch on a shared 2-core machine slows 5-35x (docs/benchmarks.md)
    args.out = str(_out_dir(args, f"eval/{args.agent}"))
    if not args.metric_cache:
        args.metric_cache = str(_out_dir(argparse.Namespace(out=None, exp_root=args.exp_root), "metric_cache"))
    paths, scene_filter = resolve_data(args)
    agent = build_agent(args.agent, args.checkpoint)
    job = EvalJob(
        paths,
        scene_filter,
        Path(args.metric_cache),
        Path(args.out),
        allow_partial=args.allow_partial,
        verify_cache=not args.no_verify,
    )
    summary = evaluate_agent(agent, job, PDMScorerConfig(mode=ScoringMode(args.mode)))
    print(format_table([summary]))
    for fam, v in summary["per_family"].items():
        print(f"  {fam:<16} PDMS {100 * v['pdms']:5.1f} over {v['scenes']} scenes")
    return 0


def _cmd_eval_bev(args: argparse.Namespace) -> int:
    import json

    import torch

    from prodrive.agents import build_agent
    from prodrive.data.atomic import atomic_write_text
    from prodrive.evaluation.bev_iou import evaluate_bev_iou

    torch.set_num_threads(args.threads)
    agent = build_agent(args.agent, args.checkpoint)
    agent.initialize()
    res = evaluate_bev_iou(agent, scene_loader(args, agent.get_sensor_config()), max_scenes=args.max_scenes)
    print(
        f"BEV IoU of {args.agent} over {res.scenes} scenes: "
        + ", ".join(f"{k} {100 * v:.1f}" for k, v in res.per_class.items())
        + f"; mean (classes 1-6) {100 * res.mean_iou:.1f}"
    )
    if args.out:
        atomic_write_text(
            Path(args.out),
            json.dumps(
                {"agent": args.agent, "checkpoint": args.checkpoint, "split": args.split, **res.to_dict()}, indent=1
            )
            + "\n",
        )
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from prodrive.training.config import ExperimentConfig, apply_overrides

    cfg = apply_overrides(ExperimentConfig(), args.overrides)
    from prodrive.cli.common import scene_loader
    from prodrive.training.train import train

    args.split = cfg.data.split if args.split is None else args.split
    last = train(scene_loader(args), cfg, _out_dir(args, f"train/{cfg.model.agent}"), workers=args.workers)
    print(f"checkpoint: {last}")
    return 0


def _cmd_anchors(args: argparse.Namespace) -> int:
    from prodrive.training.anchors import collect_futures, fit_anchors, save_anchors

    loader = scene_loader(args)
    futures = collect_futures(loader)
    anchors = fit_anchors(futures, args.num_anchors, seed=args.seed)
    out = Path(args.out or _out_dir(args, "anchors") / f"trajectory_anchors_{args.num_anchors}.npy")
    out.parent.mkdir(parents=True, exist_ok=True)
    fde = float(_anchor_fde(futures, anchors))
    save_anchors(
        anchors,
        out,
        {
            "split": args.split,
            "scenes": len(futures),
            "num_anchors": args.num_anchors,
            "seed": args.seed,
            "mean_final_displacement_to_nearest_m": fde,
        },
    )
    print(
        f"wrote {out}: {args.num_anchors} anchors from {len(futures)} futures; "
        f"mean final-pose distance to the nearest anchor {fde:.2f} m"
    )
    return 0


def _anchor_fde(futures, anchors) -> float:
    """Mean distance [m] between each future's last position and that of its nearest anchor."""
    import torch

    from prodrive.training.anchors import nearest_anchor

    fut, anc = torch.as_tensor(futures, dtype=torch.float32), torch.as_tensor(anchors)
    idx = nearest_anchor(fut, anc)  # (S,)
    return float((fut[:, -1, :2] - anc[idx, -1, :2]).norm(dim=-1).mean())


def _cmd_anchor_scores(args: argparse.Namespace) -> int:
    from prodrive.evaluation.anchor_scores import score_anchors
    from prodrive.scoring import PDMScorerConfig, ScoringMode
    from prodrive.training.anchors import load_anchors

    summary = score_anchors(
        args.metric_cache, load_anchors(args.anchors), args.out, PDMScorerConfig(mode=ScoringMode(args.mode))
    )
    print(
        f"anchor table: {summary['scenes']} scenes x {summary['num_anchors']} anchors in {args.out} "
        f"({summary['logs_scored']} logs scored, {summary['logs_reused']} reused)"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="prodrive", description=__doc__)
    p.add_argument("--version", action="version", version=f"prodrive {__version__}")
    p.add_argument("--debug", action="store_true", help="show the Python traceback of an error instead of one line")
    sub = p.add_subparsers(dest="command", required=True)

    w = sub.add_parser("world", help="generate a synthetic NAVSIM-format world")
    w.add_argument("--preset", choices=["ci", "small", "medium", "full"], default="ci")
    w.add_argument("--out", required=True, help="world folder; rerunning the same command resumes an interrupted run")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    w.add_argument("--train-logs", type=int, default=None)
    w.add_argument("--test-logs", type=int, default=None)
    w.add_argument("--width", type=int, default=None, help="camera width [px] (height = width * 9 / 16)")
    w.add_argument(
        "--road-shapes",
        choices=["arcs", "varied", "winding", "twisty", "spaced"],
        default=None,
        help="arcs: one arc per curve, right-angled junctions (the preset's default); varied: S-bends, compound "
        "curves, skewed junction arms; winding: varied's junctions, every curve tile a road of bend after bend; "
        "twisty: winding with tighter bends (radius 25-60 m) closer together; spaced: winding with 35-70 m of straight "
        "between the bends",
    )
    w.add_argument(
        "--expert-curve-inside", action="store_true", help="the expert keeps to the inside of its lane in bends"
    )
    w.add_argument(
        "--expert-anticipation",
        type=float,
        default=None,
        metavar="SECONDS",
        help="how far into the scripted actors' true futures the expert sees (multiple of 0.5; default 3.5)",
    )
    w.add_argument(
        "--expert-style",
        choices=["uniform", "varied"],
        default=None,
        help="uniform: one driver for every log (default); varied: each log draws its own desired speed, headway, "
        "acceleration, braking and cornering",
    )
    w.add_argument(
        "--junction-size",
        choices=["roomy", "compact", "varied"],
        default=None,
        help="roomy: arm mouths 13 m beyond the widest arm (default); compact: 6 m, city junctions where a turn at "
        "the wrong place leaves the road; varied: 5-13 m, drawn per junction",
    )
    w.add_argument(
        "--junction-turn-share",
        type=float,
        default=None,
        metavar="P",
        help="probability that the ego turns left or right at a junction (default: uniform over the junction's "
        "movements, two in three turn)",
    )
    w.add_argument(
        "--junction-turn-speed",
        choices=["fixed", "varied"],
        default=None,
        help="fixed: every junction turn at 1.2 m/s^2 lateral (default); varied: each log's expert turns at its own "
        "0.5-1.2 m/s^2, so the turning speed does not give the radius away",
    )
    w.add_argument(
        "--leader-braking",
        choices=["once", "stop_and_go"],
        default=None,
        help="once: a lead_brake leader brakes hard once, background cars keep their speed (default); stop_and_go: "
        "that leader brakes, holds and pulls away again and again, and every background car slows down and speeds up "
        "again and again",
    )
    w.add_argument(
        "--family-weights",
        default=None,
        metavar="NAME=W,...",
        help="relative frequency of road families, e.g. curve=0.4,carpark=0: families not named keep the preset's "
        "weight (docs/world.md, 'The family mix'), 0 leaves one out",
    )
    w.add_argument(
        "--threshold",
        type=float,
        default=0.8,
        help="curation: keep scenes with constant-velocity PDMS <= T and human PDMS >= T (default 0.8)",
    )
    w.add_argument(
        "--no-curate",
        action="store_true",
        help="skip the scorer's expert check and the curated synthetic_navtrain / synthetic_navtest filters",
    )
    w.set_defaults(func=_cmd_world)

    v = sub.add_parser("viz", help="pictures of scenes")
    vsub = v.add_subparsers(dest="viz_command", required=True)
    vs = vsub.add_parser("scene", help="BEV beside the camera images of one scene")
    add_data_args(vs, split_default="synthetic_test")
    vs.add_argument("--token", help="scene token (default: the first scene)")
    vs.add_argument("--out", required=True)
    vs.set_defaults(func=_cmd_viz_scene)
    vr = vsub.add_parser("scored", help="a scored scene: tracked ego footprints, agents, failing metrics")
    vr.add_argument("--metric-cache", required=True)
    vr.add_argument("--token", required=True)
    vr.add_argument("--results", nargs="+", required=True, help="<agent>.jsonl files written by prodrive eval")
    vr.add_argument("--out", required=True)
    vr.set_defaults(func=_cmd_viz_scored)
    vf = vsub.add_parser("families", help="one picture per scenario family of a synthetic world")
    vf.add_argument("--data", required=True)
    vf.add_argument("--split", default="synthetic_train")
    vf.add_argument("--out-dir", required=True)
    vf.set_defaults(func=_cmd_viz_families)
    vt = vsub.add_parser("training", help="loss terms and validation PDMS per epoch of a prodrive train run")
    vt.add_argument("--run", required=True, help="the run folder (with logs/version_*/metrics.csv)")
    vt.add_argument("--out", required=True)
    vt.set_defaults(func=_cmd_viz_training)
    vp = vsub.add_parser("proposals", help="ProDrive's K proposals in one scene: world-model score beside true PDMS")
    add_data_args(vp, split_default="synthetic_test")
    vp.add_argument("--checkpoint", required=True)
    vp.add_argument("--metric-cache", required=True)
    vp.add_argument("--token", help="scene token (default: the first scene)")
    vp.add_argument("--out", required=True)
    vp.set_defaults(func=_cmd_viz_proposals)

    vro = vsub.add_parser("rollout", help="ProDrive's plan on the camera, the BEV now and the world model's futures")
    add_data_args(vro, split_default="synthetic_test")
    vro.add_argument("--checkpoint", required=True)
    vro.add_argument("--token", help="scene token (default: the first scene)")
    vro.add_argument("--out", required=True)
    vro.set_defaults(func=_cmd_viz_rollout)

    sc = sub.add_parser("score", help="score named trajectories against one metric cache (interchange JSON)")
    sc.add_argument("--metric-cache", required=True, help="metric cache in the interchange format (docs/scoring.md)")
    sc.add_argument("--trajectories", required=True, help="JSON {name: 8 x [x, y, heading]} in the ego rear-axle frame")
    sc.add_argument("--out", required=True)
    sc.add_argument("--mode", choices=["navsim", "stable"], default="navsim")
    sc.add_argument("--solver", choices=["cholesky", "pinv"], default="cholesky")
    sc.add_argument("--device", default="cpu")
    sc.set_defaults(func=_cmd_score)

    dm = sub.add_parser("demo", help="the main job end to end (world -> caches -> train -> eval -> report)")
    dm.add_argument("--out", default="demo_out")
    dm.add_argument("--quick", action="store_true", help="the smallest world (a few minutes less)")
    dm.add_argument("--seed", type=int, default=0)
    dm.add_argument("--workers", type=int, default=None)
    dm.add_argument("--prodrive-minutes", type=float, default=12.0, help="wall-time budget of ProDrive training")
    dm.set_defaults(func=_cmd_demo)

    cm = sub.add_parser(
        "cache-metrics", help="build the metric cache (PDM-Closed, GT world, map) of every scene of a split"
    )
    add_data_args(cm)
    cm.add_argument("--out", help="cache folder (default: $NAVSIM_EXP_ROOT/metric_cache)")
    cm.add_argument("--exp-root", help="experiment root (default: $NAVSIM_EXP_ROOT)")
    cm.add_argument("--workers", type=int, default=None)
    cm.add_argument("--backend", choices=["process", "ray"], default="process")
    cm.set_defaults(func=_cmd_cache_metrics)

    ev = sub.add_parser("eval", help="run an agent over a split and score it (navsim PDMS)")
    add_data_args(ev)
    ev.add_argument("--agent", required=True)
    ev.add_argument("--checkpoint", default=None)
    ev.add_argument("--metric-cache", help="metric cache folder (default: <exp root>/metric_cache)")
    ev.add_argument("--out", help="output folder (default: $NAVSIM_EXP_ROOT/eval/<agent>)")
    ev.add_argument("--exp-root", help="experiment root (default: $NAVSIM_EXP_ROOT)")
    ev.add_argument(
        "--allow-partial", action="store_true", help="report instead of failing when scenes are missing/failed"
    )
    ev.add_argument(
        "--no-verify",
        action="store_true",
        help="do not check the cache files against the manifest's SHA-256 (recorded in the summary)",
    )
    ev.add_argument("--mode", choices=["navsim", "stable"], default="navsim")
    ev.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ev.set_defaults(func=_cmd_eval)

    eb = sub.add_parser("eval-bev", help="per-class IoU of a learned agent's BEV semantic head on a split")
    add_data_args(eb)
    eb.add_argument("--agent", required=True, choices=["transfuser", "ltf", "prodrive"])
    eb.add_argument("--checkpoint", required=True)
    eb.add_argument("--max-scenes", type=int, default=0, help="the first N scenes (0: all)")
    eb.add_argument("--out", help="write the result as JSON here")
    eb.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    eb.set_defaults(func=_cmd_eval_bev)

    tr = sub.add_parser(
        "train", help="train an agent (key=value overrides: train.max_epochs=3 model.hidden_dim=128 ...)"
    )
    add_data_args(tr, split_default="synthetic_train")
    tr.add_argument("--out", help="run folder (default: $NAVSIM_EXP_ROOT/train/<agent>)")
    tr.add_argument("--exp-root", help="experiment root (default: $NAVSIM_EXP_ROOT)")
    tr.add_argument(
        "--workers", type=int, default=None, help="processes for building the feature cache (default: all cores)"
    )
    tr.add_argument(
        "overrides",
        nargs="*",
        help="model=NAME and section.key=value (sections: data, train, model, loss); unknown keys are errors",
    )
    tr.set_defaults(func=_cmd_train)

    an = sub.add_parser("anchors", help="k-means trajectory anchors of a split's GT futures (WoTE's vocabulary)")
    add_data_args(an, split_default="synthetic_train")
    an.add_argument("--num-anchors", type=int, default=256)
    an.add_argument("--seed", type=int, default=0)
    an.add_argument("--out", help="output .npy (default: $NAVSIM_EXP_ROOT/anchors/trajectory_anchors_<N>.npy)")
    an.add_argument("--exp-root", help="experiment root (default: $NAVSIM_EXP_ROOT)")
    an.set_defaults(func=_cmd_anchors)

    asc = sub.add_parser(
        "anchor-scores", help="PDM sub-scores of every anchor in every cached scene (WoTE's reward table)"
    )
    asc.add_argument("--metric-cache", required=True)
    asc.add_argument("--anchors", required=True, help=".npy written by prodrive anchors")
    asc.add_argument("--out", required=True, help="output folder (one .npz per log; resumable)")
    asc.add_argument("--mode", choices=["navsim", "stable"], default="navsim")
    asc.set_defaults(func=_cmd_anchor_scores)

    sb = sub.add_parser("submission", help="the navtest leaderboard pickle (navsim's run_create_submission_pickle)")
    add_data_args(sb, split_default="navtest")
    sb.add_argument("--agent", required=True)
    sb.add_argument("--checkpoint", default=None)
    sb.add_argument("--out", required=True, help="output .pkl")
    sb.add_argument("--team", default="prodrive", help="team_name")
    sb.add_argument("--authors", default="", help="comma-separated author names")
    sb.add_argument("--email", default="")
    sb.add_argument("--institution", default="")
    sb.add_argument("--country", default="", help="country / region")
    sb.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    sb.set_defaults(func=_cmd_submission)

    d = sub.add_parser("doctor", help="check a dataset split is complete")
    add_data_args(d)
    d.add_argument(
        "--sensors",
        choices=["none", "current", "history", "all", "logs"],
        default="history",
        help="which frames' sensor files must exist: none, the current frame, the agent's history frames "
        "(default), all frames of each scene, or every frame of every log",
    )
    d.add_argument(
        "--all-frames",
        dest="sensors",
        action="store_const",
        const="logs",
        help="the same as --sensors logs: every frame the logs reference, whatever the scene filter",
    )
    d.add_argument("--deep", action="store_true", help="also decode every checked image and point cloud")
    d.set_defaults(func=_cmd_doctor)
    return p


#: errors caused by the input (a file, a field, an option): one line, exit status 2
INPUT_ERRORS = (
    ProdriveError,
    FileNotFoundError,
    IsADirectoryError,
    NotADirectoryError,
    PermissionError,
    ValueError,
    KeyError,
)


def _one_line(e: BaseException) -> str:
    text = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
    return " ".join(text.split()) or type(e).__name__


def main(argv: list[str] | None = None) -> int:
    """Run a command. Bad input ends in one line on stderr and exit status 2; any other failure in one line and
    exit status 1; ``--debug`` shows the traceback instead."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except INPUT_ERRORS as e:
        if args.debug:
            raise
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug, not bad input: still one line unless asked
        if args.debug:
            raise
        print(
            f"internal error: {type(e).__name__}: {_one_line(e)} (rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
