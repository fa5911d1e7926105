"""benchmarks/status_predictivity.py: how well the ego status alone predicts the human's 4-s position."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import status_predictivity  # noqa: E402


def test_hiding_the_entry_that_carries_the_future_raises_the_held_out_error():
    rng = np.random.default_rng(0)
    status = rng.normal(size=(200, 8))
    target = np.stack([4.0 * status[:, 2], np.zeros(200)], 1)  # the 4-s position follows a_x alone
    groups = np.repeat(np.arange(10), 20)
    full = status_predictivity.four_second_errors(status, target, groups, "full")
    blind = status_predictivity.four_second_errors(status, target, groups, "no_acceleration")
    assert full.shape == (200,) and full.mean() < 0.3 * blind.mean()


def test_a_world_is_reported_for_all_and_curated_scenes_and_bad_input_fails_in_one_line(ci_world, tmp_path, capsys):
    import json

    out = tmp_path / "p.json"
    argv = ["--world", str(ci_world), "--split", "synthetic_test", "--inputs", "full", "--json", str(out)]
    assert status_predictivity.main(argv) == 0
    row = json.loads(out.read_text())["rows"][0]
    assert row["logs"] == 2 and 0 < row["curated"] <= row["scenes"]
    assert set(row) >= {"constant_velocity", "full"} and row["full"]["all"] > 0
    assert 0 <= row["curated_steady"] <= row["curated"]
    steady, under_way = row["full"]["curated_steady"], row["full"]["curated_under_way"]
    assert (steady is None) == (row["curated_steady"] == 0) and (under_way is None) == (
        row["curated_steady"] == row["curated"]
    )
    capsys.readouterr()
    assert status_predictivity.main(["--world", str(ci_world), "--inputs", "no_speed"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
