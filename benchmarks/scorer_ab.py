"""Check that two scorer versions give the same results: dump every output field for fixed random proposals, compare.

Three batches of the golden scenes (16 x 64, 3 x 200, 1 x 5 proposals, rescaled and jittered golden trajectories)
and two of the dense scenes of ``dense_scenes.py`` (10 x 100, 1 x 1024: rescaled PDM-Closed references and arcs,
jittered), both modes; the golden 16 x 64 and dense 10 x 100 batches once more with every scene's cell grid built.
Usage (the old version from a git worktree):
    git worktree add /tmp/old <rev>
    PYTHONPATH=/tmp/old/src python benchmarks/scorer_ab.py --out /tmp/old.npz
    python benchmarks/scorer_ab.py --out /tmp/new.npz --compare /tmp/old.npz
A dump records the fingerprint of the dense scenes it scored (``dense_scenes.generator_fingerprint``); dumps of other
scenes (another world generator) are refused rather than compared.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from bench_scoring import inputs
from dense_scenes import dense_inputs, generator_fingerprint
from prodrive.scoring import PDMScorerConfig, ScoringMode, score_proposals

FIELDS = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "time_to_collision_within_bound",
    "ego_progress",
    "comfort",
    "score",
    "progress_raw",
    "multiplicative",
    "collision_time_idx",
    "collision_agent_idx",
    "ttc_time_idx",
    "ttc_agent_idx",
    "ego_areas",
    "simulated_states",
)
BATCHES = ((16, 64, 0), (3, 200, 1), (1, 5, 2))
DENSE_BATCHES = ((10, 100, 3), (1, 1024, 4))
PREPARED = ((16, 64, 0), (10, 100, 3))  # scored again with every scene's cell grid built (the path of repeated calls)
SCENES_KEY = "_dense_scenes"  # the dump's record of the dense scenes' generator fingerprint


def dump() -> dict[str, np.ndarray]:
    out = {}
    for mode in (ScoringMode.NAVSIM, ScoringMode.STABLE):
        for b, k, seed in BATCHES + DENSE_BATCHES:
            props, batch = (inputs if (b, k, seed) in BATCHES else dense_inputs)("cpu", b, k, seed)
            props = props + torch.tensor(np.random.default_rng(seed).normal(0, 0.5, props.shape))
            tag = f"{mode.value}_{b}x{k}" + ("" if (b, k, seed) in BATCHES else "_dense")
            out.update(_fields(tag, score_proposals(props, batch, PDMScorerConfig(mode=mode), keep_states=True)))
            if (b, k, seed) in PREPARED:
                for idx, ego in zip(batch.polygon_indices, batch.ego_state.tolist()):
                    idx.grid((ego[0], ego[1]))
                r = score_proposals(props, batch, PDMScorerConfig(mode=mode), keep_states=True)
                out.update(_fields(tag + "_grid", r))
    return out


def _fields(tag: str, r) -> dict[str, np.ndarray]:
    out = {f"{tag}/{f}": getattr(r, f).numpy() for f in FIELDS}
    out.update({f"{tag}/term_{n}": v.numpy() for n, v in r.comfort_terms.items()})
    out.update({f"{tag}/pdm_{n}": v.numpy() for n, v in r.pdm_closed.items() if v is not None})
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--compare", help="an earlier --out file to compare with")
    args = ap.parse_args()
    torch.set_num_threads(1)
    mine = dump()
    scenes = generator_fingerprint()
    np.savez(args.out, **mine, **{SCENES_KEY: np.array(scenes)})
    proposals = sum(b * k for b, k, _ in BATCHES + DENSE_BATCHES + PREPARED)
    print(f"wrote {args.out}: {len(mine)} arrays, {proposals} proposals per mode, dense scenes {scenes}")
    if args.compare:
        ref = dict(np.load(args.compare))
        theirs = str(ref.pop(SCENES_KEY)) if SCENES_KEY in ref else "unrecorded"
        if theirs != scenes:
            raise SystemExit(
                f"{args.compare} scored other dense scenes ({theirs}, these are {scenes}): dump the old version again"
            )
        if set(ref) != set(mine):
            raise SystemExit(f"different fields: {sorted(set(ref) ^ set(mine))}")
        bad = {
            k: float(np.abs(ref[k].astype(float) - mine[k].astype(float)).max())
            for k in mine
            if not np.array_equal(ref[k], mine[k])
        }
        if bad:
            raise SystemExit(f"{len(bad)} of {len(mine)} arrays differ (max abs diff): {bad}")
        print(f"identical: all {len(mine)} arrays bit for bit")


if __name__ == "__main__":
    main()
