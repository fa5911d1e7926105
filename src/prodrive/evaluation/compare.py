"""Comparing evaluated agents over seeds: mean +- std per metric and paired per-scene bootstrap CIs.

A study evaluates each (agent, seed) with ``prodrive eval``; :func:`read_scene_scores` reads one run back (complete
runs only: a comparison never averages over a silently partial set), :func:`seed_mean` averages an agent's seeds
scene by scene, and :func:`paired_bootstrap` gives the CI of the mean per-scene difference of two agents on the same
scenes (the percentile interval), resampling scenes with replacement or, with ``groups``, whole logs: a log's scenes
start 0.5 s apart and share most of their 4-s horizons, so they are not independent draws, and a world's test split
has few logs (docs/benchmarks.md, "Seeded study": "Scenes of one log are not independent").
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from prodrive.errors import DataFormatError


@dataclass(frozen=True)
class SceneScores:
    """One agent's PDMS per scene (token -> score in [0, 1]), each scene's scenario family and the events of its log
    (a generated world's tags; empty for real data) and its log's name (the cluster of a log-level bootstrap)."""

    scores: dict[str, float]
    families: dict[str, str]
    events: dict[str, tuple[str, ...]] = field(default_factory=dict)
    logs: dict[str, str] = field(default_factory=dict)

    def of_family(self, family: str) -> dict[str, float]:
        return {t: s for t, s in self.scores.items() if self.families.get(t) == family}

    def of_event(self, event: str) -> dict[str, float]:
        """The scenes whose log carries ``event`` (a scene counts under each event of its log)."""
        return {t: s for t, s in self.scores.items() if event in self.events.get(t, ())}


@dataclass(frozen=True)
class PairedCI:
    """Mean of (a - b) over the shared scenes and its bootstrap interval (PDMS units: [0, 1]); ``groups`` is the
    number of logs resampled (0: scenes were resampled one by one)."""

    mean: float
    low: float
    high: float
    scenes: int
    groups: int = 0

    @property
    def excludes_zero(self) -> bool:
        return self.low > 0.0 or self.high < 0.0


def _world_logs(data_root: str | Path) -> dict[str, dict]:
    """The ``logs`` table of a generated world's ``world.json`` (empty for real data)."""
    manifest = Path(data_root) / "world.json"
    if not manifest.is_file():
        return {}
    return json.loads(manifest.read_text()).get("logs", {})


def log_families(data_root: str | Path) -> dict[str, str]:
    """Log name -> scenario family from a generated world's ``world.json`` (empty for real data)."""
    return {name: info.get("family", "?") for name, info in _world_logs(data_root).items()}


def log_events(data_root: str | Path) -> dict[str, tuple[str, ...]]:
    """Log name -> its scripted events (``world.json``'s ``events``, e.g. ``lead_brake``; empty for real data)."""
    return {name: tuple(info.get("events", ())) for name, info in _world_logs(data_root).items()}


def read_scene_scores(eval_dir: str | Path, agent: str, data_root: str | Path | None = None) -> SceneScores:
    """The per-scene PDMS of a finished ``prodrive eval`` run in ``eval_dir`` (``<agent>.summary.json`` + ``.jsonl``).

    Families and events come from ``data_root`` (default: the world the run recorded; pass it when the same world
    now lies elsewhere). Raises :class:`DataFormatError` naming the file when the run is missing, partial or its log
    disagrees with it, or when the recorded world is gone (its scenes would lose their families without a word).
    """
    eval_dir = Path(eval_dir)
    summary_path = eval_dir / f"{agent}.summary.json"
    if not summary_path.is_file():
        raise DataFormatError(f"{summary_path}: no finished evaluation")
    summary = json.loads(summary_path.read_text())
    if not summary.get("complete"):
        raise DataFormatError(
            f"{summary_path}: partial evaluation ({summary.get('scored')} of {summary.get('expected')} scenes)"
        )
    root = Path(summary["data_root"] if data_root is None else data_root)
    if not root.is_dir():
        raise DataFormatError(f"{summary_path}: its world {root} is gone (pass the world's new location)")
    fam, ev = log_families(root), log_events(root)
    scores, families, events, logs = {}, {}, {}, {}
    for line in (eval_dir / f"{agent}.jsonl").read_text().splitlines():
        if not line.strip():
            continue
        row = json.loads(line)
        if row.get("status") == "ok":
            scores[row["token"]] = float(row["score"])
            families[row["token"]] = fam.get(row["log_name"], "all")
            events[row["token"]] = ev.get(row["log_name"], ())
            logs[row["token"]] = row["log_name"]
    if len(scores) != summary["scored"]:
        log = eval_dir / f"{agent}.jsonl"
        raise DataFormatError(f"{log}: {len(scores)} scored rows, the summary says {summary['scored']}")
    return SceneScores(scores, families, events, logs)


def seed_mean(runs: list[SceneScores]) -> SceneScores:
    """Per-scene mean over the seeds of one agent; every seed must have scored the same scenes."""
    if not runs:
        raise ValueError("seed_mean needs at least one run")
    tokens = set(runs[0].scores)
    for r in runs[1:]:
        if set(r.scores) != tokens:
            raise ValueError(f"seeds scored different scenes ({len(tokens ^ set(r.scores))} differ)")
    mean = {t: float(np.mean([r.scores[t] for r in runs])) for t in sorted(tokens)}
    return SceneScores(mean, runs[0].families, runs[0].events, runs[0].logs)


def paired_bootstrap(
    a: dict[str, float],
    b: dict[str, float],
    resamples: int = 10000,
    level: float = 0.95,
    seed: int = 0,
    groups: dict[str, str] | None = None,
) -> PairedCI:
    """CI of mean(a - b) over the same scenes: ``resamples`` bootstrap draws (fixed ``seed``), the percentile interval
    at ``level``. Both must cover the same tokens.

    Without ``groups`` each draw resamples scenes with replacement. With ``groups`` (token -> log name, covering every
    token) each draw resamples whole logs with replacement and averages the per-scene differences of the scenes drawn
    (the cluster bootstrap), so correlated scenes of one log count as one draw.
    """
    if set(a) != set(b):
        raise ValueError(f"paired bootstrap over different scene sets ({len(set(a) ^ set(b))} tokens differ)")
    if not a:
        return PairedCI(float("nan"), float("nan"), float("nan"), 0)
    tokens = sorted(a)
    diff = np.array([a[t] - b[t] for t in tokens])  # (n,) per-scene PDMS difference
    rng = np.random.default_rng(seed)
    n_groups = 0
    if groups is None:
        means = diff[rng.integers(0, len(diff), (resamples, len(diff)))].mean(1)  # (resamples,)
    else:
        missing = [t for t in tokens if t not in groups]
        if missing:
            raise ValueError(f"log-level bootstrap: {len(missing)} scenes have no log (e.g. {missing[0]})")
        names = sorted({groups[t] for t in tokens})
        index = {g: i for i, g in enumerate(names)}
        g_of = np.array([index[groups[t]] for t in tokens])  # (n,) each scene's log
        sums = np.bincount(g_of, weights=diff, minlength=len(names))  # (G,) summed difference per log
        counts = np.bincount(g_of, minlength=len(names)).astype(np.float64)  # (G,) scenes per log
        draw = rng.integers(0, len(names), (resamples, len(names)))  # (resamples, G) logs drawn
        means = sums[draw].sum(1) / counts[draw].sum(1)
        n_groups = len(names)
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return PairedCI(float(diff.mean()), float(low), float(high), len(diff), n_groups)


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof 1; 0 for a single value)."""
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0
