"""A benchmark world: the expert checked by the exact scorer at generation time, and curated splits as NAVSIM's.

Two steps turn a generated world into a benchmark (docs/world.md):

1. **Expert repair** (:func:`judge_expert`, run inside the generator's workers): every scene of a freshly simulated log
   is metric-cached in memory and the logged human trajectory is scored with the navsim-mode scorer. A log whose human
   is faulted on any scene (no at-fault collision < 1, drivable area < 1, TTC < 1) is re-simulated with new traffic
   (the generator's next attempt); the attempt with the fewest faulted scenes is kept, and world.json records per log
   what was repaired and what, if anything, is left.
2. **Curation** (:func:`curate_world`, NAVSIM's navtrain / navtest recipe): the metric caches of both splits are built
   from the written files (``<world>/metric_cache/<split>``), the human and the constant-velocity agent are evaluated
   on every scene (in one pass), and two scene filters with explicit tokens are written: ``synthetic_navtrain`` (from
   ``synthetic_train``) and ``synthetic_navtest`` (from ``synthetic_test``) keep the scenes where constant velocity
   scores at most ``threshold`` (the ego history cannot simply be extrapolated) and the human at least ``threshold``.
   The unfiltered splits stay.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from prodrive.agents.baselines import ConstantVelocityAgent, HumanAgent
from prodrive.data.atomic import atomic_write_text
from prodrive.data.loader import scene_from_frames, scene_windows
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import SceneFilter, load_scene_filter, save_scene_filter
from prodrive.datatypes.sensors import SensorConfig
from prodrive.evaluation.cache import BATCH_SCENES, CacheJob, cache_metrics
from prodrive.evaluation.evaluate import EvalJob, evaluate_agents
from prodrive.scoring import PDMScorerConfig, SceneBatch, score_proposals
from prodrive.scoring.metric_cache import build_metric_caches
from prodrive.scoring.navsim_inputs import metric_cache_inputs
from prodrive.world.config import WorldConfig
from prodrive.world.generator import SYNTHETIC_SPLITS, generate_world

#: synthetic split -> its curated scene filter
CURATED_SPLITS: dict[str, str] = {"synthetic_train": "synthetic_navtrain", "synthetic_test": "synthetic_navtest"}
FAULT_FIELDS = ("no_at_fault_collisions", "drivable_area_compliance", "time_to_collision_within_bound")


@dataclass(frozen=True)
class ExpertVerdict:
    """The scorer's view of one simulated log's human: faulted scenes (token -> failed fields) and per-scene PDMS."""

    faults: dict[str, list[str]]
    human_pdms: dict[str, float]
    #: faulted scene token -> tokens of the objects its first at-fault collision and first TTC violation involve
    partners: dict[str, list[str]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.faults

    def to_dict(self) -> dict:
        return {
            "faulted_scenes": len(self.faults),
            "faults": self.faults,
            "human_pdms_min": min(self.human_pdms.values(), default=float("nan")),
        }


def curated_tokens(human: dict[str, dict], cv: dict[str, dict], threshold: float) -> list[str]:
    """The curation rule (NAVSIM's navtrain / navtest curation, docs/world.md) over token -> evaluation row dicts
    (every scene the human scored must be in ``cv``): keep the scenes constant velocity does not solve (PDMS <=
    threshold) and the human passes (PDMS >= threshold)."""
    return [t for t in human if human[t]["score"] >= threshold and cv[t]["score"] <= threshold]


def judge_expert(
    frames: list[dict], map_api, scene_filter: SceneFilter = SceneFilter(frame_interval=1)
) -> ExpertVerdict:
    """Score the logged human on every scene of ``frames`` (in memory, navsim mode); see the module docstring."""
    torch.set_num_threads(1)
    human = HumanAgent()
    tokens, inputs, trajs = [], [], []
    for token, window in scene_windows(frames, scene_filter, "<generated log>"):
        scene = scene_from_frames(
            window,
            Path("."),
            scene_filter.num_history_frames,
            scene_filter.num_future_frames,
            SensorConfig.build_no_sensors(),
            map_api,
        )
        tokens.append(token)
        inputs.append(metric_cache_inputs(scene))
        trajs.append(np.asarray(human.compute_trajectory(None, scene).poses, dtype=np.float64))
    faults: dict[str, list[str]] = {}
    pdms: dict[str, float] = {}
    partners: dict[str, list[str]] = {}
    for start in range(0, len(tokens), BATCH_SCENES):  # each batch's caches built, then scored, in one call each
        sl = slice(start, start + BATCH_SCENES)
        scenes = [scoring_scene for scoring_scene, _ in build_metric_caches(inputs[sl])]
        res = score_proposals(torch.tensor(np.stack(trajs[sl]))[:, None], SceneBatch.collate(scenes), PDMScorerConfig())
        for b, tok in enumerate(tokens[sl]):
            r = res.result(b, 0)
            pdms[tok] = r["score"]
            bad = [f for f in FAULT_FIELDS if r[f] < 1.0]
            if bad:
                faults[tok] = bad
                objs = {int(res.collision_agent_idx[b, 0]), int(res.ttc_agent_idx[b, 0])} - {-1}
                partners[tok] = sorted(scenes[b].obs_tokens[i] for i in objs)
    return ExpertVerdict(faults, pdms, partners)


def expert_judge(frames: list[dict], map_api) -> dict:
    """The generator's judge hook: ``{"ok": bool, "score": faulted scene count, **details}``."""
    v = judge_expert(frames, map_api)
    return {"ok": v.ok, "score": len(v.faults), **v.to_dict(), "partners": v.partners}


def curate_world(world: Path, threshold: float = 0.8, workers: int | None = None, progress: bool = True) -> dict:
    """Metric-cache both splits, evaluate human and constant velocity, write the curated scene filters.

    Returns the ``curation`` section that is also merged into ``world.json``.
    """
    world = Path(world)
    section: dict = {
        "threshold": threshold,
        "rule": "keep scenes with constant-velocity PDMS <= threshold and human PDMS >= threshold",
        "splits": {},
    }
    for split, curated in CURATED_SPLITS.items():
        paths, yaml_path = data_paths(world, split)
        sf = load_scene_filter(yaml_path)
        cache = world / "metric_cache" / split
        cm = cache_metrics(CacheJob(paths, sf, cache), workers=workers, progress=progress)
        if cm["counts"]["failed"]:
            raise RuntimeError(
                f"metric caching failed for {cm['counts']['failed']} scenes of {split}: {cm['failed'][:3]}"
            )
        scores = {}
        agents = (HumanAgent(), ConstantVelocityAgent())  # one pass over the scenes for both
        evaluate_agents(list(agents), EvalJob(paths, sf, cache, world / "curation" / split), progress=progress)
        for agent in agents:
            rows = [
                json.loads(line)
                for line in (world / "curation" / split / f"{agent.name()}.jsonl").read_text().splitlines()
            ]
            scores[agent.name()] = {r["token"]: r for r in rows if r["status"] == "ok"}
        human, cv = scores["human"], scores["constant_velocity"]
        keep = curated_tokens(human, cv, threshold)
        logs = sorted({human[t]["log_name"] for t in keep})
        save_scene_filter(
            world / "scene_filters" / f"{curated}.yaml",
            SceneFilter(frame_interval=1, log_names=tuple(logs), tokens=tuple(sorted(keep))),
        )
        n = len(human)
        section["splits"][curated] = {
            "from": split,
            "data_split": SYNTHETIC_SPLITS[split],
            "scene_filter": f"scene_filters/{curated}.yaml",
            "num_scenes": len(keep),
            "of": n,
            "num_logs": len(logs),
            "dropped_cv_solves": sum(cv[t]["score"] > threshold for t in human),
            "dropped_human_fails": sum(human[t]["score"] < threshold for t in human),
            "human_faults_unfiltered": {f: sum(human[t][f] < 1.0 for t in human) for f in FAULT_FIELDS},
        }
    manifest_path = world / "world.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["curation"] = section
    for curated, info in section["splits"].items():
        manifest["splits"][curated] = {k: info[k] for k in ("data_split", "scene_filter", "num_scenes", "num_logs")}
    atomic_write_text(manifest_path, json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n")
    return section


def generate_benchmark_world(
    cfg: WorldConfig,
    out: str | Path,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    threshold: float = 0.8,
) -> dict:
    """``prodrive world``: generate with expert repair, then curate; returns world.json's content."""
    generate_world(cfg, out, seed=seed, workers=workers, progress=progress, judge=expert_judge)
    curate_world(Path(out), threshold=threshold, workers=workers, progress=progress)
    return json.loads((Path(out) / "world.json").read_text())
