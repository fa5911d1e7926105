"""``prodrive demo``: the main job end to end on a fresh machine (see README for what each stage shows)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from prodrive.data.doctor import run_doctor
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
    print(f"[1/3] generating the synthetic world ({cfg.num_train_logs} + {cfg.num_test_logs} logs) -> {world}")
    t0 = time.perf_counter()
    manifest = generate_world(cfg, world, seed=seed, workers=workers)
    t_gen = time.perf_counter() - t0
    print("[2/3] checking both splits with prodrive doctor")
    reports = {}
    for split in ("synthetic_train", "synthetic_test"):
        paths, yaml_path = data_paths(world, split)
        rep = run_doctor(paths, load_scene_filter(yaml_path), sensors="all")
        if not rep.ok:
            raise RuntimeError(f"doctor found problems in {split}:\n{rep.format()}")
        reports[split] = rep.counts
    print("[3/3] rendering one picture per scenario family")
    pics = save_family_pictures(world, out / "pictures", "synthetic_train", dpi=60)
    lines = [
        "# prodrive demo report", "",
        f"World: preset-derived config `{cfg.preset}` (seed {seed}), generated in {t_gen:.1f} s.", "",
        "| split | logs | scenes | sensor files checked |", "|---|---|---|---|",
    ]
    for split, s in manifest["splits"].items():
        lines.append(f"| {split} | {s['num_logs']} | {s['num_scenes']} | {reports[split]['sensor_files_checked']} |")
    lines += ["", "Scenario mix (train):", "", "```", json.dumps(manifest["mix"]["synthetic_train"], indent=1), "```", ""]
    lines += [f"![{p.stem}](pictures/{p.name})" for p in pics]
    lines += ["", f"Total demo time: {time.perf_counter() - t_start:.1f} s."]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:8 + len(manifest["splits"])]))
    print(f"wrote {report}")
    return report
