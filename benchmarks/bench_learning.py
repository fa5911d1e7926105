"""Learning study: ProDrive `small` (+ its ablations) vs the baselines on a synthetic world, at equal time budgets.

Every step is a ``prodrive`` command (so it can be rerun piecemeal, and every stage resumes): metric caches of both
splits, then for each variant ``prodrive train`` with ``train.max_time_minutes`` and ``prodrive eval`` on the test
split. Prints the paper-style table (NC, DAC, TTC, C, EP, PDMS) per test split, the curated synthetic_navtest first,
with per-family PDMS, and writes JSON + markdown. The world's own metric caches (``<world>/metric_cache/<split>``,
written by ``prodrive world``) are used when present.
    python benchmarks/bench_learning.py --world W --out OUT [--minutes 12] [--variants
    prodrive,wo_wm,wo_et,wo_pg,transfuser]
        [--test-splits synthetic_navtest,synthetic_test]
A variant ``NAME@N`` trains on the first N training scenes (``data.limit_scenes``): ``--variants
transfuser@1000,transfuser@2000,transfuser`` is a learning curve at one budget.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

VARIANTS = {
    "prodrive": ["model=prodrive"],
    "prodrive_kinematic": ["model=prodrive", "model.trajectory_decoding=kinematic"],
    "wo_wm": ["model=prodrive", "model.world_model=false"],
    "wo_et": ["model=prodrive", "model.ego_token_injection=false"],
    "wo_pg": ["model=prodrive", "model.proactive_gradient=false"],
    "transfuser": ["model=transfuser"],
    "transfuser_privileged": ["model=transfuser", "model.transfuser_input=privileged"],
    "transfuser_s16": ["model=transfuser", "model.transfuser_bev_stride=16"],
    "transfuser_privileged_s16": [
        "model=transfuser",
        "model.transfuser_input=privileged",
        "model.transfuser_bev_stride=16",
    ],
    "ltf": ["model=ltf"],
    "ego_status_mlp": ["model=ego_status_mlp", "train.batch_size=32", "train.max_epochs=30"],
}


def sh(cmd: list[str]) -> float:
    print("+", " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def parallel(cmds: list[list[str]], logs: list[Path]) -> float:
    """Run commands side by side (one torch thread each), logs to files; fail if any fails."""
    t0 = time.perf_counter()
    procs = []
    for cmd, log in zip(cmds, logs):
        print("+", " ".join(cmd), ">", log, flush=True)
        log.parent.mkdir(parents=True, exist_ok=True)
        procs.append(subprocess.Popen(cmd, stdout=log.open("w"), stderr=subprocess.STDOUT))
    bad = [c for p, c in zip(procs, cmds) if p.wait() != 0]
    if bad:
        raise RuntimeError(f"failed: {bad}")
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--minutes", type=float, default=12.0)
    ap.add_argument("--variants", default="prodrive,wo_wm,wo_et,wo_pg,transfuser")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--lr", default="1e-3")
    ap.add_argument("--parallel", type=int, default=2, help="trainings run side by side (1 torch thread each)")
    ap.add_argument(
        "--test-splits", default="synthetic_navtest,synthetic_test", help="evaluation splits, headline first"
    )
    args = ap.parse_args()
    exe = str(Path(sys.executable).with_name("prodrive"))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    times = {}
    caches = {}
    for split in ("synthetic_train", "synthetic_test"):
        own = Path(args.world) / "metric_cache" / split
        if (own / "manifest.json").is_file():
            caches[split] = own
            continue
        caches[split] = out / f"mc_{split}"
        times[f"mc_{split}"] = sh(
            [
                exe,
                "cache-metrics",
                "--data",
                args.world,
                "--split",
                split,
                "--out",
                str(caches[split]),
                "--workers",
                str(args.workers),
            ]
        )
    test_splits = args.test_splits.split(",")

    def cache_of(split: str) -> Path:  # the curated filters select scenes of the unfiltered splits
        return caches["synthetic_train" if split in ("synthetic_train", "synthetic_navtrain") else "synthetic_test"]

    # the feature cache of the small preset, once, before the trainings share it
    from prodrive.data.loader import SceneLoader
    from prodrive.data.paths import data_paths
    from prodrive.data.scene_filter import load_scene_filter
    from prodrive.models.prodrive_config import prodrive_config
    from prodrive.training.feature_cache import FeatureBuilderConfig, build_feature_cache

    paths, yaml_path = data_paths(args.world, "synthetic_train")
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path), maps_root=paths.maps_root)
    t0 = time.perf_counter()
    build_feature_cache(
        loader, out / "feature_cache", FeatureBuilderConfig.from_model(prodrive_config("small")), workers=args.workers
    )
    times["feature_cache"] = time.perf_counter() - t0
    variants = args.variants.split(",")
    jobs = []
    for v in variants:
        # "NAME@N": the variant trained on the first N training scenes only (a learning curve at a fixed budget)
        base, _, limit = v.partition("@")
        if base not in VARIANTS:
            raise SystemExit(f"unknown variant {base!r}; known: {sorted(VARIANTS)}")
        sizes = [f"data.limit_scenes={int(limit)}"] if limit else []
        over = (
            VARIANTS[base]
            + sizes
            + [
                *([] if base == "ego_status_mlp" else ["model.preset=small"]),
                f"data.metric_cache={caches['synthetic_train']}",
                f"data.feature_cache={out / 'feature_cache'}",
                f"train.lr={args.lr}",
                f"train.lr_env={args.lr}",
                "train.batch_size=8",
                "train.max_epochs=100",
                f"train.max_time_minutes={args.minutes}",
                "train.progress=false",
            ]
        )
        if base == "ego_status_mlp":
            over = VARIANTS[base] + sizes + ["train.lr=1e-3", "train.progress=false"]
        run = out / "runs" / v
        agent = VARIANTS[base][0].split("=")[1]
        jobs.append((v, agent, run, [exe, "train", "--data", args.world, "--out", str(run), "--workers", "1", *over]))
    for i in range(0, len(jobs), args.parallel):
        chunk = jobs[i : i + args.parallel]
        times["train_" + "+".join(j[0] for j in chunk)] = parallel(
            [j[3] for j in chunk], [j[2] / "train.log" for j in chunk]
        )
        for split in test_splits:
            evals = [
                [
                    exe,
                    "eval",
                    "--agent",
                    agent,
                    "--checkpoint",
                    str(run / "checkpoints" / "last.ckpt"),
                    "--data",
                    args.world,
                    "--split",
                    split,
                    "--metric-cache",
                    str(cache_of(split)),
                    "--out",
                    str(out / "eval" / split / v),
                ]
                for v, agent, run, _ in chunk
            ]
            times[f"eval_{split}_" + "+".join(j[0] for j in chunk)] = parallel(
                evals, [out / "eval" / split / f"{j[0]}.log" for j in chunk]
            )
        # per-class BEV IoU of the BEV heads on the headline split (perception, beside the planning score)
        bev = {
            v: [
                exe,
                "eval-bev",
                "--agent",
                agent,
                "--checkpoint",
                str(run / "checkpoints" / "last.ckpt"),
                "--data",
                args.world,
                "--split",
                test_splits[0],
                "--out",
                str(out / "bev_iou" / f"{v}.json"),
            ]
            for v, agent, run, _ in chunk
            if agent in ("transfuser", "ltf", "prodrive") and not v.startswith("wo_wm")
        }
        if bev:
            times["bev_iou_" + "+".join(bev)] = parallel(
                list(bev.values()), [out / "bev_iou" / f"{v}.log" for v in bev]
            )
    results: dict[str, dict] = {split: {} for split in test_splits}
    bev_iou = {p.stem: json.loads(p.read_text()) for p in sorted((out / "bev_iou").glob("*.json"))}
    for split in test_splits:
        for v, agent, run, _ in jobs:
            summary = json.loads((out / "eval" / split / v / f"{agent}.summary.json").read_text())
            train_summary = run / "train_summary.json"
            results[split][v] = {
                "eval": summary,
                "train": json.loads(train_summary.read_text()) if train_summary.is_file() else None,
            }
        for base in ("constant_velocity", "human", "pdm_closed"):
            sh(
                [
                    exe,
                    "eval",
                    "--agent",
                    base,
                    "--data",
                    args.world,
                    "--split",
                    split,
                    "--metric-cache",
                    str(cache_of(split)),
                    "--out",
                    str(out / "eval" / split / base),
                ]
            )
            results[split][base] = {
                "eval": json.loads((out / "eval" / split / base / f"{base}.summary.json").read_text()),
                "train": None,
            }
    cols = (
        "no_at_fault_collisions",
        "drivable_area_compliance",
        "time_to_collision_within_bound",
        "comfort",
        "ego_progress",
        "score",
    )
    md = []
    for split in test_splits:
        lines = [
            f"### {split}",
            "",
            "| agent | NC | DAC | TTC | C | EP | PDMS | scenes | train steps | train time |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for v, r in results[split].items():
            m = r["eval"]["metrics"]
            t = r["train"] or {}
            lines.append(
                f"| {v} | "
                + " | ".join(f"{100 * m[c]:.1f}" for c in cols)
                + f" | {r['eval']['scored']}/{r['eval']['expected']} | "
                + (f"{t.get('global_step', '')} | {t.get('seconds', 0) / 60:.1f} min |" if t else " | |")
            )
        fams = sorted({f for r in results[split].values() for f in r["eval"]["per_family"]})
        lines += [
            "",
            "| agent | "
            + " | ".join(
                f"{f} ({results[split]['human']['eval']['per_family'].get(f, {}).get('scenes', 0)})" for f in fams
            )
            + " |",
            "|---|" + "---|" * len(fams),
        ]
        for v, r in results[split].items():
            pf = r["eval"]["per_family"]
            lines.append(
                f"| {v} | " + " | ".join(f"{100 * pf[f]['pdms']:.1f}" if f in pf else "-" for f in fams) + " |"
            )
        md += lines + [""]
    if bev_iou:
        from prodrive.maps.raster import BEV_CLASSES

        md += [
            f"### BEV IoU on {test_splits[0]} (argmax of the BEV head vs the 7-class target)",
            "",
            "| agent | " + " | ".join(BEV_CLASSES[1:]) + " | mean |",
            "|---|" + "---|" * len(BEV_CLASSES),
        ]
        for v, r in bev_iou.items():
            md.append(
                f"| {v} | "
                + " | ".join(f"{100 * r['per_class'][c]:.1f}" for c in BEV_CLASSES[1:])
                + f" | {100 * r['mean_iou']:.1f} |"
            )
        md.append("")
    table = "\n".join(md)
    print(table)
    (out / "learning.md").write_text(table + "\n")
    (out / "learning.json").write_text(
        json.dumps({"args": vars(args), "times_s": times, "results": results, "bev_iou": bev_iou}, indent=1) + "\n"
    )


if __name__ == "__main__":
    main()
