"""Print how close prodrive's scorer is to navsim v1.1 on the golden files: the largest absolute difference per field.

Scores all 39 golden trajectories (tests/data/golden_pdm) in one batched call per least-squares solver and compares
the seven PDMResults fields, the raw progress of the candidate and of PDM-Closed, and the 41 x 11 simulated states.
The parity test (tests/scoring/test_golden_parity.py) asserts the tolerances printed beside. Usage:
    python benchmarks/parity.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from prodrive.scoring import PDMScorerConfig, SceneBatch, score_proposals
from prodrive.scoring.interchange import load_interchange
from prodrive.scoring.score import RESULT_FIELDS

GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "data" / "golden_pdm"
#: what the parity test asserts (the largest differences are ~1e-14 on the fields and ~1e-12 m on states and progress)
TOLERANCES = {"fields": 1e-12, "states": 1e-10, "progress": 1e-10}


def max_differences(solver: str) -> dict[str, float]:
    names = sorted(p.name.replace(".result.json", "") for p in (GOLDEN / "full").glob("*.result.json"))
    diffs: dict[str, float] = {}
    for name in names:
        result = json.loads((GOLDEN / "full" / f"{name}.result.json").read_text())
        trajs = json.loads((GOLDEN / "scenes" / f"{name}.json").read_text())["trajectories"]
        cands = list(result["results"])
        props = torch.tensor(np.array([trajs[c] for c in cands]))[None]
        res = score_proposals(
            props,
            SceneBatch.collate([load_interchange(GOLDEN / "full" / f"{name}.result.json")]),
            PDMScorerConfig(lstsq_solver=solver),
            keep_states=True,
        )
        for j, c in enumerate(cands):
            ref = result["results"][c]
            for f in RESULT_FIELDS:
                diffs[f] = max(diffs.get(f, 0.0), abs(float(getattr(res, f)[0, j]) - ref[f]))
            d = abs(res.simulated_states[0, j].numpy() - np.array(ref["debug"]["simulated_states_candidate"])).max()
            diffs["simulated_states"] = max(diffs.get("simulated_states", 0.0), float(d))
            prog = ref["extra"]["progress_raw_m"]
            diffs["progress_raw"] = max(
                diffs.get("progress_raw", 0.0),
                abs(float(res.progress_raw[0, j]) - prog[1]),
                abs(float(res.pdm_closed["progress_raw"][0]) - prog[0]),
            )
    return diffs


def main() -> None:
    torch.set_num_threads(1)
    for solver in ("cholesky", "pinv"):
        d = max_differences(solver)
        print(f"solver {solver}: max |prodrive - navsim| over the 39 golden trajectories")
        for k, v in d.items():
            tol = TOLERANCES["states" if k == "simulated_states" else "progress" if k == "progress_raw" else "fields"]
            print(f"  {k:<34} {v:.3e}   (test tolerance {tol:.0e})")


if __name__ == "__main__":
    main()
