"""``prodrive demo``: the main job end to end on a fresh machine (see README for what each stage shows)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from prodrive.agents import build_agent
from prodrive.data.doctor import run_doctor
from prodrive.evaluation.cache import CacheJob, cache_metrics, read_cache
from prodrive.evaluation.evaluate import EvalJob, evaluate_agent, format_table
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.viz.families import save_family_pictures
from prodrive.world.config import world_config
from prodrive.world.generator import generate_world


def run_demo(out: Path, quick: bool = False, seed: int = 0, workers: int | None = None) -> Path:
    """Generate a world, check it, render its scenario families and write ``report.md``; returns the report path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    cfg = world_config("ci") if quick else world_config("ci", num_train_logs=20, num_test_logs=8, frames_per_log=40, camera_width=480, camera_height=270)
    world = out / "world"
    print(f"[1/5] generating the synthetic world ({cfg.num_train_logs} + {cfg.num_test_logs} logs) -> {world}")
    t0 = time.perf_counter()
    manifest = generate_world(cfg, world, seed=seed, workers=workers)
    t_gen = time.perf_counter() - t0
    print("[2/5] checking both splits with prodrive doctor")
    reports = {}
    for split in ("synthetic_train", "synthetic_test"):
        paths, yaml_path = data_paths(world, split)
        rep = run_doctor(paths, load_scene_filter(yaml_path), sensors="all")
        if not rep.ok:
            raise RuntimeError(f"doctor found problems in {split}:\n{rep.format()}")
        reports[split] = rep.counts
    print("[3/5] metric caching the test split (prodrive's PDM-Closed, GT world, drivable map)")
    paths, yaml_path = data_paths(world, "synthetic_test")
    scene_filter = load_scene_filter(yaml_path)
    cache = out / "metric_cache"
    cm = cache_metrics(CacheJob(paths, scene_filter, cache), workers=workers)
    if cm["counts"]["failed"]:
        raise RuntimeError(f"metric caching failed for {cm['counts']['failed']} scenes: {cm['failed'][:3]}")
    print("[4/5] training EgoStatusMLP on the train split, evaluating it and the baselines on the test split")
    from prodrive.data.loader import SceneLoader
    from prodrive.training.config import ExperimentConfig, apply_overrides
    from prodrive.training.ego_mlp import train_ego_mlp

    tpaths, tyaml = data_paths(world, "synthetic_train")
    tloader = SceneLoader(tpaths.navsim_logs, tpaths.sensor_blobs, load_scene_filter(tyaml))
    train_cfg = apply_overrides(ExperimentConfig(), ["train.max_epochs=30", "train.batch_size=32", "train.lr=1e-3"])
    ckpt = train_ego_mlp(tloader, train_cfg, out / "train_ego_mlp", progress=False)
    summaries = []
    for name in ("human", "constant_velocity", "pdm_closed", "ego_status_mlp"):
        agent = build_agent(name, str(ckpt) if name == "ego_status_mlp" else None)
        summaries.append(evaluate_agent(agent, EvalJob(paths, scene_filter, cache, out / "eval")))
    table = format_table(summaries)
    print(table)
    print("[5/5] rendering one picture per scenario family and a scored scene")
    pics = save_family_pictures(world, out / "pictures", "synthetic_train", dpi=60)
    scored = _scored_picture(out, cache)
    lines = [
        "# prodrive demo report", "",
        f"World: preset-derived config `{cfg.preset}` (seed {seed}), generated in {t_gen:.1f} s.", "",
        "| split | logs | scenes | sensor files checked |", "|---|---|---|---|",
    ]
    for split, s in manifest["splits"].items():
        lines.append(f"| {split} | {s['num_logs']} | {s['num_scenes']} | {reports[split]['sensor_files_checked']} |")
    lines += ["", "PDMS on synthetic_test (navsim v1.1 definition, x100):", "", "```", table, "```", ""]
    lines += ["Per scenario family:", "", "| agent | " + " | ".join(sorted(summaries[0]["per_family"])) + " |",
              "|---|" + "---|" * len(summaries[0]["per_family"])]
    for s_ in summaries:
        lines.append(f"| {s_['agent']} | " + " | ".join(f"{100 * s_['per_family'][f]['pdms']:.1f}" for f in sorted(s_["per_family"])) + " |")
    c = cm["counts"]
    lines += ["", f"Metric caching: {cm['expected']} scenes ({c['ok']} computed, {c['cached']} reused from an earlier run) "
                  f"in {cm['seconds']:.1f} s.", ""]
    if scored is not None:
        lines += [f"![scored scene]({scored.relative_to(out)})", ""]
    lines += ["", "Scenario mix (train):", "", "```", json.dumps(manifest["mix"]["synthetic_train"], indent=1), "```", ""]
    lines += [f"![{p.stem}](pictures/{p.name})" for p in pics]
    lines += ["", f"Total demo time: {time.perf_counter() - t_start:.1f} s."]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")

    print(f"wrote {report}")
    return report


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
    return save_scored_scene(block, trajs, out / "pictures" / "scored_scene.png", title=f"{r['human']['log_name']}  {tok}")
