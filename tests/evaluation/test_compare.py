import json

import numpy as np
import pytest

from prodrive.errors import DataFormatError
from prodrive.evaluation.compare import SceneScores, mean_std, paired_bootstrap, read_scene_scores, seed_mean


def _scores(values, fam="curve"):
    return SceneScores({f"t{i}": float(v) for i, v in enumerate(values)}, {f"t{i}": fam for i in range(len(values))})


def test_paired_bootstrap_finds_a_real_gain_and_not_a_null_one():
    rng = np.random.default_rng(1)
    base = rng.uniform(0.3, 1.0, 300)
    noise = rng.normal(0.0, 0.05, 300)
    better = paired_bootstrap(_scores(base + 0.1 + noise).scores, _scores(base).scores)
    assert better.excludes_zero and better.low < 0.1 < better.high and better.scenes == 300
    null = paired_bootstrap(_scores(base + noise - noise.mean()).scores, _scores(base).scores)
    assert not null.excludes_zero and null.low < 0.0 < null.high
    same = paired_bootstrap(_scores(base).scores, _scores(base).scores)
    assert same.mean == same.low == same.high == 0.0


def test_log_level_bootstrap_widens_the_interval_of_correlated_scenes():
    # 10 logs of 30 scenes each; the difference is one offset per log (scenes of a log move together), mean 0.03
    z = np.random.default_rng(2).normal(size=10)
    offsets = 0.03 + 0.1 * (z - z.mean()) / z.std()
    diff = np.repeat(offsets, 30)
    a = {f"t{i}": 0.5 + d / 2 for i, d in enumerate(diff)}
    b = {f"t{i}": 0.5 - d / 2 for i, d in enumerate(diff)}
    logs = {f"t{i}": f"log{i // 30}" for i in range(300)}
    scenes = paired_bootstrap(a, b)
    by_log = paired_bootstrap(a, b, groups=logs)
    assert scenes.mean == pytest.approx(0.03) and by_log.mean == scenes.mean
    assert scenes.excludes_zero and not by_log.excludes_zero  # 300 draws that are really 10
    assert (by_log.groups, scenes.groups, by_log.scenes) == (10, 0, 300)
    assert by_log.high - by_log.low > 4 * (scenes.high - scenes.low)
    one_each = paired_bootstrap(a, b, groups={t: t for t in a})  # one scene per log: the scene bootstrap
    assert one_each.low == pytest.approx(scenes.low, abs=2e-3) and one_each.groups == 300
    with pytest.raises(ValueError, match="have no log"):
        paired_bootstrap(a, b, groups={"t0": "log0"})


def test_comparisons_refuse_different_scene_sets():
    with pytest.raises(ValueError, match="different scene sets"):
        paired_bootstrap(_scores([1.0, 0.5]).scores, _scores([1.0]).scores)
    with pytest.raises(ValueError, match="different scenes"):
        seed_mean([_scores([1.0, 0.5]), _scores([1.0])])


def test_seed_mean_averages_each_scene_and_mean_std_uses_the_sample_deviation():
    m = seed_mean([_scores([1.0, 0.0]), _scores([0.5, 1.0])])
    assert m.scores == {"t0": 0.75, "t1": 0.5} and m.of_family("curve") == m.scores and m.of_family("x") == {}
    assert mean_std([0.5]) == (0.5, 0.0)
    assert mean_std([0.4, 0.6]) == pytest.approx((0.5, np.sqrt(0.02)))


def test_reading_scores_refuses_missing_and_partial_runs_and_keeps_families(tmp_path):
    with pytest.raises(DataFormatError, match="no finished evaluation"):
        read_scene_scores(tmp_path, "human")
    logs = {"log_a": {"family": "curve", "events": ["lead_brake", "jaywalk"]}}
    (tmp_path / "world.json").write_text(json.dumps({"logs": logs}))
    rows = [
        {"token": "a", "log_name": "log_a", "status": "ok", "score": 0.9},
        {"token": "b", "log_name": "log_b", "status": "ok", "score": 0.2},
    ]
    (tmp_path / "human.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    summary = {"complete": False, "scored": 2, "expected": 3, "data_root": str(tmp_path)}
    (tmp_path / "human.summary.json").write_text(json.dumps(summary))
    with pytest.raises(DataFormatError, match="partial evaluation"):
        read_scene_scores(tmp_path, "human")
    (tmp_path / "human.summary.json").write_text(json.dumps({**summary, "complete": True, "scored": 3}))
    with pytest.raises(DataFormatError, match="human.jsonl"):
        read_scene_scores(tmp_path, "human")
    (tmp_path / "human.summary.json").write_text(json.dumps({**summary, "complete": True}))
    s = read_scene_scores(tmp_path, "human")
    assert s.scores == {"a": 0.9, "b": 0.2} and s.families == {"a": "curve", "b": "all"}
    assert s.of_event("jaywalk") == {"a": 0.9} and s.of_event("cut_in") == {}
    assert seed_mean([s, s]).of_event("lead_brake") == {"a": 0.9}  # the seed mean keeps the events
    assert s.logs == {"a": "log_a", "b": "log_b"} and seed_mean([s, s]).logs == s.logs
    moved = tmp_path / "moved"
    moved.mkdir()
    (tmp_path / "world.json").rename(moved / "world.json")
    gone = {**summary, "complete": True, "data_root": str(tmp_path / "gone")}
    (tmp_path / "human.summary.json").write_text(json.dumps(gone))
    with pytest.raises(DataFormatError, match="is gone"):  # the recorded world moved: no silent "all" families
        read_scene_scores(tmp_path, "human")
    assert read_scene_scores(tmp_path, "human", moved).families == {"a": "curve", "b": "all"}
