"""``prodrive eval``: run an agent over a split, score every scene, account for every scene.

Outputs in ``out_dir``: ``<agent>.jsonl`` (one line per scene, the resume log), ``<agent>.csv`` with navsim's
columns plus the ``average`` row, and ``<agent>.summary.json`` (expected / scored / failed / missing counts, mode,
versions, cache hash, per-family PDMS). Missing or failed scenes make the run fail unless ``allow_partial``.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from prodrive import __version__
from prodrive.agents.base import AbstractAgent
from prodrive.data.atomic import atomic_write_text
from prodrive.data.loader import SceneLoader
from prodrive.data.paths import DataPaths
from prodrive.data.scene_filter import SceneFilter
from prodrive.errors import ProdriveError
from prodrive.evaluation.cache import cache_file, failed_row
from prodrive.evaluation.compare import log_families
from prodrive.scoring import PDMScorerConfig, SceneBatch, score_proposals
from prodrive.scoring.cache_io import load_manifest, read_verified
from prodrive.scoring.interchange import scene_from_interchange
from prodrive.scoring.score import RESULT_FIELDS
from prodrive.training.diagnostics import reranking

CSV_COLUMNS = (
    "token",
    "valid",
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "ego_progress",
    "time_to_collision_within_bound",
    "comfort",
    "driving_direction_compliance",
    "score",
)


class EvaluationIncompleteError(ProdriveError):
    """Some scenes were missing or failed and ``allow_partial`` was not given."""


@dataclass(frozen=True)
class EvalJob:
    paths: DataPaths
    scene_filter: SceneFilter
    cache_dir: Path
    out_dir: Path
    allow_partial: bool = False
    batch_size: int = 32
    verify_cache: bool = True  # check every cache file against the manifest's SHA-256 (--no-verify turns it off)


def _check(traj) -> np.ndarray:
    poses = np.asarray(traj.poses, dtype=np.float64)
    if poses.shape != (8, 3):
        raise ValueError(f"trajectory must be 8 x 3 (x, y, heading), got {poses.shape}")
    if not np.isfinite(poses).all():
        raise ValueError("trajectory contains NaN or inf")
    return poses


def evaluate_agent(
    agent: AbstractAgent, job: EvalJob, config: PDMScorerConfig = PDMScorerConfig(), progress: bool = True
) -> dict:
    """Evaluate ``agent``; returns the summary (also written). Raises :class:`EvaluationIncompleteError` at the end
    (after writing everything) when scenes are missing or failed and ``job.allow_partial`` is False."""
    return evaluate_agents([agent], job, config, progress)[0]


class StaleResultsError(ProdriveError):
    """A resume log holds rows scored against metric caches other than the ones the run reads now."""


def _resume_log(path: Path, digests: dict[str, str]) -> dict[str, dict]:
    """The rows of ``path`` by token; refuses rows scored against another version of their scene's cache file.

    Every row records ``metric_cache_sha256``, the digest of the cache file it was scored against (rows written
    before it was recorded carry none and are kept). A world regenerated with the same tokens, or caches rebuilt,
    would otherwise mix old rows into the new averages.
    """
    done: dict[str, dict] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["token"]] = row
    stale = [t for t, r in done.items() if r.get("metric_cache_sha256", digests.get(t)) != digests.get(t)]
    if stale:
        raise StaleResultsError(
            f"{path}: {len(stale)} scene(s) (e.g. {stale[0]}) were scored against other metric caches than the run "
            "reads now (the world or its caches changed); evaluate into a fresh output folder or delete the file"
        )
    return done


def evaluate_agents(
    agents: list[AbstractAgent], job: EvalJob, config: PDMScorerConfig = PDMScorerConfig(), progress: bool = True
) -> list[dict]:
    """Evaluate several agents in one pass over the scenes (how curation scores the human and constant velocity).

    Each scene's metric cache is read, verified and turned into a scoring scene once, and the scene and agent input
    are loaded once, for every agent that has not scored it yet; each agent keeps its own resume log and outputs,
    exactly those :func:`evaluate_agent` writes (its trajectories are scored in their own batch, as alone). The
    agents must want the same sensors and map. Returns the summaries in ``agents``' order; raises
    :class:`EvaluationIncompleteError` after writing everything when one is incomplete and ``job.allow_partial`` is
    False.
    """
    if not agents:
        return []
    first = agents[0]
    for a in agents[1:]:
        if a.get_sensor_config() != first.get_sensor_config() or a.requires_map != first.requires_map:
            raise ValueError(f"{a.name()} and {first.name()} want different sensors or maps: evaluate them apart")
    names = [a.name() for a in agents]
    if len(set(names)) != len(names):
        raise ValueError(f"agent names must differ: {names}")
    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log_paths = [out / f"{n}.jsonl" for n in names]
    manifest = load_manifest(job.cache_dir, require_complete=False)
    cache_hash = manifest.get("hash")
    digests: dict[str, str] = manifest.get("files", {})
    done = [_resume_log(p, digests) for p in log_paths]
    for a in agents:
        a.initialize()
    loader = SceneLoader(
        job.paths.navsim_logs,
        job.paths.sensor_blobs,
        job.scene_filter,
        first.get_sensor_config(),
        maps_root=job.paths.maps_root if any(a.requires_map for a in agents) else None,
    )
    tokens = loader.tokens
    per_log = {tok: log for log, toks in loader.get_tokens_list_per_log().items() for tok in toks}
    todo = [t for t in tokens if any(t not in d for d in done)]
    bar = tqdm(
        total=len(tokens),
        initial=len(tokens) - len(todo),
        desc=f"eval {' + '.join(names)}",
        unit="scene",
        disable=not progress,
    )
    t0 = time.perf_counter()
    files = [open(p, "a") for p in log_paths]
    try:
        for start in range(0, len(todo), job.batch_size):
            chunk = todo[start : start + job.batch_size]
            ready: list[list[tuple]] = [[] for _ in agents]
            rows: list[list[dict]] = [[] for _ in agents]
            for tok in chunk:
                log = per_log[tok]
                need = [i for i, d in enumerate(done) if tok not in d]
                path = cache_file(job.cache_dir, log, tok)
                if not path.is_file():
                    for i in need:
                        rows[i].append(
                            {"token": tok, "log_name": log, "status": "missing", "error": f"no metric cache {path}"}
                        )
                    continue
                block = read_verified(job.cache_dir, manifest, log, tok, job.verify_cache)  # a changed file stops it
                try:
                    scene = loader.get_scene_from_token(tok) if any(agents[i].requires_scene for i in need) else None
                    agent_input = loader.get_agent_input_from_token(tok)
                    scoring_scene = scene_from_interchange(block, str(path))
                except Exception as e:
                    for i in need:
                        rows[i].append(failed_row(tok, log, e, traceback_limit=2) | _digest(digests, tok))
                    continue
                for i in need:
                    agent = agents[i]
                    try:
                        traj = agent.compute_trajectory(
                            agent_input,
                            scene if agent.requires_scene else None,
                            block if agent.requires_metric_cache else None,
                        )
                        ready[i].append((tok, log, _check(traj), scoring_scene, agent.proposal_outputs()))
                    except Exception as e:
                        rows[i].append(failed_row(tok, log, e, traceback_limit=2) | _digest(digests, tok))
            for i in range(len(agents)):
                if ready[i]:
                    props = torch.tensor(np.stack([r[2] for r in ready[i]]))[:, None]  # (B, 1, 8, 3)
                    res = score_proposals(props, SceneBatch.collate([r[3] for r in ready[i]]), config)
                    diag = _world_model_diagnostics(ready[i], config)
                    for b, (tok, log, poses, _, _) in enumerate(ready[i]):
                        rows[i].append(
                            {
                                "token": tok,
                                "log_name": log,
                                "status": "ok",
                                **res.result(b, 0),
                                **diag[b],
                                "trajectory": poses.tolist(),
                                **_digest(digests, tok),
                            }
                        )
                for r in rows[i]:
                    files[i].write(json.dumps(r) + "\n")
                    done[i][r["token"]] = r
                files[i].flush()
            bar.update(len(chunk))
    finally:
        for f in files:
            f.close()
        bar.close()
    seconds = time.perf_counter() - t0
    summaries, errors = [], []
    for name, d in zip(names, done):
        try:
            rows = [d[t] for t in tokens if t in d]
            summaries.append(_write_outputs(name, job, rows, tokens, config, cache_hash, seconds))
        except EvaluationIncompleteError as e:
            errors.append(str(e))
    if errors:
        raise EvaluationIncompleteError("; ".join(errors))
    return summaries


def _digest(digests: dict[str, str], token: str) -> dict[str, str]:
    """The row field naming the cache file a scene was scored against (see :func:`_resume_log`)."""
    return {"metric_cache_sha256": digests[token]} if token in digests else {}


def _world_model_diagnostics(ready: list[tuple], config: PDMScorerConfig) -> list[dict]:
    """Per scene: all K proposals of an agent that ranks them, scored exactly, and how its rankings compare."""
    out: list[dict] = [{} for _ in ready]
    have = [i for i, r in enumerate(ready) if r[4] is not None]
    if not have:
        return out
    props = torch.tensor(np.stack([ready[i][4]["proposals"] for i in have]))  # (b, K, 8, 3)
    pdms = score_proposals(props, SceneBatch.collate([ready[i][3] for i in have]), config).score  # (b, K)
    rr = reranking(
        torch.tensor(np.stack([ready[i][4]["reward"] for i in have])),
        torch.tensor(np.stack([ready[i][4]["ego_score"] for i in have])),
        pdms,
    )
    for j, i in enumerate(have):
        out[i] = {f"wm/{k}": float(v[j]) for k, v in rr.items()}
    return out


def _world_model_summary(ok: list[dict]) -> dict | None:
    rows = [r for r in ok if "wm/wm_rank_corr" in r]
    if not rows:
        return None
    keys = sorted(k for k in rows[0] if k.startswith("wm/"))
    res = {k[3:]: float(np.nanmean([r[k] for r in rows])) for k in keys}
    res["rerank_gain"] = res["pdms_world_model_choice"] - res["pdms_ego_scorer_choice"]
    res["scenes"] = len(rows)
    res["scenes_with_rank_corr"] = int(sum(not np.isnan(r["wm/wm_rank_corr"]) for r in rows))
    return res


def evaluate_subset(
    agent: AbstractAgent,
    full_out: Path,
    job: EvalJob,
    config: PDMScorerConfig = PDMScorerConfig(),
    progress: bool = True,
) -> dict:
    """Evaluate ``agent`` on ``job``'s filter, reusing the per-scene rows of an evaluation of a superset in
    ``full_out``.

    The rows of the scenes ``job`` selects are copied into ``job.out_dir``'s resume log and :func:`evaluate_agent`
    runs on it: scenes the superset lacks are computed, nothing is averaged over a partial set. This is how a curated
    split (synthetic_navtest) is scored from the unfiltered evaluation without driving the agent twice.
    """
    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    src = Path(full_out) / f"{agent.name()}.jsonl"
    wanted = set(job.scene_filter.tokens or ())
    if src.is_file() and wanted:
        rows = [line for line in src.read_text().splitlines() if line.strip() and json.loads(line)["token"] in wanted]
        ok = [r for r in rows if json.loads(r)["status"] == "ok"]
        atomic_write_text(out / f"{agent.name()}.jsonl", "".join(r + "\n" for r in ok))
    return evaluate_agent(agent, job, config, progress)


def _write_outputs(
    name: str, job: EvalJob, rows: list[dict], tokens: list[str], config, cache_hash, seconds: float
) -> dict:
    out = Path(job.out_dir)
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] == "failed"]
    missing = [r for r in rows if r["status"] == "missing"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(("",) + CSV_COLUMNS)
    for i, r in enumerate(rows):
        vals = [r.get(f, "") if r["status"] == "ok" else "" for f in CSV_COLUMNS[2:]]
        w.writerow([i, r["token"], r["status"] == "ok", *vals])
    means = {f: float(np.mean([r[f] for r in ok])) if ok else float("nan") for f in RESULT_FIELDS}
    w.writerow([len(rows), "average", not failed and not missing] + [means[f] for f in CSV_COLUMNS[2:]])
    atomic_write_text(out / f"{name}.csv", buf.getvalue())
    fam = log_families(job.paths.data_root)
    by_family: dict[str, list[float]] = defaultdict(list)
    for r in ok:
        by_family[fam.get(r["log_name"], "all")].append(r["score"])
    summary = {
        "agent": name,
        "prodrive_version": __version__,
        "mode": config.mode.value,
        "lstsq_solver": config.lstsq_solver,
        "data_root": str(job.paths.data_root),
        "data_split": job.paths.data_split,
        "metric_cache": str(job.cache_dir),
        "metric_cache_hash": cache_hash,
        "metric_cache_verified": job.verify_cache,
        "expected": len(tokens),
        "scored": len(ok),
        "failed": len(failed),
        "missing": len(missing),
        "complete": not failed and not missing and len(ok) == len(tokens),
        "allow_partial": job.allow_partial,
        "seconds": seconds,
        "metrics": means,
        "pdms": means["score"],
        "per_family": {k: {"scenes": len(v), "pdms": float(np.mean(v))} for k, v in sorted(by_family.items())},
        "world_model": _world_model_summary(ok),
        "failures": [{"token": r["token"], "status": r["status"], "error": r.get("error")} for r in failed + missing][
            :200
        ],
    }
    atomic_write_text(out / f"{name}.summary.json", json.dumps(summary, indent=1) + "\n")
    if not summary["complete"]:
        msg = (
            f"{name}: {len(failed)} failed and {len(missing)} missing of {len(tokens)} scenes "
            f"(PDMS over the {len(ok)} scored scenes: {means['score']:.4f}); see {out / f'{name}.summary.json'}"
        )
        if not job.allow_partial:
            raise EvaluationIncompleteError(msg + " -- pass --allow-partial to accept a partial evaluation")
        print(f"WARNING: PARTIAL EVALUATION. {msg}")
    return summary


def format_table(summaries: list[dict]) -> str:
    """The paper's Table 1 columns: NC, DAC, TTC, C, EP, PDMS (x100), one row per agent."""
    lines = [f"{'agent':<20} {'NC':>6} {'DAC':>6} {'TTC':>6} {'C':>6} {'EP':>6} {'PDMS':>6} {'scenes':>7}"]
    for s in summaries:
        m = s["metrics"]
        lines.append(
            f"{s['agent']:<20} {100 * m['no_at_fault_collisions']:6.1f} {100 * m['drivable_area_compliance']:6.1f} "
            f"{100 * m['time_to_collision_within_bound']:6.1f} {100 * m['comfort']:6.1f} "
            f"{100 * m['ego_progress']:6.1f} "
            f"{100 * m['score']:6.1f} {s['scored']:>4}/{s['expected']}"
        )
    return "\n".join(lines)
