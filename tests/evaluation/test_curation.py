"""The benchmark world: expert repair at generation time and the curated navtrain / navtest filters."""

import json

from prodrive.data.scene_filter import load_scene_filter
from prodrive.evaluation.curation import CURATED_SPLITS
from prodrive.maps.schema import SemanticMapLayer
from prodrive.world.config import world_config
from prodrive.world.generator import generate_world


def _rows(path):
    return {r["token"]: r for r in map(json.loads, path.read_text().splitlines()) if r["status"] == "ok"}


def test_curated_filters_keep_exactly_the_scenes_the_rule_selects(ci_world, ci_manifest):
    threshold = ci_manifest["curation"]["threshold"]
    for split, curated in CURATED_SPLITS.items():
        human = _rows(ci_world / "curation" / split / "human.jsonl")
        cv = _rows(ci_world / "curation" / split / "constant_velocity.jsonl")
        expected = {t for t in human if human[t]["score"] >= threshold and cv[t]["score"] <= threshold}
        sf = load_scene_filter(ci_world / "scene_filters" / f"{curated}.yaml")
        assert set(sf.tokens) == expected and expected
        assert len(human) == ci_manifest["splits"][split]["num_scenes"]  # every scene was scored, none dropped silently
        assert ci_manifest["splits"][curated]["num_scenes"] == len(expected)


def test_the_unfiltered_human_is_never_faulted_on_collisions_or_the_drivable_area(ci_manifest):
    for info in ci_manifest["curation"]["splits"].values():
        faults = info["human_faults_unfiltered"]
        assert faults["no_at_fault_collisions"] == 0 and faults["drivable_area_compliance"] == 0
    assert all(r["expert_check"]["accepted"] for r in ci_manifest["logs"].values())


def _accept_only_after(n):
    """A judge rejecting the first ``n`` attempts, the first one least faulted (3 scenes, then 5)."""

    def judge(frames, map_api):
        judge.calls += 1
        ok = judge.calls > n
        score = 0 if ok else (3 if judge.calls == 1 else 5)
        return {"ok": ok, "score": score, "faults": {} if ok else {frames[5]["token"]: ["drivable_area_compliance"]}}

    judge.calls = 0
    return judge


def test_a_rejected_attempt_is_resimulated_and_recorded(tmp_path):
    cfg = world_config("ci", num_train_logs=1, num_test_logs=0, frames_per_log=16, max_attempts=3)
    m = generate_world(cfg, tmp_path, seed=2, workers=1, progress=False, judge=_accept_only_after(1))
    (log,) = m["logs"].values()
    assert log["attempts"] == 2 and log["kept_attempt"] == 1 and log["expert_check"]["accepted"]
    assert len(log["repairs"]) == 2 and "3 scenes" in log["repairs"][0]["reason"]
    # with 3 attempts the second half starts at attempt 1: it runs on a regenerated map, and the world's map is it
    assert "map regenerated" in log["repairs"][1]["reason"] and log["map_variant"] == 1
    from prodrive.maps.api import load_map_api
    from prodrive.world.generator import build_spec_tile, plan_logs

    (spec,) = plan_logs(cfg, 2)
    regenerated, first = build_spec_tile(spec, cfg, 1), build_spec_tile(spec, cfg, 0)
    assert regenerated.lane_width != first.lane_width and log["lane_width"] == round(regenerated.lane_width, 3)
    written = load_map_api(tmp_path / "maps", spec.location)
    lane = regenerated.layers.layers["lanes_polygons"][0]
    assert written.get_map_object(str(lane["fid"]), SemanticMapLayer.LANE).polygon.equals(lane["geometry"])


def test_a_log_no_attempt_cleans_is_repaired_on_the_line_through_bends_of_its_best_map(tmp_path):
    cfg = world_config("ci", num_train_logs=1, num_test_logs=0, frames_per_log=16, max_attempts=2, repair_attempts=2)
    judge = _accept_only_after(2)
    (log,) = generate_world(cfg, tmp_path, seed=2, workers=1, progress=False, judge=judge)["logs"].values()
    assert log["attempts"] == 3 and log["kept_attempt"] == 2 and log["expert_check"]["accepted"]
    assert log["expert_curve_inside"] and log["map_variant"] == 0  # attempt 0 (variant 0) was the least faulted
    assert [r["reason"] for r in log["repairs"]][-1] == "expert on the line through bends (map variant 0)"


def test_the_repair_attempts_are_not_run_when_the_expert_already_drives_the_line_through_bends(tmp_path):
    cfg = world_config(
        "ci", num_train_logs=1, num_test_logs=0, frames_per_log=16, max_attempts=2, expert_curve_inside=True
    )
    judge = _accept_only_after(10)
    (log,) = generate_world(cfg, tmp_path, seed=2, workers=1, progress=False, judge=judge)["logs"].values()
    assert judge.calls == 2 and log["attempts"] == 2 and not log["expert_check"]["accepted"]
    assert log["kept_attempt"] == 0 and log["expert_curve_inside"]


def test_parked_cars_a_faulted_log_s_faults_involve_are_left_out_in_a_last_re_simulation(tmp_path):
    def judge(frames, map_api):  # faults every attempt; names every object of frame 5 as a partner
        present = set(frames[5]["anns"]["track_tokens"])
        if not judge.named:
            judge.named = present
        ok = judge.calls > 0 and not judge.named <= present  # clean once any named object is gone
        judge.calls += 1
        tok = frames[5]["token"]
        return {
            "ok": ok,
            "score": 0 if ok else 2,
            "faults": {} if ok else {tok: ["time_to_collision_within_bound"]},
            "partners": {} if ok else {tok: sorted(present)},
        }

    judge.calls, judge.named = 0, set()
    cfg = world_config("ci", num_train_logs=1, num_test_logs=0, frames_per_log=16, max_attempts=1, repair_attempts=0)
    (log,) = generate_world(cfg, tmp_path, seed=1, workers=1, progress=False, judge=judge)["logs"].values()
    assert log["parked_vehicles"] > 0 and log["expert_check"]["accepted"]
    assert log["empty_bays"] and set(log["empty_bays"]) <= judge.named
    assert "parked car(s) the faults involve left out" in log["repairs"][-1]["reason"]
    from prodrive.data.pickle_io import load_pickle

    (pkl,) = (tmp_path / "navsim_logs").glob("*/*.pkl")
    written = {t for f in load_pickle(pkl) for t in f["anns"]["track_tokens"]}
    assert not written & set(log["empty_bays"])  # the kept log has none of them
