"""Parity with navsim v1.1: every golden trajectory, all seven PDMResults fields to 1e-12, states and progress to 1e-10.

``python benchmarks/parity.py`` prints the largest differences (~1e-14 on the fields, ~1e-12 m on states).
"""

import json

import numpy as np
import pytest
import torch

from prodrive.scoring import PDMScorerConfig, SceneBatch, pdm_score, score_proposals
from prodrive.scoring.interchange import interchange_from_scene, load_interchange, scene_from_interchange
from prodrive.scoring.score import RESULT_FIELDS

from .conftest import golden_scenes

TOL = 1e-12  # PDMResults fields
TOL_M = 1e-10  # simulated states and raw progress [m, rad, m/s, ...]


def _load(golden_dir, name):
    result = json.loads((golden_dir / "full" / f"{name}.result.json").read_text())
    trajs = json.loads((golden_dir / "scenes" / f"{name}.json").read_text())["trajectories"]
    names = list(result["results"])
    return result, names, torch.tensor(np.array([trajs[n] for n in names]))


@pytest.mark.parity
@pytest.mark.parametrize("solver", ["cholesky", "pinv"])
def test_every_golden_trajectory_matches_in_one_batched_call(golden_dir, solver):
    scenes, props, expected = [], [], []
    for name in golden_scenes():
        result, names, p = _load(golden_dir, name)
        scenes.append(load_interchange(golden_dir / "full" / f"{name}.result.json"))
        props.append(p)
        expected.append([result["results"][n] for n in names])
    k = max(len(p) for p in props)
    # pad each scene's proposals to K by repeating its first one (padding rows are ignored below)
    batch_props = torch.stack([torch.cat([p, p[:1].expand(k - len(p), -1, -1)]) for p in props])
    res = score_proposals(
        batch_props, SceneBatch.collate(scenes), PDMScorerConfig(lstsq_solver=solver), keep_states=True
    )
    checked = 0
    for b, rows in enumerate(expected):
        for j, ref in enumerate(rows):
            mine = res.result(b, j)
            for f in RESULT_FIELDS:
                assert mine[f] == pytest.approx(ref[f], abs=TOL), (golden_scenes()[b], j, f)
            ex = ref["extra"]
            assert float(res.progress_raw[b, j]) == pytest.approx(ex["progress_raw_m"][1], abs=TOL_M)
            assert float(res.pdm_closed["progress_raw"][b]) == pytest.approx(ex["progress_raw_m"][0], abs=TOL_M)
            for term, ok in ex["comfort_terms"].items():
                assert bool(res.comfort_terms[term][b, j]) == ok, term
            assert int(res.collision_time_idx[b, j]) == (
                -1 if ex["collision_time_idx"] is None else ex["collision_time_idx"]
            )
            assert int(res.ttc_time_idx[b, j]) == (-1 if ex["ttc_time_idx"] is None else ex["ttc_time_idx"])
            np.testing.assert_array_equal(
                res.ego_areas[b, j].numpy(), np.array(ref["debug"]["ego_areas_candidate"], dtype=bool)
            )
            np.testing.assert_allclose(
                res.simulated_states[b, j].numpy(), ref["debug"]["simulated_states_candidate"], atol=TOL_M
            )
            checked += 1
    assert checked == sum(len(r) for r in expected) == 39


@pytest.mark.parity
def test_single_trajectory_api_and_interchange_round_trip(golden_dir):
    result, names, props = _load(golden_dir, "straight_rear_end")
    scene = load_interchange(golden_dir / "full" / "straight_rear_end.result.json")
    again = scene_from_interchange(json.loads(json.dumps(interchange_from_scene(scene))))
    for j, n in enumerate(names):
        ref = result["results"][n]
        for s in (scene, again):
            mine = pdm_score(props[j], s)
            assert all(abs(mine[f] - ref[f]) <= TOL for f in RESULT_FIELDS), n


@pytest.mark.parity
def test_score_command_reproduces_the_golden_values(golden_dir, tmp_path):
    from prodrive.cli.main import main

    for name in golden_scenes():
        result = json.loads((golden_dir / "full" / f"{name}.result.json").read_text())
        traj = tmp_path / f"{name}.traj.json"
        traj.write_text(json.dumps(json.loads((golden_dir / "scenes" / f"{name}.json").read_text())["trajectories"]))
        out = tmp_path / f"{name}.out.json"
        assert (
            main(
                [
                    "score",
                    "--metric-cache",
                    str(golden_dir / "full" / f"{name}.result.json"),
                    "--trajectories",
                    str(traj),
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        got = json.loads(out.read_text())
        for n, ref in result["results"].items():
            for f in RESULT_FIELDS:
                assert got[n][f] == pytest.approx(ref[f], abs=TOL), (name, n, f)


def test_bad_proposals_are_rejected(golden_dir):
    scene = load_interchange(golden_dir / "full" / "junction.result.json")
    batch = SceneBatch.collate([scene])
    with pytest.raises(ValueError, match="shape"):
        score_proposals(torch.zeros(1, 2, 8, 2, dtype=torch.float64), batch)
    bad = torch.zeros(1, 1, 8, 3, dtype=torch.float64)
    bad[0, 0, 3, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        score_proposals(bad, batch)


def test_a_batch_of_mixed_scenes_scores_as_each_scene_alone(golden_dir):
    """Batching pads objects, polygons and centrelines to the largest scene; none of it may change a result.

    The discrete results (NC, DAC, DDC, TTC, comfort, infraction steps/objects, ego areas) must be identical; the
    continuous ones (states, progress, EP, score) agree to float64 round-off, because torch's CPU kernels evaluate
    sin/cos/atan2 with SIMD code in the body of a tensor and scalar code in its tail, so an element's last bit can
    depend on its position in the batch.
    """
    names = golden_scenes()
    scenes = [load_interchange(golden_dir / "full" / f"{n}.result.json") for n in names]
    rng = np.random.default_rng(3)
    props = []
    for n in names:
        _, _, p = _load(golden_dir, n)
        pick = p[rng.integers(len(p), size=12)]
        props.append(
            pick * torch.tensor(rng.uniform(0.7, 1.3, (12, 1, 1))) + torch.tensor(rng.normal(0, 0.4, pick.shape))
        )
    batched = score_proposals(torch.stack(props), SceneBatch.collate(scenes), keep_states=True)
    assert len({s.num_objects for s in scenes}) > 1 and len({len(s.map_rings) for s in scenes}) > 1  # padding happens
    fields = RESULT_FIELDS + (
        "progress_raw",
        "collision_time_idx",
        "collision_agent_idx",
        "ttc_time_idx",
        "ttc_agent_idx",
        "ego_areas",
        "simulated_states",
    )
    hit_nc = hit_ttc = 0
    for b, (scene, p) in enumerate(zip(scenes, props)):
        alone = score_proposals(p[None], SceneBatch.collate([scene]), keep_states=True)
        for f in fields:
            mine, ref = getattr(batched, f)[b], getattr(alone, f)[0]
            if f in ("simulated_states", "progress_raw", "ego_progress", "score"):  # continuous: round-off allowed
                torch.testing.assert_close(mine, ref, rtol=0, atol=1e-12, msg=lambda m: f"{names[b]} {f}: {m}")
            else:
                assert torch.equal(mine, ref), (names[b], f)
        for term, v in alone.comfort_terms.items():
            assert torch.equal(batched.comfort_terms[term][b], v[0]), (names[b], term)
        hit_nc += int((alone.no_at_fault_collisions < 1).sum())
        hit_ttc += int((alone.time_to_collision_within_bound < 1).sum())
    assert hit_nc > 0 and hit_ttc > 0  # the collision and TTC paths were exercised
