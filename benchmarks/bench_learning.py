"""Learning study: ProDrive `small` (+ its ablations) vs the baselines on a synthetic world, seeds x variants at one
wall-clock budget, resumable across sittings.

Every step is a ``prodrive`` command: metric caches of both splits (the world's own when present), the `small`
feature cache, then for each seed and each variant ``prodrive train`` (``train.max_time_minutes``, ``train.seed``),
``prodrive eval`` on every test split and ``prodrive eval-bev`` on the headline split. Each (variant, seed) unit is
skipped when its output is there: a training when its ``train_summary.json`` exists (written last, atomically), an
evaluation when its summary says complete. So a killed or interrupted study continues where it stopped; rerun the same
command. After every finished chunk the tables are rebuilt from what is on disk and written atomically to
``OUT/learning.{json,md}`` and ``OUT/val_curves.png`` (and, with ``--results PREFIX``, copied to
``PREFIX.{json,md,png}``; ``--commit`` also commits those three files, so a long study records itself as it goes).

Curated validation: the ``synthetic_navtrain`` scenes of the held-out validation logs (the first 10 % of the training
logs, as ``prodrive train`` holds them out) form ``OUT/scene_filters/synthetic_navval.yaml``; every checkpoint and
baseline is evaluated on it (``OUT/eval/synthetic_navval``). It is the validation counterpart of the curated test
split, the number to choose settings on (the unfiltered validation PDMS of the training logs is dominated by scenes a
constant-velocity agent solves). ``--evaluate-only`` trains nothing: it runs the missing evaluations of the trained
units and rebuilds the tables.

Tables: mean +- std over seeds per metric (NC, DAC, TTC, C, EP, PDMS) per test split, the curated synthetic_navtest
first, per-family PDMS, the paired bootstrap 95 % CI of ``--reference`` minus every other row (overall and per
family; resampling whole logs, and overall also scenes one by one: ``evaluation/compare.py: paired_bootstrap``),
validation PDMS (held-out train logs) against test PDMS (the generalisation gap), BEV IoU.

    python benchmarks/bench_learning.py --world W --out OUT [--minutes 12] [--seeds 0,1,2]
        [--variants prodrive,wo_wm,wo_et,wo_pg,transfuser] [--reference prodrive]
        [--test-splits synthetic_navtest,synthetic_test] [--results benchmarks/results/NAME --commit]

A variant ``NAME@N`` trains on the first N training scenes (``data.limit_scenes``): ``--variants
transfuser@1000,transfuser@2000,transfuser`` is a learning curve at one budget.

Across sittings on machines that keep nothing but the repository, ``--keep DIR`` (a folder in the repository) holds
the durable part of the study: after every chunk, each finished unit's training summary and CSV log, its evaluations
and BEV IoU (no checkpoints, no caches) are copied there, and committed with ``--commit``; at start, whatever OUT lacks
is restored from it, so the harness skips those units. DIR records the SHA-256 of the world's ``world.json``; a study
restored onto a different world stops with one line (exit status 2). The world itself is regenerated with the same
``prodrive world`` command (deterministic per seed).
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_host import cpu_model  # noqa: E402

VARIANTS = {
    "prodrive": ["model=prodrive"],
    "prodrive_waypoints": ["model=prodrive", "model.trajectory_decoding=waypoints"],  # the paper's decoding
    "prodrive_kinematic": ["model=prodrive", "model.trajectory_decoding=kinematic"],  # = prodrive on small
    "prodrive_align_pdms": ["model=prodrive", "loss.align_norm=pdms"],  # L_align target: R as PDMS, not min-max
    "wo_wm": ["model=prodrive", "model.world_model=false"],
    "wo_et": ["model=prodrive", "model.ego_token_injection=false"],
    "wo_pg": ["model=prodrive", "model.proactive_gradient=false"],
    # the paper's learning-rate ratio (Ego 10x Env, §4) at the study's Ego rate: does a slower world model rank better?
    "prodrive_lr_env": ["model=prodrive", "train.lr_env=1e-4"],
    "wo_pg_lr_env": ["model=prodrive", "model.proactive_gradient=false", "train.lr_env=1e-4"],
    "wo_et_lr_env": ["model=prodrive", "model.ego_token_injection=false", "train.lr_env=1e-4"],
    "wo_wm_lr_env": ["model=prodrive", "model.world_model=false", "train.lr_env=1e-4"],
    # the paper's L_sim targets: the precomputed metrics of each proposal's nearest anchor (256 k-means anchors of the
    # training futures and their table, built by the harness in OUT), not the online exact scores
    "prodrive_anchor_lr_env": ["model=prodrive", "loss.sim_target=anchor", "train.lr_env=1e-4"],
    "transfuser": ["model=transfuser"],
    "transfuser_privileged": ["model=transfuser", "model.transfuser_input=privileged"],
    "transfuser_ema": ["model=transfuser", "train.ema_decay=0.999"],
    # half the training samples without the ego acceleration, so the curve must be read from the sensors
    "transfuser_accel_dropout_ema": ["model=transfuser", "train.ema_decay=0.999", "train.accel_dropout=0.5"],
    # the rate decays to 0 over the wall-clock budget (training/lr_schedule.py): the last checkpoint without SGD noise
    "transfuser_cosine": ["model=transfuser", "train.lr_schedule=cosine"],
    "prodrive_ema": ["model=prodrive", "train.ema_decay=0.999"],
    "transfuser_s16": ["model=transfuser", "model.transfuser_bev_stride=16"],
    "transfuser_privileged_s16": [
        "model=transfuser",
        "model.transfuser_input=privileged",
        "model.transfuser_bev_stride=16",
    ],
    "ltf": ["model=ltf"],
    # the settings of the reference TransFuser (weight EMA) for the agents compared with it
    "ltf_ema": ["model=ltf", "train.ema_decay=0.999"],
    "transfuser_privileged_ema": ["model=transfuser", "model.transfuser_input=privileged", "train.ema_decay=0.999"],
    "ego_status_mlp": ["model=ego_status_mlp", "train.batch_size=32", "train.max_epochs=30"],
    # trained on the world's curated synthetic_navtrain scenes only, as navsim's agents train on navtrain ({navtrain}
    # is the world's scene_filters/synthetic_navtrain.yaml; validation logs unchanged: training/splits.py)
    "transfuser_ema_navtrain": ["model=transfuser", "train.ema_decay=0.999", "data.train_filter={navtrain}"],
    "prodrive_lr_env_navtrain": ["model=prodrive", "train.lr_env=1e-4", "data.train_filter={navtrain}"],
    # with a weight EMA sized to ProDrive's ~1,600 steps in 25 minutes (an average over ~200 steps; 0.995^1600 leaves
    # 0.03 % of the initial weights, where TransFuser's 0.999 over its 14k steps leaves none and ProDrive's 1,600 20 %)
    "prodrive_lr_env_navtrain_ema995": [
        "model=prodrive",
        "train.lr_env=1e-4",
        "data.train_filter={navtrain}",
        "train.ema_decay=0.995",
    ],
    "ego_status_mlp_navtrain": [
        "model=ego_status_mlp",
        "train.batch_size=32",
        "train.max_epochs=30",
        "data.train_filter={navtrain}",
    ],
    # the steps of the all-scenes MLP (30 epochs of 14.4k scenes = 100 of navtrain's 4.4k; navsim's default epochs)
    "ego_status_mlp_navtrain_e100": [
        "model=ego_status_mlp",
        "train.batch_size=32",
        "train.max_epochs=100",
        "data.train_filter={navtrain}",
    ],
    # what the ego status carries: the same planners with the acceleration hidden at training and driving
    "ego_status_mlp_navtrain_e100_no_accel": [
        "model=ego_status_mlp",
        "train.batch_size=32",
        "train.max_epochs=100",
        "data.train_filter={navtrain}",
        "model.status_inputs=no_acceleration",
    ],
    **{
        f"ego_status_mlp_navtrain_e100_{short}": [
            "model=ego_status_mlp",
            "train.batch_size=32",
            "train.max_epochs=100",
            "data.train_filter={navtrain}",
            f"model.status_inputs={inputs}",
        ]
        for short, inputs in (
            ("no_lat_accel", "no_lateral_acceleration"),
            ("no_lon_accel", "no_longitudinal_acceleration"),
            ("no_command", "no_command"),
        )
    },
    "transfuser_ema_navtrain_no_accel": [
        "model=transfuser",
        "train.ema_decay=0.999",
        "data.train_filter={navtrain}",
        "model.status_inputs=no_acceleration",
    ],
}
KEEP_SKIP = ("checkpoints",)  # never archived by --keep: weights (large, and not needed once evaluated)
KEEP_MAX_BYTES = 4_000_000
# navtest (NC, DAC, TTC, C, EP, PDMS): ProDrive paper Tables 1 and 2; constant velocity and PDM-Closed from the NAVSIM
# paper; AD-MLP is the paper's ego-status MLP
PAPER = {
    "human": ("Human", (100.0, 100.0, 100.0, 99.9, 87.5, 94.8)),
    "constant_velocity": ("Constant velocity (NAVSIM)", (68.0, 57.8, 50.0, 100.0, 19.4, 20.6)),
    "ego_status_mlp": ("AD-MLP / EgoStatusMLP", (93.0, 77.3, 83.6, 100.0, 62.8, 65.6)),
    "ltf": ("LTF", (97.4, 92.8, 92.4, 100.0, 79.0, 83.8)),
    "transfuser": ("TransFuser", (97.7, 92.8, 92.8, 100.0, 79.2, 84.0)),
    "pdm_closed": ("PDM-Closed (NAVSIM, privileged)", (94.6, 99.8, 86.9, 99.9, 89.9, 89.1)),
    "prodrive": ("ProDrive", (98.0, 95.4, 93.7, 99.9, 80.7, 86.6)),
    "wo_wm": ("w/o WM", (94.9, 93.9, 90.8, 99.9, 79.5, 83.5)),
    "wo_et": ("w/o ET", (97.8, 94.3, 93.0, 99.9, 80.3, 85.5)),
    "wo_pg": ("w/o PG", (97.6, 94.9, 93.1, 99.9, 80.3, 85.8)),
}
TABLE1 = ("human", "constant_velocity", "ego_status_mlp", "ltf", "transfuser", "pdm_closed", "prodrive")
TABLE2 = ("wo_wm", "wo_et", "wo_pg", "prodrive")
NAVVAL = "synthetic_navval"  # curated validation: navtrain scenes of the held-out training logs
# deterministic: one evaluation each, no training (constant_turn_rate: the ego status extrapolated, a diagnostic)
BASELINES = ("constant_velocity", "constant_turn_rate", "human", "pdm_closed")
METRICS = (
    ("NC", "no_at_fault_collisions"),
    ("DAC", "drivable_area_compliance"),
    ("TTC", "time_to_collision_within_bound"),
    ("C", "comfort"),
    ("EP", "ego_progress"),
    ("PDMS", "score"),
)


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


def ci_cell(c) -> str:
    """A :class:`~prodrive.evaluation.compare.PairedCI` in PDMS points, starred when it excludes 0."""
    return f"{100 * c.mean:+.1f} [{100 * c.low:+.1f}, {100 * c.high:+.1f}]{'*' if c.excludes_zero else ''}"


def fail(msg: str) -> None:
    """Bad input: one line on stderr, exit status 2."""
    print(f"bench_learning: {msg}", file=sys.stderr)
    raise SystemExit(2)


def world_fingerprint(world: Path) -> str:
    import hashlib

    manifest = world / "world.json"
    if not manifest.is_file():
        fail(f"{manifest}: missing (not a generated world?)")
    return hashlib.sha256(manifest.read_bytes()).hexdigest()


def eval_done(eval_dir: Path, agent: str) -> bool:
    summary = eval_dir / f"{agent}.summary.json"
    return summary.is_file() and json.loads(summary.read_text()).get("complete", False)


class Study:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.exe = str(Path(sys.executable).with_name("prodrive"))
        self.out = Path(args.out)
        self.test_splits = args.test_splits.split(",")
        self.variants = args.variants.split(",")
        self.seeds = [int(s) for s in str(args.seeds).split(",")]
        for v in self.variants:
            if v.partition("@")[0] not in VARIANTS:
                fail(f"unknown variant {v!r}; known: {sorted(VARIANTS)}")
        if args.reference and args.reference not in self.variants + list(BASELINES):
            fail(f"--reference {args.reference!r} is not among the variants {self.variants}")
        self.keep = Path(args.keep) if args.keep else None
        self.has_navval = True  # False once write_navval finds no curated scene in the validation logs
        times_path = self.out / "times.json"
        self.times = json.loads(times_path.read_text()) if times_path.is_file() else {}

    # --- layout ----------------------------------------------------------------------------------------------------
    def run_dir(self, v: str, seed: int) -> Path:
        return self.out / "runs" / v / f"seed{seed}"

    def eval_dir(self, split: str, v: str, seed: int | None) -> Path:
        return self.out / "eval" / split / v / ("" if seed is None else f"seed{seed}")

    @staticmethod
    def agent_of(v: str) -> str:
        return VARIANTS[v.partition("@")[0]][0].split("=")[1]

    def cache_of(self, split: str) -> Path:  # the curated filters select scenes of the unfiltered splits
        return self.caches[
            "synthetic_train" if split in ("synthetic_train", "synthetic_navtrain") else "synthetic_test"
        ]

    def _time(self, key: str, seconds: float) -> None:
        from prodrive.data.atomic import atomic_write_text

        self.times[key] = seconds
        atomic_write_text(self.out / "times.json", json.dumps(self.times, indent=1) + "\n")

    # --- --keep: the durable part of the study, in the repository ----------------------------------------------------
    def restore(self) -> None:
        """Check DIR's world fingerprint, then copy every kept file OUT lacks (first call of a sitting)."""
        from prodrive.data.atomic import atomic_write_bytes, atomic_write_text

        sha = world_fingerprint(Path(self.args.world))
        stamp = self.keep / "world.json"
        if stamp.is_file():
            record = json.loads(stamp.read_text())
            kept = record["world_sha256"]
            if kept != sha:  # refused, or recorded and named in every table from now on
                if not self.args.world_regenerated:
                    fail(
                        f"{stamp}: the kept study ran on world.json sha256 {kept[:12]}, --world is {sha[:12]} (if it "
                        "is the same world regenerated, say why with --world-regenerated REASON)"
                    )
                units = sorted(
                    str(p.parent.relative_to(self.keep / "out" / "runs"))
                    for p in (self.keep / "out" / "runs").glob("*/seed*/train_summary.json")
                )
                record.setdefault("history", []).append(
                    {"world_sha256": kept, "units": units, "reason": self.args.world_regenerated, "cpu": cpu_model()}
                )
                record |= {"world": str(self.args.world), "world_sha256": sha}
                atomic_write_text(stamp, json.dumps(record, indent=1) + "\n")
        else:
            self.keep.mkdir(parents=True, exist_ok=True)
            atomic_write_text(stamp, json.dumps({"world": str(self.args.world), "world_sha256": sha}, indent=1) + "\n")
        n = 0
        for src in (self.keep / "out").rglob("*") if (self.keep / "out").is_dir() else []:
            dst = self.out / src.relative_to(self.keep / "out")
            packed = src.name.endswith(".jsonl.gz")  # the per-scene logs are kept gzipped
            if packed:
                dst = dst.with_suffix("")
            if src.is_file() and not dst.exists():
                dst.parent.mkdir(parents=True, exist_ok=True)
                if packed:
                    atomic_write_bytes(dst, gzip.decompress(src.read_bytes()))
                else:
                    shutil.copyfile(src, dst)
                n += 1
        if n:
            print(f"restored {n} files of finished units from {self.keep}")

    def unit_done(self, v: str, s: int | None) -> bool:
        agent = v if s is None else self.agent_of(v)
        return all(eval_done(self.eval_dir(sp, v, s), agent) for sp in self.test_splits)

    def archive(self) -> list[str]:
        """Copy the finished units' small files (no checkpoints; per-scene logs gzipped) into DIR/out; returns DIR's
        paths for git."""
        from prodrive.data.atomic import atomic_write_bytes

        units = [(b, None) for b in BASELINES] + [(v, s) for v in self.variants for s in self.seeds_of(v)]
        for v, s in units:
            if not self.unit_done(v, s):
                continue
            roots = [self.eval_dir(sp, v, s) for sp in self.eval_splits]
            if s is not None:
                roots += [self.run_dir(v, s), self.out / "bev_iou" / v]
            for root in roots:
                for src in root.rglob("*") if root.is_dir() else []:
                    rel = src.relative_to(self.out)
                    if not src.is_file() or KEEP_SKIP[0] in rel.parts or src.stat().st_size > KEEP_MAX_BYTES:
                        continue
                    dst = self.keep / "out" / rel
                    if src.suffix == ".jsonl":  # a finished evaluation's per-scene log: written once, gzipped
                        dst = dst.with_name(dst.name + ".gz")
                        if not dst.is_file():
                            dst.parent.mkdir(parents=True, exist_ok=True)
                            atomic_write_bytes(dst, gzip.compress(src.read_bytes(), mtime=0))
                    elif not dst.is_file() or dst.stat().st_size != src.stat().st_size:
                        dst.parent.mkdir(parents=True, exist_ok=True)
                        shutil.copyfile(src, dst)
        if (self.out / "times.json").is_file():
            (self.keep / "out").mkdir(parents=True, exist_ok=True)
            shutil.copyfile(self.out / "times.json", self.keep / "out" / "times.json")
        return [str(self.keep)]

    # --- steps -----------------------------------------------------------------------------------------------------
    def prepare(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        if self.keep:
            self.restore()
        self.caches = {}
        for split in ("synthetic_train", "synthetic_test"):
            own = Path(self.args.world) / "metric_cache" / split
            self.caches[split] = own if (own / "manifest.json").is_file() else self.out / f"mc_{split}"
            if self.caches[split] != own:  # cache-metrics resumes by itself
                cmd = [self.exe, "cache-metrics", "--data", self.args.world, "--split", split]
                self._time(
                    f"mc_{split}", parallel([cmd + ["--out", str(self.caches[split])]], [self.out / f"mc_{split}.log"])
                )
        from prodrive.data.loader import SceneLoader
        from prodrive.data.paths import data_paths
        from prodrive.data.scene_filter import load_scene_filter
        from prodrive.models.prodrive_config import prodrive_config
        from prodrive.training.feature_cache import FeatureBuilderConfig, build_feature_cache

        paths, yaml_path = data_paths(self.args.world, "synthetic_train")
        loader = SceneLoader(
            paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path), maps_root=paths.maps_root
        )
        if not self.args.evaluate_only:  # only training reads it; evaluation and eval-bev read the world
            t0 = time.perf_counter()  # resumes: finished scenes are skipped
            build_feature_cache(
                loader,
                self.out / "feature_cache",
                FeatureBuilderConfig.from_model(prodrive_config("small")),
                workers=self.args.workers,
            )
            self._time("feature_cache", time.perf_counter() - t0)
        self.write_navval(loader)
        if any(self.uses_anchors(v) for v in self.variants):
            self.build_anchor_table()

    @staticmethod
    def uses_anchors(v: str) -> bool:
        return "loss.sim_target=anchor" in VARIANTS[v.partition("@")[0]]

    def build_anchor_table(self) -> None:
        """``OUT/anchors_256.npy`` (k-means of the training futures) and ``OUT/anchor_table`` (their PDM sub-scores
        in every training scene) for the anchor-target variants; both steps resume."""
        if not self.anchors.is_file():
            cmd = [self.exe, "anchors", "--data", self.args.world, "--split", "synthetic_train"]
            cmd += ["--num-anchors", "256", "--out", str(self.anchors)]
            self._time("anchors", parallel([cmd], [self.out / "anchors.log"]))
        cmd = [self.exe, "anchor-scores", "--metric-cache", str(self.caches["synthetic_train"])]
        cmd += ["--anchors", str(self.anchors), "--out", str(self.anchor_table)]
        self._time("anchor_table", parallel([cmd], [self.out / "anchor_table.log"]))

    @property
    def anchors(self) -> Path:
        return self.out / "anchors_256.npy"

    @property
    def navtrain_filter(self) -> Path:
        """The world's curated training scenes (``{navtrain}`` in :data:`VARIANTS`; the source of synthetic_navval)."""
        return Path(self.args.world) / "scene_filters" / "synthetic_navtrain.yaml"

    @property
    def anchor_table(self) -> Path:
        return self.out / "anchor_table"

    def write_navval(self, loader) -> None:
        """``OUT/scene_filters/synthetic_navval.yaml``: the synthetic_navtrain tokens of the validation logs."""
        import dataclasses

        from prodrive.data.scene_filter import load_scene_filter, save_scene_filter
        from prodrive.training.config import DataConfig
        from prodrive.training.splits import split_logs

        _, val_tokens = split_logs(loader, DataConfig().val_fraction)
        navtrain = load_scene_filter(self.navtrain_filter)
        if navtrain.tokens is None:
            fail(f"{self.args.world}/scene_filters/synthetic_navtrain.yaml lists no tokens (an older world?)")
        curated = set(navtrain.tokens)
        tokens = tuple(t for t in val_tokens if t in curated)
        if not tokens:  # e.g. a test-only world (one training log: no validation logs) that trained units are run on
            self.has_navval = False
            print(f"{self.args.world}: no synthetic_navtrain scene in the validation logs: no {NAVVAL} evaluations")
            return
        wanted = set(tokens)
        logs = tuple(sorted(log for log, ts in loader.get_tokens_list_per_log().items() if wanted & set(ts)))
        self.navval = self.out / "scene_filters" / f"{NAVVAL}.yaml"
        save_scene_filter(self.navval, dataclasses.replace(navtrain, tokens=tokens, log_names=logs))

    def train_cmd(self, v: str, seed: int) -> list[str]:
        base, _, limit = v.partition("@")
        sizes = [f"data.limit_scenes={int(limit)}"] if limit else []
        # a variant's own train.* settings come last, so they override the harness's defaults below
        options = [o.replace("{navtrain}", str(self.navtrain_filter)) for o in VARIANTS[base]]
        model = [o for o in options if not o.startswith("train.")]
        train = [o for o in options if o.startswith("train.")]
        if self.uses_anchors(v):
            model += [f"data.anchors={self.anchors}", f"data.anchor_table={self.anchor_table}"]
        if self.agent_of(v) == "ego_status_mlp":
            over = model + sizes + ["train.lr=1e-3", "train.progress=false", f"train.seed={seed}"] + train
        else:
            over = (
                model
                + sizes
                + [
                    "model.preset=small",
                    f"data.metric_cache={self.caches['synthetic_train']}",
                    f"data.feature_cache={self.out / 'feature_cache'}",
                    f"train.lr={self.args.lr}",
                    f"train.lr_env={self.args.lr_env or self.args.lr}",
                    "train.batch_size=8",
                    "train.max_epochs=100",
                    f"train.max_time_minutes={self.args.minutes}",
                    "train.progress=false",
                    f"train.seed={seed}",
                ]
                + train
            )
        run = self.run_dir(v, seed)
        return [self.exe, "train", "--data", self.args.world, "--out", str(run), "--workers", "1", *over]

    def chunks(self, units: list[tuple[str, int]]) -> list[list[tuple[str, int]]]:
        """``--parallel`` units at a time: the trained ones first (at most evaluations left), then the ones still to
        train, in order, so no chunk trains fewer units than it could (a trained unit of a resumed study left a core
        idle for a whole budget)."""
        trained = [u for u in units if (self.run_dir(*u) / "train_summary.json").is_file()]
        pending = [u for u in units if u not in trained]
        n = self.args.parallel
        return [grp[i : i + n] for grp in (trained, pending) for i in range(0, len(grp), n)]

    def run_chunk(self, chunk: list[tuple[str, int]]) -> None:
        todo = [(v, s) for v, s in chunk if not (self.run_dir(v, s) / "train_summary.json").is_file()]
        if self.args.evaluate_only:
            chunk = [u for u in chunk if u not in todo]
        elif todo:
            cmds = [self.train_cmd(v, s) for v, s in todo]
            logs = [self.run_dir(v, s) / "train.log" for v, s in todo]
            self._time("train_" + "+".join(f"{v}/seed{s}" for v, s in todo), parallel(cmds, logs))
        for split in self.eval_splits:
            evals = []
            for v, s in chunk:
                d = self.eval_dir(split, v, s)
                ckpt = self.run_dir(v, s) / "checkpoints" / "last.ckpt"
                if not eval_done(d, self.agent_of(v)) and ckpt.is_file():  # a restored unit has no checkpoint
                    evals.append((d, self.eval_cmd(self.agent_of(v), split, d) + ["--checkpoint", str(ckpt)]))
            if evals:
                t = parallel([c for _, c in evals], [d.with_suffix(".log") for d, _ in evals])
                self._time(f"eval_{split}_" + "+".join(str(d) for d, _ in evals), t)
        bev = []
        for v, s in chunk:
            js = self.out / "bev_iou" / v / f"seed{s}.json"
            ckpt = self.run_dir(v, s) / "checkpoints" / "last.ckpt"
            bev_head = self.agent_of(v) in ("transfuser", "ltf", "prodrive") and not v.startswith("wo_wm")
            if bev_head and not js.is_file() and ckpt.is_file():
                cmd = [self.exe, "eval-bev", "--agent", self.agent_of(v), "--checkpoint", str(ckpt)]
                bev.append((js, cmd + ["--data", self.args.world, "--split", self.test_splits[0], "--out", str(js)]))
        if bev:
            self._time(
                "bev_iou_" + "+".join(str(j) for j, _ in bev),
                parallel([c for _, c in bev], [j.with_suffix(".log") for j, _ in bev]),
            )

    def eval_cmd(self, agent: str, split: str, out: Path) -> list[str]:
        data_split = "synthetic_train" if split == NAVVAL else split
        cmd = [self.exe, "eval", "--agent", agent, "--data", self.args.world, "--split", data_split]
        if split == NAVVAL:
            cmd += ["--scene-filter", str(self.navval)]
        return cmd + ["--metric-cache", str(self.cache_of(data_split)), "--out", str(out)]

    @property
    def eval_splits(self) -> list[str]:
        return self.test_splits + ([NAVVAL] if self.has_navval else [])

    def run_baselines(self) -> None:
        for split in self.eval_splits:
            todo = [b for b in BASELINES if not eval_done(self.eval_dir(split, b, None), b)]
            for i in range(0, len(todo), self.args.parallel):
                part = todo[i : i + self.args.parallel]
                dirs = [self.eval_dir(split, b, None) for b in part]
                t = parallel([self.eval_cmd(b, split, d) for b, d in zip(part, dirs)], [d / "eval.log" for d in dirs])
                self._time(f"eval_{split}_" + "+".join(part), t)

    def main(self) -> None:
        self.prepare()
        self.run_baselines()
        units = [(v, s) for s in self.seeds for v in self.variants]  # seed-major: every variant gets seed 0 first
        for part in self.chunks(units):
            self.run_chunk(part)
            if not self.args.evaluate_only:  # an evaluation-only pass reports (and commits) once, at the end
                self.report()
        print(self.report())

    # --- report ----------------------------------------------------------------------------------------------------
    def seeds_of(self, v: str) -> list[int]:
        """The planned seeds and every other seed OUT holds an evaluation of ``v`` for, ascending: a later sitting
        run with fewer ``--seeds`` (to add a variant) still reports, and commits, the seeds an earlier one finished."""
        runs = self.eval_dir(self.test_splits[0], v, None).glob("seed*")
        found = {int(d.name[4:]) for d in runs if d.name[4:].isdigit()}
        return sorted(set(self.seeds) | found)

    def rows(self) -> list[tuple[str, list[int | None]]]:
        """(row name, finished seeds) per variant with at least one complete evaluation on every test split, then
        the baselines (one deterministic run each)."""
        out = []
        for v in self.variants:
            done = [
                s
                for s in self.seeds_of(v)
                if all(eval_done(self.eval_dir(sp, v, s), self.agent_of(v)) for sp in self.test_splits)
            ]
            if done:
                out.append((v, done))
        out += [
            (b, [None]) for b in BASELINES if all(eval_done(self.eval_dir(sp, b, None), b) for sp in self.test_splits)
        ]
        return out

    def report(self) -> str:
        from prodrive.data.atomic import atomic_write_text
        from prodrive.evaluation.compare import mean_std, paired_bootstrap, read_scene_scores, seed_mean

        rows = self.rows()
        world = Path(self.args.world)  # the families and events of every unit, wherever its evaluation ran
        agent = lambda v: v if v in BASELINES else self.agent_of(v)  # noqa: E731
        results: dict[str, dict] = {}
        md: list[str] = [
            f"Study: `{' '.join(sys.argv)}` ({len(self.seeds)} seed(s) planned; the `seeds` column counts the finished"
            " ones). Mean +- std over seeds; CIs are paired bootstraps (10,000 resamples, whole logs unless said) of"
            " the seed-mean PDMS.",
            "",
        ]
        stamp = self.keep / "world.json" if self.keep else None
        for h in json.loads(stamp.read_text()).get("history", []) if stamp and stamp.is_file() else []:
            md += [
                f"World regenerated: the units {', '.join(h['units'])} (and the baselines) ran on world.json sha256 "
                f"{h['world_sha256'][:12]}, the later ones on the regenerated world ({h['reason']}; regenerated on "
                f"{h['cpu'] or 'an unnamed CPU'}).",
                "",
            ]
        for split in self.test_splits:
            summaries = {
                v: [json.loads((self.eval_dir(split, v, s) / f"{agent(v)}.summary.json").read_text()) for s in seeds]
                for v, seeds in rows
            }
            scenes = {
                v: seed_mean([read_scene_scores(self.eval_dir(split, v, s), agent(v), world) for s in seeds])
                for v, seeds in rows
            }
            fams = sorted({f for sc in scenes.values() for f in sc.families.values()})
            res = results[split] = {}
            lines = [f"### {split}", "", "| agent | seeds | " + " | ".join(m for m, _ in METRICS) + " | scenes |"]
            lines.append("|---|---|" + "---|" * (len(METRICS) + 1))
            for v, seeds in rows:
                ms = {m: mean_std([100 * s["metrics"][key] for s in summaries[v]]) for m, key in METRICS}
                fam = {
                    f: mean_std([100 * s["per_family"][f]["pdms"] for s in summaries[v] if f in s["per_family"]])
                    for f in fams
                    if any(f in s["per_family"] for s in summaries[v])
                }
                res[v] = {
                    "seeds": seeds,
                    "metrics": ms,
                    "per_family": fam,
                    "scenes": f"{summaries[v][0]['scored']}/{summaries[v][0]['expected']}",
                }
                cells = [f"{m:.1f} ± {sd:.1f}" if len(seeds) > 1 else f"{m:.1f}" for m, sd in ms.values()]
                lines.append(f"| {v} | {len(seeds)} | " + " | ".join(cells) + f" | {res[v]['scenes']} |")
            n_fam = {f: sum(1 for t, ff in next(iter(scenes.values())).families.items() if ff == f) for f in fams}
            lines += [
                "",
                "| agent | " + " | ".join(f"{f} ({n_fam[f]})" for f in fams) + " |",
                "|---|" + "---|" * len(fams),
            ]
            for v, _ in rows:
                fam = res[v]["per_family"]
                lines.append(f"| {v} | " + " | ".join(f"{fam[f][0]:.1f}" if f in fam else "-" for f in fams) + " |")
            lines += self.event_table(rows, scenes, res)
            ref = self.args.reference
            if ref and ref in scenes:
                logs = scenes[ref].logs
                n_logs = len(set(logs.values()))
                fam_logs = {f: len({logs[t] for t in scenes[ref].of_family(f)}) for f in fams}
                lines += [
                    "",
                    f"Paired bootstrap 95 % CI of {ref} minus each row (PDMS points; * = the CI excludes 0), resampling"
                    f" whole logs ({n_logs}; a log's scenes overlap in time and are not independent draws), and, in"
                    " the column `all, by scene`, scenes one by one; a family's interval rests on its few logs and is"
                    " rough:",
                    "",
                    "| vs | all | all, by scene | " + " | ".join(f"{f} ({fam_logs[f]} logs)" for f in fams) + " |",
                    "|---|---|---|" + "---|" * len(fams),
                ]
                for v, _ in rows:
                    if v == ref:
                        continue
                    a, b = scenes[ref], scenes[v]
                    cis = {
                        "all": paired_bootstrap(a.scores, b.scores, groups=logs),
                        "all_by_scene": paired_bootstrap(a.scores, b.scores),
                    }
                    cis.update({f: paired_bootstrap(a.of_family(f), b.of_family(f), groups=logs) for f in fams})
                    res[v]["ci_vs_reference"] = {k: vars(c) for k, c in cis.items()}
                    keys = ["all", "all_by_scene", *fams]
                    lines.append(f"| {v} | " + " | ".join(ci_cell(cis[k]) for k in keys) + " |")
            md += lines + [""]
        md += self.paper_tables(results[self.test_splits[0]])
        curves = self.val_curves(rows)
        gap_lines = self.generalisation(rows, curves, results)
        md += gap_lines
        bev_iou = self.bev_table(rows, md)
        world_model = self.world_model_table(rows, md)
        table = "\n".join(md)
        atomic_write_text(self.out / "learning.md", table + "\n")
        payload = {
            "args": vars(self.args),
            "times_s": self.times,
            "results": results,
            "val_curves": curves,
            "bev_iou": bev_iou,
            "world_model": world_model,
        }
        atomic_write_text(self.out / "learning.json", json.dumps(payload, indent=1) + "\n")
        self.plot(curves)
        if self.args.results:
            prefix = Path(self.args.results)
            prefix.parent.mkdir(parents=True, exist_ok=True)
            files = []
            for ext in ("json", "md", "png"):
                src = self.out / ("val_curves.png" if ext == "png" else f"learning.{ext}")
                if src.is_file():
                    shutil.copyfile(src, prefix.with_suffix(f".{ext}"))
                    files.append(str(prefix.with_suffix(f".{ext}")))
            if self.keep:
                files += self.archive()
            if self.args.commit and files:
                subprocess.run(["git", "add", *files], check=True)
                done = sum(len(set(s) & set(self.seeds)) for v, s in rows if v not in BASELINES)
                planned = len(self.variants) * len(self.seeds)
                msg = f"study {prefix.name}: {done} of {planned} planned (variant, seed) runs done"
                subprocess.run(["git", "commit", "-q", "-m", msg, "--", *files], check=False)
        return table

    @staticmethod
    def event_table(rows: list[tuple[str, list[int | None]]], scenes: dict, res: dict) -> list[str]:
        """PDMS per scripted event (the seed-mean per-scene PDMS over the scenes of the logs that carry it; a scene
        counts under each event of its log), most frequent event first; ``res[v]["per_event"]`` gets the numbers."""
        first = next(iter(scenes.values()))
        counts = Counter(e for evs in first.events.values() for e in evs)
        if not counts:
            return []
        events = sorted(counts, key=lambda e: (-counts[e], e))
        lines = [
            "",
            "PDMS per scripted event (a scene counts under each event of its log):",
            "",
            "| agent | " + " | ".join(f"{e} ({counts[e]})" for e in events) + " |",
            "|---|" + "---|" * len(events),
        ]
        for v, _ in rows:
            per = {}
            for e in events:
                sel = list(scenes[v].of_event(e).values())  # every row scored the same scenes: none is empty
                per[e] = 100 * sum(sel) / len(sel)
            res[v]["per_event"] = per
            lines.append(f"| {v} | " + " | ".join(f"{per[e]:.1f}" for e in events) + " |")
        return lines

    def paper_tables(self, res: dict) -> list[str]:
        """The paper's Table 1 (methods) and Table 2 (ablations) layout on the headline split: ours (mean over the
        finished seeds) with navtest's number in brackets."""
        split = self.test_splits[0]
        out = []
        for title, names in (("Table 1 (methods)", TABLE1), ("Table 2 (ablations)", TABLE2)):
            # a variant at the paper's Ego:Env learning-rate ratio (NAME_lr_env) or with the weight EMA (NAME_ema)
            # follows its study-rate row
            have = [x for v in names for x in (v, f"{v}_ema", f"{v}_lr_env") if x in res]
            if not have:
                continue
            out += [
                f"{title} in the paper's layout: {split}, ours (navtest in brackets); seeds = finished training seeds",
                "",
                "| method | seeds | " + " | ".join(m for m, _ in METRICS) + " |",
                "|---|---|" + "---|" * len(METRICS),
            ]
            for v in have:
                label, paper = PAPER[v.removesuffix("_lr_env").removesuffix("_ema")]
                label += ", Env lr / 10" if v.endswith("_lr_env") else ", weight EMA" if v.endswith("_ema") else ""
                ours = [res[v]["metrics"][m][0] for m, _ in METRICS]
                n = "-" if v in BASELINES else str(len(res[v]["seeds"]))
                cells = " | ".join(f"{o:.1f} ({q:.1f})" for o, q in zip(ours, paper))
                out.append(f"| {label} | {n} | {cells} |")
            out.append("")
        return out

    def val_curves(self, rows) -> dict[str, dict[str, list[list[float]]]]:
        """Per variant and seed: [train minutes, val PDMS] per validation epoch, from the run's CSV log."""
        curves: dict[str, dict[str, list[list[float]]]] = {}
        for v, seeds in rows:
            if v in BASELINES:
                continue
            for s in seeds:
                pts = []
                for metrics in sorted((self.run_dir(v, s) / "logs").glob("version_*/metrics.csv")):
                    with metrics.open() as f:
                        for r in csv.DictReader(f):
                            if r.get("val/pdms_selected") and r.get("val/train_minutes"):
                                pts.append([float(r["val/train_minutes"]), 100 * float(r["val/pdms_selected"])])
                if pts:
                    curves.setdefault(v, {})[f"seed{s}"] = sorted(pts)
        return curves

    def navval_pdms(self, v: str, seeds: list[int | None]) -> tuple[float | None, int]:
        """Mean PDMS over the seeds evaluated on the curated validation scenes, and the scene count (None, 0 if
        none)."""
        agent = v if v in BASELINES else self.agent_of(v)
        done = [self.eval_dir(NAVVAL, v, s) for s in seeds if eval_done(self.eval_dir(NAVVAL, v, s), agent)]
        if not done:
            return None, 0
        sums = [json.loads((d / f"{agent}.summary.json").read_text()) for d in done]
        return sum(100 * x["metrics"]["score"] for x in sums) / len(sums), sums[0]["scored"]

    def generalisation(self, rows, curves, results) -> list[str]:
        """Validation PDMS (held-out train logs: the last logged epoch on all their scenes, and the curated ones)
        beside test PDMS per variant."""
        lines = [
            "Generalisation: validation PDMS on the held-out train logs (`val all`: the last validation epoch of the"
            f" training log, all scenes; `val curated`: `{NAVVAL}`, their synthetic_navtrain scenes, evaluated like"
            " the test splits) against test PDMS (mean over seeds):",
            "",
            "| agent | val all | val curated | "
            + " | ".join(f"{sp} PDMS" for sp in self.test_splits)
            + " | gap (val curated - first test) |",
            "|---|---|---|" + "---|" * (len(self.test_splits) + 1),
        ]
        fmt = lambda x: "-" if x is None else f"{x:.1f}"  # noqa: E731
        for v, seeds in rows:
            val = sum(c[-1][1] for c in curves[v].values()) / len(curves[v]) if v in curves else None
            cur, n = self.navval_pdms(v, seeds)
            tests = [results[sp][v]["metrics"]["PDMS"][0] for sp in self.test_splits]
            for sp in self.test_splits:
                results[sp][v]["val_pdms"] = val
                results[sp][v]["val_curated_pdms"] = cur
                results[sp][v]["val_curated_scenes"] = n
            gap = "-" if cur is None else f"{cur - tests[0]:+.1f}"
            lines.append(f"| {v} | {fmt(val)} | {fmt(cur)} | " + " | ".join(f"{t:.1f}" for t in tests) + f" | {gap} |")
        return lines + [""]

    def bev_table(self, rows, md: list[str]) -> dict:
        from prodrive.maps.raster import BEV_CLASSES

        out = {}
        for v, seeds in rows:
            runs = [self.out / "bev_iou" / v / f"seed{s}.json" for s in seeds]
            runs = [json.loads(p.read_text()) for p in runs if p.is_file()]
            if runs:
                out[v] = {
                    "seeds": len(runs),
                    "per_class": {c: sum(r["per_class"][c] for r in runs) / len(runs) for c in BEV_CLASSES[1:]},
                    "mean_iou": sum(r["mean_iou"] for r in runs) / len(runs),
                }
        if out:
            md += [
                f"BEV IoU on {self.test_splits[0]} (argmax of the BEV head vs the 7-class target, mean over seeds):",
                "",
                "| agent | " + " | ".join(BEV_CLASSES[1:]) + " | mean |",
                "|---|" + "---|" * len(BEV_CLASSES),
            ]
            for v, r in out.items():
                md.append(
                    f"| {v} | "
                    + " | ".join(f"{100 * r['per_class'][c]:.1f}" for c in BEV_CLASSES[1:])
                    + f" | {100 * r['mean_iou']:.1f} |"
                )
            md.append("")
        return out

    def world_model_table(self, rows, md: list[str]) -> dict:
        """The reranking diagnostics of ``prodrive eval`` (its summary's ``world_model``) on the headline split, mean
        over seeds, for the variants whose agent reports them."""
        keys = (
            ("R rank corr", "wm_rank_corr", 1.0),
            ("WM choice", "pdms_world_model_choice", 100.0),
            ("ego-scorer choice", "pdms_ego_scorer_choice", 100.0),
            ("best of K", "pdms_best_of_k", 100.0),
            ("random", "pdms_random_proposal", 100.0),
        )
        split, out = self.test_splits[0], {}
        for v, seeds in rows:
            if v in BASELINES:
                continue
            agent = self.agent_of(v)
            sums = [self.eval_dir(split, v, s) / f"{agent}.summary.json" for s in seeds]
            wms = [json.loads(p.read_text()).get("world_model") for p in sums if p.is_file()]
            wms = [w for w in wms if w]
            if wms:
                out[v] = {k: sum(w[k] for w in wms) / len(wms) for _, k, _ in keys} | {"seeds": len(wms)}
        if out:
            md += [
                f"Reranking on {split} (mean over seeds; PDMS of the proposal each rule picks, R = the world model's"
                " reward):",
                "",
                "| agent | seeds | " + " | ".join(n for n, _, _ in keys) + " |",
                "|---|---|" + "---|" * len(keys),
            ]
            for v, r in out.items():
                cells = " | ".join(f"{f * r[k]:.2f}" if f == 1.0 else f"{f * r[k]:.1f}" for _, k, f in keys)
                md.append(f"| {v} | {r['seeds']} | {cells} |")
            md.append("")
        return out

    def plot(self, curves) -> None:
        if not curves:
            return
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4.5))
        for i, (v, per_seed) in enumerate(sorted(curves.items())):
            for j, (_, pts) in enumerate(sorted(per_seed.items())):
                style = ("-", "--", ":", "-.")[j % 4]  # one colour per variant, one line style per seed
                ax.plot(*zip(*pts), color=f"C{i}", ls=style, alpha=0.8, label=v if j == 0 else None, marker=".")
        ax.set_xlabel("training wall time [min] (one core)")
        ax.set_ylabel("validation PDMS (held-out train logs)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        tmp = self.out / "val_curves.tmp.png"
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        tmp.replace(self.out / "val_curves.png")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--minutes", type=float, default=12.0)
    ap.add_argument("--variants", default="prodrive,wo_wm,wo_et,wo_pg,transfuser")
    ap.add_argument("--seeds", default="0", help="comma-separated training seeds (train.seed)")
    ap.add_argument("--reference", default="", help="the row every other row is compared with (paired bootstrap)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--lr", default="1e-3")
    ap.add_argument(
        "--lr-env",
        default="",
        help="Environment Module learning rate (default: --lr, as the seeded study ran; the paper's ratio: --lr / 10)",
    )
    ap.add_argument("--parallel", type=int, default=2, help="trainings run side by side (1 torch thread each)")
    ap.add_argument(
        "--test-splits", default="synthetic_navtest,synthetic_test", help="evaluation splits, headline first"
    )
    ap.add_argument("--results", default="", help="also copy the tables to PREFIX.{json,md,png} after every chunk")
    ap.add_argument("--commit", action="store_true", help="git-commit the --results files after every chunk")
    ap.add_argument("--keep", default="", help="a repository folder that holds the finished units across sittings")
    ap.add_argument(
        "--world-regenerated",
        default="",
        metavar="REASON",
        help="accept a --world whose world.json differs from the kept study's (the same world regenerated): the kept "
        "units stay, the change and REASON are recorded in DIR/world.json and named in the tables",
    )
    ap.add_argument(
        "--evaluate-only", action="store_true", help="train nothing: evaluate the trained units, rebuild the tables"
    )
    args = ap.parse_args()
    if args.commit and not args.results:
        fail("--commit needs --results PREFIX")
    if args.keep and not args.results:
        fail("--keep needs --results PREFIX (the tables are rebuilt and archived together)")
    Study(args).main()


if __name__ == "__main__":
    main()
