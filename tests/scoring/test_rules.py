"""Hand-built micro-scenes with known answers, one per rule and quirk of docs/scoring.md."""

import math

import numpy as np
import pytest
import torch

from prodrive.scoring import PDMScorerConfig, SceneBatch, ScoringMode, pdm_score, score_proposals
from prodrive.scoring.geometry import agent_relative_angle, is_agent_ahead, is_agent_behind

from .conftest import box, micro_scene, straight


def _moving(x0: float, v: float, y: float = 0.0, **kw):
    return lambda t: box(x0 + v * 0.1 * t, y, **kw)


def test_free_road_scores_one():
    r = pdm_score(straight(8.0), micro_scene())
    assert r["score"] == pytest.approx(1.0) and r["no_at_fault_collisions"] == 1.0


def test_active_front_collision_with_a_vehicle_zeroes_nc():
    scene = micro_scene([("lead", "vehicle", True, [2.0, 0.0], _moving(20.0, 2.0))])
    r = pdm_score(straight(8.0), scene)
    assert r["no_at_fault_collisions"] == 0.0 and r["score"] == 0.0


def test_hitting_a_static_object_halves_nc_and_gates_progress():
    scene = micro_scene([("cone", "traffic_cone", False, None, lambda t: box(20.0, 0.0, length=0.5, width=0.5))])
    r = pdm_score(straight(8.0), scene)
    assert r["no_at_fault_collisions"] == 0.5
    res = score_proposals(torch.tensor(straight(8.0))[None, None], SceneBatch.collate([scene]))
    # EP uses progress * NC * DAC = half the progress; PDM-Closed (straight through the cone too) is gated the same
    assert float(res.multiplicative[0, 0]) == 0.5


def test_rear_end_by_a_faster_vehicle_is_not_at_fault_but_fails_ttc():
    """docs/scoring.md, quirk 2: the future centroid of a car closing from behind is 'ahead' of the current rear
    axle.
    """
    scene = micro_scene([("fast", "vehicle", True, [14.0, 0.0], _moving(-12.0, 14.0))])
    r = pdm_score(straight(8.0), scene)
    assert r["no_at_fault_collisions"] == 1.0
    assert r["time_to_collision_within_bound"] == 0.0


def test_lateral_contact_is_at_fault_only_when_in_multiple_lanes():
    # a car drifting into the ego from the left lane while the ego keeps its lane: not at fault
    drift = lambda t: box(10.0 + 0.8 * t, 3.5 - min(t, 20) * 0.1, 0.0)  # noqa: E731
    one_lane = pdm_score(straight(8.0), micro_scene([("side", "vehicle", True, [8.0, -1.0], drift)]))
    assert one_lane["no_at_fault_collisions"] == 1.0
    # the ego changes lanes into a car driving beside it: lateral contact while straddling two lanes, at fault
    beside = lambda t: box(3.0 + 0.8 * t, 3.5)  # noqa: E731
    change = pdm_score(straight(8.0, lateral=3.5), micro_scene([("beside", "vehicle", True, [8.0, 0.0], beside)]))
    assert change["no_at_fault_collisions"] == 0.0


def test_stopped_ego_is_never_at_fault():
    scene = micro_scene([("pusher", "vehicle", True, [3.0, 0.0], _moving(-5.0, 3.0))], speed=0.0, pdm_speed=0.0)
    r = pdm_score(np.zeros((8, 3)), scene)
    assert r["no_at_fault_collisions"] == 1.0


def test_collisions_at_t0_are_not_exempt():
    """docs/scoring.md, quirk 4: a static object already overlapping the ego at t = 0 counts."""
    scene = micro_scene(
        [("barrier", "barrier", False, None, lambda t: box(3.5, 0.0, length=0.6, width=3.0) if t == 0 else None)]
    )
    res = score_proposals(torch.tensor(straight(8.0))[None, None], SceneBatch.collate([scene]))
    assert float(res.no_at_fault_collisions[0, 0]) == 0.5 and int(res.collision_time_idx[0, 0]) == 0


def test_red_light_tokens_are_ignored_by_nc_and_ttc():
    """docs/scoring.md, quirk 16: a substring match on 'red_light'."""
    scene = micro_scene(
        [("red_light_123", "generic_object", False, None, lambda t: box(15.0, 0.0, length=1.0, width=3.5))]
    )
    r = pdm_score(straight(8.0), scene)
    assert r["no_at_fault_collisions"] == 1.0 and r["time_to_collision_within_bound"] == 1.0


def test_leaving_the_road_fails_dac_and_a_corner_on_the_boundary_is_outside():
    r = pdm_score(straight(8.0, lateral=-6.0), micro_scene())
    assert r["drivable_area_compliance"] == 0.0 and r["score"] == 0.0
    # ego at y such that its right corners lie exactly on the road's right edge (y = -1.75): outside (docs/scoring.md,
    # quirk 8)
    scene = micro_scene(speed=0.0, pdm_speed=0.0)
    scene.ego_state[1] = -1.75 + 1.1485
    res = score_proposals(torch.zeros(1, 1, 8, 3, dtype=torch.float64), SceneBatch.collate([scene]), keep_states=True)
    assert bool(res.ego_areas[0, 0, 0, 1]) is True  # NON_DRIVABLE_AREA at t = 0


def test_driving_in_the_oncoming_lane_lowers_ddc_but_not_the_score():
    r = pdm_score(straight(8.0, lateral=3.5), micro_scene(lanes=1))
    assert r["driving_direction_compliance"] < 1.0
    assert r["score"] > 0.0  # DDC has weight 0 in v1.1


def test_ep_is_normalised_pairwise_by_pdm_closed_with_the_5m_rule():
    scene = micro_scene(pdm_speed=10.0)
    slow = pdm_score(straight(5.0), scene)
    assert 0.0 < slow["ego_progress"] < 1.0
    fast = pdm_score(straight(12.0), scene)
    assert fast["ego_progress"] == 1.0
    # both barely move: max gated progress <= 5 m, so EP = 1
    tiny = micro_scene(speed=0.0, pdm_speed=0.0)
    assert pdm_score(straight(0.5), tiny)["ego_progress"] == 1.0


def test_the_tracked_trajectory_is_scored_not_the_requested_one():
    """docs/scoring.md, quirk 1: a request to stop instantly from 8 m/s still travels ~8.8 m and fails comfort."""
    res = score_proposals(torch.zeros(1, 1, 8, 3, dtype=torch.float64), SceneBatch.collate([micro_scene()]))
    assert float(res.progress_raw[0, 0]) == pytest.approx(8.76, abs=0.05)
    assert float(res.comfort[0, 0]) == 0.0 and not bool(res.comfort_terms["lon_accel"][0, 0])


def test_ignore_lists_are_permanent_per_proposal():
    """docs/scoring.md, quirk 5: after a not-at-fault (rear) contact, a later front contact with the same object is
    ignored.
    """

    def fn(t):  # rear-ends the ego at t = 0..5, then sits in front of the ego's path
        return box(-4.0 + 1.2 * t, 0.0) if t < 6 else box(30.0, 0.0)

    scene = micro_scene([("bumper", "vehicle", True, [12.0, 0.0], fn)])
    r = pdm_score(straight(8.0), scene)
    assert r["no_at_fault_collisions"] == 1.0


def test_stopped_track_classification_uses_the_first_seen_speed():
    """docs/scoring.md, quirk 6: a car seen stopped first is a stopped track for the whole horizon, even when it
    moves later.
    """
    scene = micro_scene(
        [("car", "vehicle", True, [0.0, 0.0], lambda t: box(25.0 if t < 20 else 25.0 - 0.3 * (t - 20), 0.0))]
    )
    r = pdm_score(straight(8.0), scene)
    assert r["no_at_fault_collisions"] == 0.0


def test_ttc_skip_below_stopped_speed_does_not_ignore_the_token():
    """docs/scoring.md, quirk 3: 5e-3 m/s '<' for TTC, 0.05 m/s '<=' for collisions."""
    scene = micro_scene([("wall", "vehicle", True, [0.0, 0.0], lambda t: box(4.0, 0.0))], speed=0.004, pdm_speed=0.0)
    r = pdm_score(np.zeros((8, 3)), scene)
    assert r["time_to_collision_within_bound"] == 1.0  # ego below 5e-3 m/s: TTC hits are skipped


def test_unclamped_arccos_gives_nan_and_neither_ahead_nor_behind():
    """docs/scoring.md, quirk 15: no clamping; a dot product of 1 + eps gives NaN, and NaN compares false."""
    ego = torch.tensor([0.0, 0.0, 0.7], dtype=torch.float64)
    # find a point on the heading line where the rounded dot product exceeds 1
    found = None
    for d in np.linspace(1.0, 50.0, 5000):
        p = torch.tensor([d * math.cos(0.7), d * math.sin(0.7)], dtype=torch.float64)
        if torch.isnan(agent_relative_angle(ego, p)):
            found = p
            break
    assert found is not None
    assert not bool(is_agent_ahead(ego, found)) and not bool(is_agent_behind(ego, found))


def test_stable_mode_differs_from_navsim_mode_only_slightly():
    scene = micro_scene([("lead", "vehicle", True, [6.0, 0.0], _moving(30.0, 6.0))])
    props = torch.tensor(np.stack([straight(7.0), straight(8.0, 3.5), straight(6.0, -1.0)]))[None]
    a = score_proposals(props, SceneBatch.collate([scene]), PDMScorerConfig(mode=ScoringMode.NAVSIM), keep_states=True)
    b = score_proposals(props, SceneBatch.collate([scene]), PDMScorerConfig(mode=ScoringMode.STABLE), keep_states=True)
    diff = (a.simulated_states - b.simulated_states).abs().max()
    assert 0.0 < float(diff) < 0.5


def test_the_compiled_rollout_gives_the_states_of_the_eager_tracker_bicycle_step():
    from prodrive.scoring.simulate import simulate

    g = torch.Generator().manual_seed(0)
    ref = torch.cumsum(torch.rand(12, 41, 3, dtype=torch.float64, generator=g) * torch.tensor([1.0, 0.3, 0.05]), 1)
    init = torch.zeros(12, 11, dtype=torch.float64)
    init[:, 3] = torch.linspace(0.0, 12.0, 12)
    init[:, 2] = ref[:, 0, 2]
    fused = simulate(ref, init, fused=True)
    step = simulate(ref, init, fused=False)
    assert torch.allclose(fused, step, rtol=0, atol=1e-12)


def test_a_failed_cholesky_fit_is_reported_and_solved_with_the_pseudo_inverse():
    from prodrive.scoring.tracker import _solve_spd

    good = torch.eye(3, dtype=torch.float64)[None] * 2.0
    bad = torch.tensor([[[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]], dtype=torch.float64)  # indefinite
    rhs = torch.ones(2, 3, dtype=torch.float64)
    with pytest.warns(RuntimeWarning, match="1 of 2 velocity/curvature fits"):
        out = _solve_spd(torch.cat([good, bad]), rhs, "cholesky")
    assert torch.allclose(out[0], rhs[0] / 2.0)
    assert torch.allclose(out[1], torch.linalg.pinv(bad[0], hermitian=True) @ rhs[1])


def test_a_path_stack_interpolates_each_proposal_as_its_own_path():
    from prodrive.scoring.pdm_closed import DiscretePath, PathStack

    rng = np.random.default_rng(1)
    s = np.linspace(0, 60, 40)
    centre = DiscretePath(np.stack([s, 0.02 * s**2, np.arctan(0.04 * s)], 1))
    s2 = np.linspace(0, 25, 11)  # another scene's, shorter path: padded in the stack
    other = DiscretePath(np.stack([100.0 - s2, 5.0 + 0.1 * s2, np.full_like(s2, np.pi - 0.1)], 1))
    paths = [centre, centre.parallel(-1.0), centre.parallel(1.0), other, other.parallel(1.0)]
    stack = PathStack(paths)
    rows = np.repeat(np.arange(len(paths)), 6)
    d = np.concatenate([[-1.0, 0.0, 1e-6, 20.0, paths[r].length, paths[r].length + 5] for r in range(len(paths))])
    d = d + np.where(rng.random(len(d)) < 0.5, 0.0, rng.uniform(0, 1e-3, len(d)))
    got = stack.interpolate(rows, d)
    for k in range(len(d)):
        assert np.array_equal(got[k], paths[rows[k]].interpolate(d[k : k + 1])[0])


def test_multiple_lanes_from_sparse_hits_matches_the_dense_lane_count():
    """The ego-in-multiple-lanes flag (corners in more than one lane, no lane holding all four) from the sparse
    (state, corner, lane) hits, in any order, equals the dense count over a (state, corner, lane) table."""
    from prodrive.scoring.metrics import _multiple_lanes

    g = torch.Generator().manual_seed(0)
    for _ in range(100):
        states, lanes = int(torch.randint(1, 40, (1,), generator=g)), int(torch.randint(1, 9, (1,), generator=g))
        table = torch.rand(states, 4, lanes, generator=g) < torch.rand(1, generator=g)  # corner c of state s in lane l
        s, c, lane = torch.nonzero(table, as_tuple=True)
        order = torch.randperm(len(s), generator=g)
        expected = (table.any(1).sum(-1) > 1) & ~table.all(1).any(-1)
        got = _multiple_lanes(s[order], c[order], lane[order], states, lanes)
        assert torch.equal(got, expected)


def test_a_batch_of_row_groups_tracks_each_group_bit_for_bit_as_its_own_call():
    from prodrive.scoring.simulate import simulate

    g = torch.Generator().manual_seed(1)
    groups, rows = 12, 15  # e.g. 12 scenes' 15 PDM-Closed proposals
    ref = torch.cumsum(
        torch.rand(groups * rows, 41, 3, dtype=torch.float64, generator=g) * torch.tensor([1.0, 0.4, 0.08]), 1
    )
    init = torch.zeros(groups * rows, 11, dtype=torch.float64)
    init[:, 3] = torch.rand(groups * rows, dtype=torch.float64, generator=g) * 12.0
    init[:, 2] = ref[:, 0, 2] + 0.1
    alone = torch.cat([simulate(ref[i : i + rows], init[i : i + rows]) for i in range(0, groups * rows, rows)])
    for fused in (True, False):
        assert torch.equal(simulate(ref, init, fused=fused, row_group=rows), alone)
