"""Metric caching with prodrive's own PDM-Closed reproduces navsim's caches of the golden scenes."""

import json

import numpy as np
import pytest
import torch

from prodrive.scoring import SceneBatch, score_proposals
from prodrive.scoring.metric_cache import build_metric_cache, golden_scene_inputs
from prodrive.scoring.observation import TrackedBox, interpolate_gt
from prodrive.scoring.score import RESULT_FIELDS

from .conftest import golden_scenes


@pytest.mark.parity
@pytest.mark.parametrize("name", golden_scenes())
def test_cache_built_from_the_golden_scene_matches_navsim(golden_dir, name):
    g = json.loads((golden_dir / "full" / f"{name}.result.json").read_text())
    sj = json.loads((golden_dir / "scenes" / f"{name}.json").read_text())
    scene, block = build_metric_cache(*golden_scene_inputs(sj))
    mc = g["metric_cache"]
    np.testing.assert_allclose(
        np.array(block["pdm_closed_states_10hz"])[:, :3], np.array(mc["pdm_closed_states_10hz"])[:, :3], atol=1e-9
    )
    np.testing.assert_allclose(block["centerline"], mc["centerline"], atol=1e-9)
    assert block["route_lane_ids"] == mc["route_lane_ids"]
    assert [(d["token"], d["type"]) for d in block["drivable_area_map"]] == [
        (d["token"], d["type"]) for d in mc["drivable_area_map"]
    ]
    for mine, ref in zip(block["observation_10hz"], mc["observation_10hz"]):
        a = {o["token"]: o for o in mine}
        b = {o["token"]: o for o in ref}
        assert set(a) == set(b)
        for tok in a:
            np.testing.assert_allclose(a[tok]["polygon"], b[tok]["polygon"], atol=1e-9)
            assert a[tok]["is_agent_instance"] == b[tok]["is_agent_instance"]
    names = list(g["results"])
    props = torch.tensor(np.array([sj["trajectories"][n] for n in names]))[None]
    res = score_proposals(props, SceneBatch.collate([scene]))
    for k, n in enumerate(names):
        for f in RESULT_FIELDS:
            assert res.result(0, k)[f] == pytest.approx(g["results"][n][f], abs=1e-9), (n, f)
    assert float(res.pdm_closed["progress_raw"][0]) == pytest.approx(g["pdm_closed_progress_raw_m"], abs=1e-7)


def test_single_frame_tracks_persist_and_tracks_exist_between_sightings():
    """docs/scoring.md, quirk 7."""
    frames = [[] for _ in range(11)]
    frames[4].append(TrackedBox("once", "traffic_cone", 10.0, 0.0, 0.0, 0.5, 0.5, 0.7))
    for f in (2, 3, 6):  # seen at 1.0, 1.5 and 3.0 s; the gap 2.0-2.5 s is bridged
        frames[f].append(TrackedBox("car", "vehicle", 5.0 * f, 3.0, 0.0, 4.5, 2.0, 1.6, 10.0, 0.0))
    obs = interpolate_gt(frames)
    assert all(any(o["token"] == "once" for o in fr) for fr in obs)
    present = [any(o["token"] == "car" for o in fr) for fr in obs]
    assert present == [10 <= t <= 30 for t in range(51)]
    car_t25 = next(o for o in obs[25] if o["token"] == "car")
    assert np.mean(np.array(car_t25["polygon"])[:, 0]) == pytest.approx(25.0)  # between 15 m (1.5 s) and 30 m (3 s)


def test_the_written_block_is_the_block_of_the_full_build_and_the_gc_state_is_restored(golden_dir):
    import gc

    from prodrive.scoring.metric_cache import metric_cache_block

    sj = json.loads((golden_dir / "scenes" / f"{golden_scenes()[0]}.json").read_text())
    _, full = build_metric_cache(*golden_scene_inputs(sj))
    assert gc.isenabled()
    assert json.dumps(metric_cache_block(*golden_scene_inputs(sj))) == json.dumps(full)
    assert gc.isenabled()  # paused only while the block is built
    gc.disable()
    try:
        metric_cache_block(*golden_scene_inputs(sj))
        assert not gc.isenabled()  # a caller's disabled collector stays disabled
    finally:
        gc.enable()


def test_tracks_sighted_at_the_same_times_interpolate_as_each_alone():
    """Grouping tracks by their sighting times (one interpolation per group) gives every track its own bits."""
    rng = np.random.default_rng(0)
    frames = [[] for _ in range(11)]
    for i in range(12):
        seen = range(11) if i < 6 else range(2 + i % 3, 9)
        x0, y0, h0 = rng.uniform(-50, 50, 3)
        for f in seen:
            frames[f].append(
                TrackedBox(
                    f"t{i}",
                    "vehicle" if i % 2 else "barrier",
                    x0 + 3.0 * f,
                    y0,
                    h0 + 0.4 * f,
                    4.0,
                    2.0,
                    1.5,
                    *rng.normal(0, 3, 2),
                )
            )
    together = interpolate_gt(frames)
    for i in range(12):
        alone = interpolate_gt([[ob for ob in fr if ob.token == f"t{i}"] for fr in frames])
        mine = [[o for o in fr if o["token"] == f"t{i}"] for fr in together]
        assert json.dumps(mine) == json.dumps(alone)


def test_a_batch_of_scenes_gives_each_scene_the_block_it_has_alone(golden_dir):
    from prodrive.scoring.metric_cache import metric_cache_block, metric_cache_blocks

    inputs = [
        golden_scene_inputs(json.loads((golden_dir / "scenes" / f"{name}.json").read_text()))
        for name in golden_scenes()
    ]
    alone = [json.dumps(metric_cache_block(*x)) for x in inputs]
    assert [json.dumps(b) for b in metric_cache_blocks(inputs)] == alone
    assert [json.dumps(b) for b in metric_cache_blocks(inputs[::-1])] == alone[::-1]
