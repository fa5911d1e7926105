"""``prodrive demo``: the main job end to end on a fresh machine (see README for what each stage shows)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from prodrive.agents import build_agent
from prodrive.data.doctor import run_doctor
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.evaluation.cache import read_cache
from prodrive.evaluation.curation import generate_benchmark_world
from prodrive.evaluation.evaluate import EvalJob, evaluate_agent, evaluate_subset, format_table
from prodrive.viz.families import save_family_pictures
from prodrive.world.config import world_config


def run_demo(
    out: Path,
    quick: bool = False,
    seed: int = 0,
    workers: int | None = None,
    prodrive_minutes: float = 12.0,
    prodrive_epochs: int = 40,
    transfuser_minutes: float = 3.0,
    progress: bool = True,
) -> Path:
    """Generate a world, check it, render its scenario families and write ``report.md``; returns the report path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    cfg = (
        world_config("ci")
        if quick
        else world_config(
            "ci",
            num_train_logs=20,
            num_test_logs=8,
            frames_per_log=40,
            camera_width=480,
            camera_height=270,
            road_shapes="varied",
        )
    )
    world = out / "world"
    print(
        f"[1/6] generating the synthetic world ({cfg.num_train_logs} + {cfg.num_test_logs} logs, expert checked by "
        f"the scorer, "
        f"curated) -> {world}"
    )
    t0 = time.perf_counter()
    manifest = generate_benchmark_world(cfg, world, seed=seed, workers=workers, progress=progress)
    t_gen = time.perf_counter() - t0
    print("[2/6] checking both splits and their curated filters with prodrive doctor")
    reports = {}
    for split in ("synthetic_train", "synthetic_test", "synthetic_navtrain", "synthetic_navtest"):
        paths, yaml_path = data_paths(world, split)
        rep = run_doctor(paths, load_scene_filter(yaml_path), sensors="all")
        if not rep.ok:
            raise RuntimeError(f"doctor found problems in {split}:\n{rep.format()}")
        reports[split] = rep.counts
    print("[3/6] metric caches of both splits: built with the world (prodrive's PDM-Closed, GT world, drivable map)")
    paths, yaml_path = data_paths(world, "synthetic_test")
    scene_filter = load_scene_filter(yaml_path)
    cache = world / "metric_cache" / "synthetic_test"
    cm = json.loads((cache / "manifest.json").read_text())
    tpaths, tyaml = data_paths(world, "synthetic_train")
    train_cache = world / "metric_cache" / "synthetic_train"
    print("[4/6] training EgoStatusMLP and ProDrive on the train split")
    from prodrive.data.loader import SceneLoader
    from prodrive.training.config import ExperimentConfig, apply_overrides
    from prodrive.training.train import train

    tloader = SceneLoader(tpaths.navsim_logs, tpaths.sensor_blobs, load_scene_filter(tyaml), maps_root=tpaths.maps_root)
    mlp_cfg = apply_overrides(
        ExperimentConfig(), ["train.max_epochs=100", "train.batch_size=32", "train.lr=1e-3", "train.progress=false"]
    )
    mlp_ckpt = train(tloader, mlp_cfg, out / "train_ego_mlp")
    pd_over = (
        ["model=prodrive", "model.preset=ci", "train.max_epochs=2", "train.batch_size=4"]
        if quick
        else [
            "model=prodrive",
            "model.preset=small",
            f"train.max_epochs={prodrive_epochs}",
            "train.batch_size=8",
            f"train.max_time_minutes={prodrive_minutes}",
        ]
    )
    pd_cfg = apply_overrides(
        ExperimentConfig(),
        pd_over
        + [
            f"data.metric_cache={train_cache}",
            "train.lr=1e-3",
            "train.lr_env=1e-4",  # the paper's Ego:Env ratio of 10:1, chosen on validation (docs/benchmarks.md)
            f"train.progress={str(progress).lower()}",
        ],
    )
    t0 = time.perf_counter()
    pd_ckpt = train(tloader, pd_cfg, out / "train_prodrive", workers=workers)
    t_pd = time.perf_counter() - t0
    pd_summary = json.loads((out / "train_prodrive" / "train_summary.json").read_text())
    print(
        f"      ProDrive {pd_cfg.model.preset}: {pd_summary['global_step']} steps, {pd_summary['epochs_done']} "
        f"epochs in {t_pd:.0f} s"
    )
    tf_over = (
        ["model=transfuser", "model.preset=ci", "train.max_epochs=2", "train.batch_size=4"]
        if quick
        else [
            "model=transfuser",
            "model.preset=small",
            "train.max_epochs=100",
            "train.batch_size=8",
            f"train.max_time_minutes={transfuser_minutes}",
        ]
    )
    tf_cfg = apply_overrides(ExperimentConfig(), tf_over + ["train.lr=1e-3", f"train.progress={str(progress).lower()}"])
    tf_ckpt = train(tloader, tf_cfg, out / "train_transfuser", workers=workers)
    tf_summary = json.loads((out / "train_transfuser" / "train_summary.json").read_text())
    print("[5/6] evaluating the agents on the test split (every scene), then on its curated subset synthetic_navtest")
    cpaths, cyaml = data_paths(world, "synthetic_navtest")
    curated_filter = load_scene_filter(cyaml)
    summaries, curated = [], []
    for name, ck in (
        ("human", None),
        ("constant_velocity", None),
        ("pdm_closed", None),
        ("ego_status_mlp", mlp_ckpt),
        ("transfuser", tf_ckpt),
        ("prodrive", pd_ckpt),
    ):
        agent = build_agent(name, str(ck) if ck else None)
        summaries.append(evaluate_agent(agent, EvalJob(paths, scene_filter, cache, out / "eval"), progress=progress))
        curated.append(
            evaluate_subset(
                agent, out / "eval", EvalJob(cpaths, curated_filter, cache, out / "eval_navtest"), progress=progress
            )
        )
    table = format_table(summaries)
    curated_table = format_table(curated)
    print("synthetic_navtest (curated):")
    print(curated_table)
    print("synthetic_test (all scenes):")
    print(table)
    rerank = _reranking_line(curated[-1])
    print(rerank)
    print("[6/6] rendering one picture per scenario family and a scored scene")
    pics = save_family_pictures(world, out / "pictures", "synthetic_train", dpi=60)
    scored = _scored_picture(out, cache)
    proposals_pic = _proposals_picture(out, cache, pd_ckpt, paths, scene_filter)
    from prodrive.viz.training import save_training_curves

    curves = save_training_curves(out / "train_prodrive", out / "pictures" / "prodrive_training.png")
    lines = [
        "# prodrive demo report",
        "",
        f"World: the `{cfg.preset}` preset with {cfg.num_train_logs} train / {cfg.num_test_logs} test logs of "
        f"{cfg.frames_per_log} frames, {cfg.road_shapes} road shapes (seed {seed}), generated in {t_gen:.1f} s.",
        "",
        "| split | logs | scenes | sensor files checked |",
        "|---|---|---|---|",
    ]
    for split, s in manifest["splits"].items():
        lines.append(f"| {split} | {s['num_logs']} | {s['num_scenes']} | {reports[split]['sensor_files_checked']} |")
    cur = manifest["curation"]["splits"]["synthetic_navtest"]
    lines += [
        "",
        f"PDMS on **synthetic_navtest** (navsim v1.1 definition, x100): the {cur['num_scenes']} of {cur['of']} test "
        f"scenes "
        f"where constant velocity scores <= {manifest['curation']['threshold']} and the human >= it (NAVSIM's "
        f"curation):",
        "",
        "```",
        curated_table,
        "```",
        "",
    ]
    lines += [rerank, ""]
    lines += ["PDMS on synthetic_test (every scene):", "", "```", table, "```", ""]
    for title, rows in (("synthetic_navtest", curated), ("synthetic_test", summaries)):
        fams = sorted({f for s_ in rows for f in s_["per_family"]})
        lines += [
            f"Per scenario family ({title}):",
            "",
            "| agent | " + " | ".join(fams) + " |",
            "|---|" + "---|" * len(fams),
        ]
        for s_ in rows:
            lines.append(
                f"| {s_['agent']} | "
                + " | ".join(f"{100 * s_['per_family'][f]['pdms']:.1f}" if f in s_["per_family"] else "-" for f in fams)
                + " |"
            )
        lines.append("")
    lines += [
        "",
        f"ProDrive `{pd_cfg.model.preset}` preset: {pd_summary['parameters'] / 1e6:.2f} M parameters, "
        f"{pd_summary['global_step']} steps ({pd_summary['epochs_done']} epochs, batch {pd_cfg.train.batch_size}) on "
        f"{pd_summary['train_scenes']} train scenes in {t_pd:.0f} s (budget "
        f"{pd_cfg.train.max_time_minutes or 'none'} min); "
        f"validation PDMS of the selected proposal (online scorer) "
        f"{100 * pd_summary['metrics'].get('val/pdms_selected', float('nan')):.1f}, of the best of its "
        f"{pd_cfg.model.prodrive.num_proposals} proposals "
        f"{100 * pd_summary['metrics'].get('val/pdms_best_proposal', float('nan')):.1f}. "
        f"TransFuser `{tf_cfg.model.preset}`: {tf_summary['parameters'] / 1e6:.2f} M parameters, "
        f"{tf_summary['global_step']} steps "
        f"in {tf_summary['seconds']:.0f} s. EgoStatusMLP: {mlp_cfg.train.max_epochs} epochs. Learning rates: "
        f"ProDrive Ego {pd_cfg.train.lr:g} / Env {pd_cfg.train.lr_env:g} (ratio "
        f"{pd_cfg.train.lr / pd_cfg.train.lr_env:g}:1, the paper's is 10:1), TransFuser "
        f"{tf_cfg.train.lr:g}, EgoStatusMLP {mlp_cfg.train.lr:g} (the paper's 1e-4 / 1e-5 are the defaults of "
        "`prodrive train`; a CPU budget needs faster steps).",
        "",
    ]
    c = cm["counts"]
    lines += [
        "",
        f"Metric caching (test split, with the world): {cm['expected']} scenes ({c['ok']} computed, {c['cached']} "
        f"reused "
        f"from an earlier run) in {cm['seconds']:.1f} s.",
        "",
    ]
    if scored is not None:
        lines += [f"![scored scene]({scored.relative_to(out)})", ""]
    lines += ["ProDrive's training curves:", "", f"![training]({curves.relative_to(out)})", ""]
    lines += [
        "ProDrive's proposals in one test scene (left: coloured by the world model's score R^k, the driven one in red; "
        "right: the same proposals' true PDMS from the scorer):",
        "",
        f"![proposals]({proposals_pic.relative_to(out)})",
        "",
    ]
    lines += [
        "",
        "Scenario mix (train):",
        "",
        "```",
        json.dumps(manifest["mix"]["synthetic_train"], indent=1),
        "```",
        "",
    ]
    lines += [f"![{p.stem}](pictures/{p.name})" for p in pics]
    lines += ["", f"Total demo time: {time.perf_counter() - t_start:.1f} s."]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")

    print(f"wrote {report}")
    return report


def _reranking_line(summary: dict) -> str:
    """ProDrive's comfort and what its world model's reranking gains, from an evaluation summary's world_model block
    (every proposal of every scene scored exactly)."""
    wm = summary.get("world_model")
    if not wm:
        return f"{summary['agent']}: no world-model diagnostics (model.world_model=false)"
    return (
        f"ProDrive on synthetic_navtest: comfort {100 * summary['metrics']['comfort']:.1f} %; PDMS of the world "
        f"model's choice {100 * wm['pdms_world_model_choice']:.1f}, of the ego scorer's choice "
        f"{100 * wm['pdms_ego_scorer_choice']:.1f} (reranking gain {100 * wm['rerank_gain']:+.1f}), of a random "
        f"proposal {100 * wm['pdms_random_proposal']:.1f}, of the best of K {100 * wm['pdms_best_of_k']:.1f}; "
        f"rank correlation of R with the true PDMS {wm['wm_rank_corr']:.2f} (mean over {wm['scenes']} scenes)"
    )


def _scored_picture(out: Path, cache: Path) -> Path | None:
    """The test scene where the constant-velocity agent loses most against the human, both drawn."""
    import numpy as np

    from prodrive.viz.scored import save_scored_scene

    rows = {}
    for name in ("human", "constant_velocity"):
        for line in (out / "eval" / f"{name}.jsonl").read_text().splitlines():
            r = json.loads(line)
            if r["status"] == "ok":
                rows.setdefault(r["token"], {})[name] = r
    both = [(v["human"]["score"] - v["constant_velocity"]["score"], tok) for tok, v in rows.items() if len(v) == 2]
    if not both:
        return None
    _, tok = max(both)
    r = rows[tok]
    block = read_cache(next(cache.rglob(f"{tok}.json.gz")))
    trajs = {n: np.asarray(r[n]["trajectory"]) for n in ("human", "constant_velocity")}
    return save_scored_scene(
        block, trajs, out / "pictures" / "scored_scene.png", title=f"{r['human']['log_name']}  {tok}"
    )


def _proposals_picture(out: Path, cache: Path, ckpt: Path, paths, scene_filter) -> Path:
    """ProDrive's K proposals in the test scene where its driven trajectory scores lowest (the instructive case)."""
    from prodrive.agents.prodrive_agent import ProDriveAgent
    from prodrive.data.loader import SceneLoader
    from prodrive.viz.proposals import save_agent_proposals

    rows = [json.loads(line) for line in (out / "eval" / "prodrive.jsonl").read_text().splitlines()]
    tok = min((r["score"], r["token"]) for r in rows if r["status"] == "ok")[1]
    agent = ProDriveAgent(str(ckpt))
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, scene_filter, agent.get_sensor_config())
    block = read_cache(next(cache.rglob(f"{tok}.json.gz")))
    return save_agent_proposals(agent, loader, block, tok, out / "pictures" / "proposals.png")
