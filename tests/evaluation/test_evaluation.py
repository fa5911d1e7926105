import json
import shutil

import numpy as np
import pytest

from prodrive.agents import ConstantVelocityAgent, HumanAgent, PDMClosedAgent
from prodrive.agents.base import AbstractAgent
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.datatypes import SensorConfig, Trajectory
from prodrive.evaluation.cache import CacheJob, cache_file, cache_metrics
from prodrive.evaluation.evaluate import EvalJob, EvaluationIncompleteError, evaluate_agent, evaluate_agents


@pytest.fixture(scope="module")
def test_cache(ci_world, tmp_path_factory):
    paths, yaml_path = data_paths(ci_world, "synthetic_test")
    out = tmp_path_factory.mktemp("cache")
    manifest = cache_metrics(CacheJob(paths, load_scene_filter(yaml_path), out), workers=2, progress=False)
    return paths, load_scene_filter(yaml_path), out, manifest


def test_cache_covers_every_scene_and_is_resumable(test_cache):
    paths, sf, out, manifest = test_cache
    assert manifest["expected"] >= 20 and manifest["counts"]["ok"] == manifest["expected"] and not manifest["failed"]
    again = cache_metrics(CacheJob(paths, sf, out), workers=1, progress=False)
    assert again["counts"]["cached"] == manifest["expected"] and again["hash"] == manifest["hash"]
    block = json.loads(__import__("gzip").decompress(next(out.rglob("*.json.gz")).read_bytes()))
    assert len(block["observation_10hz"]) == 51 and len(block["pdm_closed_states_10hz"]) == 41


def test_a_scene_failing_inside_a_batch_is_recorded_by_name_and_the_others_are_cached(
    test_cache, tmp_path, monkeypatch
):
    import prodrive.scoring.navsim_inputs as navsim_inputs

    paths, sf, out, manifest = test_cache
    bad = sorted(manifest["files"])[3]
    real = navsim_inputs.metric_cache_inputs

    def broken(scene):  # one scene's inputs lose their future frames: it fails in the batched build
        ego, frames, *rest = real(scene)
        return (ego, frames[:4], *rest) if scene.scene_metadata.initial_token == bad else (ego, frames, *rest)

    monkeypatch.setattr(navsim_inputs, "metric_cache_inputs", broken)
    again = cache_metrics(CacheJob(paths, sf, tmp_path / "cache"), workers=1, progress=False)
    assert again["counts"]["failed"] == 1 and again["counts"]["ok"] == manifest["expected"] - 1
    assert [f["token"] for f in again["failed"]] == [bad] and "10 future frames" in again["failed"][0]["error"]
    assert {t: h for t, h in again["files"].items()} == {t: h for t, h in manifest["files"].items() if t != bad}


def test_human_scores_high_and_beats_constant_velocity(test_cache, tmp_path):
    paths, sf, out, _ = test_cache
    human = evaluate_agent(HumanAgent(), EvalJob(paths, sf, out, tmp_path), progress=False)
    cv = evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, out, tmp_path), progress=False)
    pdm = evaluate_agent(PDMClosedAgent(), EvalJob(paths, sf, out, tmp_path), progress=False)
    assert human["complete"] and human["scored"] == human["expected"]
    assert human["pdms"] > 0.85 and human["pdms"] > cv["pdms"]
    assert 0.0 < pdm["pdms"] <= 1.0
    lines = (tmp_path / "human.csv").read_text().splitlines()
    assert (
        lines[0]
        == ",token,valid,no_at_fault_collisions,drivable_area_compliance,ego_progress,time_to_collision_within_bound,"
        "comfort,driving_direction_compliance,score"
    )
    assert lines[-1].split(",")[1] == "average" and len(lines) == human["expected"] + 2


def test_agents_evaluated_in_one_pass_score_as_they_do_alone_and_resume_per_agent(test_cache, tmp_path):
    paths, sf, out, _ = test_cache
    alone = {}
    for agent in (HumanAgent(), ConstantVelocityAgent()):
        evaluate_agent(agent, EvalJob(paths, sf, out, tmp_path / "alone"), progress=False)
        alone[agent.name()] = (tmp_path / "alone" / f"{agent.name()}.csv").read_text()
    # constant velocity already done here: the pass only computes the human
    shutil.copy(tmp_path / "alone" / "constant_velocity.jsonl", tmp_path / "constant_velocity.jsonl")
    summaries = evaluate_agents(
        [HumanAgent(), ConstantVelocityAgent()], EvalJob(paths, sf, out, tmp_path), progress=False
    )
    assert [s["agent"] for s in summaries] == ["human", "constant_velocity"] and all(s["complete"] for s in summaries)
    for name, csv in alone.items():
        assert (tmp_path / f"{name}.csv").read_text() == csv  # bit for bit the same rows
    with pytest.raises(ValueError, match="names must differ"):
        evaluate_agents([HumanAgent(), HumanAgent()], EvalJob(paths, sf, out, tmp_path / "x"), progress=False)


class _Flaky(AbstractAgent):
    """Raises on one scene, returns NaN on another, a wrong shape on a third."""

    def __init__(self):
        self.calls = 0

    def name(self):
        return "flaky"

    def get_sensor_config(self):
        return SensorConfig.build_no_sensors()

    def compute_trajectory(self, agent_input, scene=None, metric_cache=None):
        self.calls += 1
        if self.calls == 1:
            raise RuntimeError("boom")
        poses = np.zeros((8, 3))
        if self.calls == 2:
            poses[2, 0] = np.nan
            return Trajectory(poses)
        if self.calls == 3:
            return type("T", (), {"poses": np.zeros((6, 3))})()
        return Trajectory(poses)


def test_failures_are_recorded_and_fail_the_run_unless_partial(test_cache, tmp_path):
    paths, sf, out, _ = test_cache
    with pytest.raises(EvaluationIncompleteError, match="3 failed"):
        evaluate_agent(_Flaky(), EvalJob(paths, sf, out, tmp_path / "a"), progress=False)
    summary = json.loads((tmp_path / "a" / "flaky.summary.json").read_text())
    assert summary["failed"] == 3 and summary["scored"] == summary["expected"] - 3 and not summary["complete"]
    errors = " ".join(f["error"] for f in summary["failures"])
    assert "boom" in errors and "NaN" in errors and "8 x 3" in errors
    partial = evaluate_agent(_Flaky(), EvalJob(paths, sf, out, tmp_path / "b", allow_partial=True), progress=False)
    assert partial["failed"] == 3 and partial["allow_partial"]


def test_missing_caches_fail_loudly_and_the_run_resumes(test_cache, tmp_path):
    paths, sf, out, manifest = test_cache
    partial_cache = tmp_path / "cache"
    shutil.copytree(out, partial_cache)
    victim = next(partial_cache.rglob("*.json.gz"))
    victim.unlink()
    with pytest.raises(EvaluationIncompleteError, match="1 missing"):
        evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, partial_cache, tmp_path / "e"), progress=False)
    # restore the cache: the rerun only re-does what is not final ... missing rows are final in the log, so start clean
    shutil.copy(cache_file(out, victim.parent.name, victim.name.replace(".json.gz", "")), victim)
    (tmp_path / "e" / "constant_velocity.jsonl").unlink()
    s = evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, partial_cache, tmp_path / "e"), progress=False)
    assert s["complete"]
    before = (tmp_path / "e" / "constant_velocity.jsonl").read_text()
    s2 = evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, partial_cache, tmp_path / "e"), progress=False)
    assert (tmp_path / "e" / "constant_velocity.jsonl").read_text() == before and s2["pdms"] == s["pdms"]


def test_ray_backend_writes_the_same_cache_as_the_process_pool(test_cache, tmp_path):
    """Needs the optional extra `cluster` (ray); skipped in the default suite, which does not install it."""
    pytest.importorskip("ray")
    paths, sf, _, manifest = test_cache
    ray_manifest = cache_metrics(CacheJob(paths, sf, tmp_path / "ray"), backend="ray", progress=False)
    assert ray_manifest["counts"]["ok"] == manifest["expected"] and ray_manifest["hash"] == manifest["hash"]


def _alter_one_number(path):
    import gzip

    block = json.loads(gzip.decompress(path.read_bytes()))
    block["ego_state_array"][3] += 0.5  # still valid gzip JSON, one number changed
    path.write_bytes(gzip.compress(json.dumps(block).encode()))


def test_a_changed_or_foreign_cache_file_is_refused_by_name(test_cache, tmp_path):
    from prodrive.errors import DataFormatError
    from prodrive.training.pdm_targets import MetricCacheStore

    paths, sf, out, manifest = test_cache
    assert len(manifest["files"]) == manifest["expected"]
    cache = tmp_path / "cache"
    shutil.copytree(out, cache)
    victim = next(cache.rglob("*.json.gz"))
    _alter_one_number(victim)
    with pytest.raises(DataFormatError, match=f"{victim.name}: changed since"):
        evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, cache, tmp_path / "e"), progress=False)
    token = victim.name.replace(".json.gz", "")
    with pytest.raises(DataFormatError, match="changed since"):
        MetricCacheStore(cache).get(token)
    assert (
        MetricCacheStore(cache, verify=False).get(token).ego_state[3] != MetricCacheStore(out).get(token).ego_state[3]
    )
    s = evaluate_agent(
        ConstantVelocityAgent(), EvalJob(paths, sf, cache, tmp_path / "e2", verify_cache=False), progress=False
    )
    assert s["complete"] and s["metric_cache_verified"] is False
    m = json.loads((cache / "manifest.json").read_text())
    del m["files"][token]  # the file is now foreign to its manifest
    (cache / "manifest.json").write_text(json.dumps(m))
    shutil.copy(cache_file(out, victim.parent.name, token), victim)
    with pytest.raises(DataFormatError, match="not listed in the cache's manifest"):
        evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, cache, tmp_path / "e3"), progress=False)


def test_rows_scored_against_a_rebuilt_cache_are_refused_on_resume_not_mixed_in(test_cache, tmp_path):
    import hashlib

    from prodrive.evaluation.evaluate import StaleResultsError

    paths, sf, out, manifest = test_cache
    cache = tmp_path / "cache"
    shutil.copytree(out, cache)
    first = evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, cache, tmp_path / "e"), progress=False)
    rows = [json.loads(x) for x in (tmp_path / "e" / "constant_velocity.jsonl").read_text().splitlines()]
    assert all(r["metric_cache_sha256"] == manifest["files"][r["token"]] for r in rows)
    # the world regenerated (same tokens) or its caches rebuilt: one scene's file and its manifest digest change
    victim = next(cache.rglob("*.json.gz"))
    _alter_one_number(victim)
    m = json.loads((cache / "manifest.json").read_text())
    m["files"][victim.name.replace(".json.gz", "")] = hashlib.sha256(victim.read_bytes()).hexdigest()
    (cache / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(StaleResultsError, match="constant_velocity.jsonl: 1 scene"):
        evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, cache, tmp_path / "e"), progress=False)
    fresh = evaluate_agent(ConstantVelocityAgent(), EvalJob(paths, sf, cache, tmp_path / "e2"), progress=False)
    assert fresh["complete"] and fresh["scored"] == first["scored"]


def test_eval_cli_refuses_an_altered_cache_in_one_line(test_cache, tmp_path, capsys):
    from prodrive.cli.main import main

    paths, sf, out, manifest = test_cache
    cache = tmp_path / "cache"
    shutil.copytree(out, cache)
    victim = next(cache.rglob("*.json.gz"))
    _alter_one_number(victim)
    argv = [
        "eval",
        "--data",
        str(paths.data_root),
        "--split",
        "synthetic_test",
        "--agent",
        "constant_velocity",
        "--metric-cache",
        str(cache),
        "--out",
        str(tmp_path / "e"),
    ]
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]  # (the progress bar aside)
    assert len(err) == 1 and victim.name in err[0] and "Traceback" not in err[0]
    assert main(argv[:-2] + ["--out", str(tmp_path / "e2"), "--no-verify"]) == 0
    assert (
        json.loads((tmp_path / "e2" / "constant_velocity.summary.json").read_text())["metric_cache_verified"] is False
    )
