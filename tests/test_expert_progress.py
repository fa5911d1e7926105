"""benchmarks/expert_progress.py: the expert's EP diagnostic reads what world generation wrote."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import expert_progress  # noqa: E402


def test_the_diagnostic_reads_the_curated_training_scenes_of_the_world(ci_world: Path):
    manifest = json.loads((ci_world / "world.json").read_text())
    curated = manifest["curation"]["splits"]["synthetic_navtrain"]
    res = expert_progress.expert_progress(ci_world, "synthetic_train", manifest["curation"]["threshold"])
    assert res["scenes"] == curated["num_scenes"]  # the curation's own rule, recomputed from its evaluations
    assert sum(f["scenes"] for f in res["families"].values()) == res["scenes"]
    assert set(res["families"]) <= {log["family"] for log in manifest["logs"].values()}
    assert sum(b["scenes"] for b in res["speed_bands"]) == res["scenes"]
    assert 0.0 <= res["ep"] <= 100.0 and res["pdms"] >= 100.0 * manifest["curation"]["threshold"]
    for band in res["speed_bands"]:
        assert band["pdm_closed_4s_m"] >= 0.0 and band["human_4s_m"] >= 0.0
