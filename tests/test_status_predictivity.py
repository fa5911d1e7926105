"""benchmarks/status_predictivity.py: how well the ego status alone predicts the human's 4-s position."""

import sys
from pathlib import Path

import numpy as np
import pytest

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


def test_accelerometer_noise_is_per_log_bias_plus_white_noise_and_spares_the_rest():
    rng = np.random.default_rng(1)
    status = rng.normal(size=(400, 8))
    logs = np.repeat(np.array([f"log{k}" for k in range(4)]), 100)
    assert status_predictivity.with_accel_noise(status, logs, 0.0, 0.0) is status
    biased = status_predictivity.with_accel_noise(status, logs, 1.0, 0.0) - status
    assert np.allclose(biased[:, [0, 1, 3, 4, 5, 6, 7]], 0.0)
    per_log = biased[:, 2].reshape(4, 100)
    assert np.allclose(per_log, per_log[:, :1]) and np.ptp(per_log[:, 0]) > 0  # one offset per log
    white = status_predictivity.with_accel_noise(status, logs, 0.0, 0.5) - status
    assert 0.4 < white[:, 2].std() < 0.6 and 0.4 < white[:, 3].std() < 0.6 and np.allclose(white[:, 4:], 0.0)


def test_pdms_scores_the_human_and_constant_velocity_as_the_curation_did(ci_world, tmp_path):
    import json

    from prodrive.data.scene_filter import load_scene_filter

    out = tmp_path / "p.json"
    argv = ["--world", str(ci_world), "--split", "synthetic_test", "--inputs", "full", "--pdms", "--json", str(out)]
    assert status_predictivity.main(argv) == 0
    row = json.loads(out.read_text())["rows"][0]
    curated = set(load_scene_filter(ci_world / "scene_filters" / "synthetic_navtest.yaml").tokens)
    for agent in ("human", "constant_velocity"):
        lines = (ci_world / "curation" / "synthetic_test" / f"{agent}.jsonl").read_text().splitlines()
        rows = [r for r in map(json.loads, lines) if r["token"] in curated]
        assert row["pdms"][agent]["score"] == pytest.approx(100 * np.mean([r["score"] for r in rows]), abs=1e-6)
    assert 0.0 <= row["pdms"]["full"]["score"] <= 100.0
    assert row["pdms"]["full"]["drivable_area_compliance"] >= row["pdms"]["full"]["score"]
    # the per road type and turn phase parts cover every curated scene once, and their scene-weighted mean is the whole
    parts = row["phase_scenes"]
    assert sum(parts.values()) == row["curated"] == len(curated)
    weighted = sum(n * row["pdms"]["human"][f"{k}:score"] for k, n in parts.items()) / row["curated"]
    assert weighted == pytest.approx(row["pdms"]["human"]["score"], abs=1e-6)
