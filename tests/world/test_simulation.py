"""The expert and its leader search (world/simulation.py)."""

import numpy as np
import pytest
import shapely

from prodrive.geometry.polyline import PolylinePath
from prodrive.world.agents import TrackRecord
from prodrive.world.network import arc_reference
from prodrive.world.simulation import (
    DT,
    EGO_LENGTH,
    EGO_REAR_TO_CENTER,
    EGO_WIDTH,
    PED_EXTRA_GAP,
    EgoExpert,
    Obstacles,
    curve_inside_cap,
    curve_inside_profile,
    find_leader,
    project_window,
    record_obstacles,
    walkers_on_road,
)


def _obstacles(xs, ys, v=0.0, length=4.5, width=1.9, owner=None) -> Obstacles:
    n = len(xs)
    return Obstacles(
        np.asarray(xs, float),
        np.asarray(ys, float),
        np.zeros(n),
        np.full(n, length),
        np.full(n, width),
        np.full(n, v),
        np.arange(n) if owner is None else np.asarray(owner),
        np.zeros(n),
    )


STRAIGHT = PolylinePath.from_points(np.stack([np.linspace(0, 400, 201), np.zeros(201)], -1))


def test_find_leader_returns_the_bumper_gap_to_the_nearest_blocker_ahead():
    obs = _obstacles([40.0, 25.0, 30.0, -10.0], [0.0, 0.3, 6.0, 0.0], v=3.0)
    gap, v = find_leader(STRAIGHT, 10.0, 2.5, 1.0, obs, self_id=99)
    assert gap == pytest.approx(25.0 - 10.0 - 2.5 - 2.25)  # the one at 25 m; 30 m is a lane away, -10 m behind
    assert v == pytest.approx(3.0)


def test_find_leader_skips_itself_and_sees_nothing_on_an_empty_road():
    obs = _obstacles([20.0], [0.0], owner=[7])
    assert find_leader(STRAIGHT, 10.0, 2.5, 1.0, obs, self_id=7) == (np.inf, 0.0)
    assert find_leader(STRAIGHT, 10.0, 2.5, 1.0, _obstacles([], []), self_id=0)[0] == np.inf


class NoSignals:  # the ego has no stop lines, so the tile is never asked
    def is_red(self, *_):
        return False


def test_the_expert_stops_behind_a_stopped_car_without_touching_it_and_comfortably():
    ego = EgoExpert(path=STRAIGHT, s=10.0, v=13.0, v0=13.0)
    car_x = 120.0
    obs = _obstacles([car_x], [0.0], owner=[5])

    accels = []
    for n in range(300):
        ego.record(n * DT)
        ego.step(n * DT, NoSignals(), obs)
        accels.append(ego.a)
    front = ego.s + EGO_REAR_TO_CENTER + EGO_LENGTH / 2
    assert ego.v < 0.05
    assert 1.0 < car_x - 2.25 - front < 8.0  # stopped a jam distance behind the rear bumper
    assert min(accels) >= ego.a_min - 1e-9
    assert np.abs(np.diff(accels) / DT).max() <= max(ego.jerk_down, 3.0) + 1e-6


def _drive(ego: EgoExpert, obs: Obstacles, steps: int) -> np.ndarray:
    for n in range(steps):
        ego.record(n * DT)
        ego.step(n * DT, NoSignals(), obs)
    return np.array(ego.states)  # (steps, 5) x, y, heading, v, a; rear axle


def test_the_expert_nudges_past_kerb_side_cones_without_stopping_and_returns_to_its_lane():
    cones_x = 100.0 + 3.0 * np.arange(6)
    obs = _obstacles(cones_x, np.full(6, -1.2), length=0.4, width=0.4, owner=np.arange(6) + 10)
    ego = EgoExpert(path=STRAIGHT, s=10.0, v=12.0, v0=12.0)
    states = _drive(ego, obs, 250)
    assert states[:, 3].min() > 11.0  # never brakes for them
    centre_x = states[:, 0] + EGO_REAR_TO_CENTER * np.cos(states[:, 2])
    alongside = (centre_x > cones_x[0] - 5.0) & (centre_x < cones_x[-1] + 5.0)
    right_edge = states[alongside, 1] - EGO_WIDTH / 2  # heading ~0, so the box's right side
    assert right_edge.min() > -1.2 + 0.2 + 0.5  # half a metre of clearance to the cones' inner edge
    assert abs(states[-1, 1]) < 0.05 and ego.nudge is None  # back on its path once past
    assert np.abs(states[:, 2]).max() < 0.2


def test_the_expert_waits_behind_objects_it_cannot_pass_within_its_road():
    centred = _obstacles([100.0], [0.0], length=0.4, width=0.4, owner=[3])
    both_sides = _obstacles([100.0, 103.0], [-1.2, 1.2], length=0.4, width=0.4, owner=[3, 4])
    walker = _obstacles([100.0], [-1.2], length=0.6, width=0.6, owner=[3])
    walker.margin, walker.extra_gap = np.full(1, 1.5), np.full(1, 2.0)
    for obs in (centred, both_sides, walker):
        ego = EgoExpert(path=STRAIGHT, s=10.0, v=12.0, v0=12.0)
        states = _drive(ego, obs, 300)
        assert states[-1, 3] < 0.05 and states[-1, 0] < 100.0
        assert np.abs(states[:, 1]).max() < 1e-9  # no shift


def test_every_family_event_is_registered_and_an_unknown_event_is_refused():
    from prodrive.maps.api import MapAPI
    from prodrive.world.scenario import EVENT_REGISTRY, FAMILY_EVENTS, build_log_world
    from prodrive.world.tiles import build_tile

    assert {e for evs in FAMILY_EVENTS.values() for e in evs} <= set(EVENT_REGISTRY)
    tile = build_tile(np.random.default_rng(0), "straight", np.zeros(2), 10_000, 200.0, "EPSG:32611")
    with pytest.raises(ValueError, match="unknown event"):
        build_log_world(np.random.default_rng(0), tile, MapAPI.from_layers("us-ma-boston", tile.layers), 16, ["meteor"])


def test_a_scripted_braking_leader_stops_and_drives_on_with_limited_jerk():
    from prodrive.world.agents import TrackRecord
    from prodrive.world.scenario import _script

    steps = 150
    rec = TrackRecord(
        "t",
        "vehicle",
        4.5,
        1.9,
        1.6,
        np.zeros((steps, 4)),
        np.zeros(steps, bool),
        np.zeros(steps),
        np.zeros(steps, np.int8),
    )
    _script(rec, STRAIGHT, 20.0, 10.0, 10.0, steps, accel_fn=lambda t, v: -4.0 if 2.0 <= t < 6.0 else None)
    v = rec.xyhv[:, 3]
    assert rec.valid.all() and v.min() == 0.0 and v[-1] > 3.0  # stopped, then drove on
    assert np.abs(np.diff(rec.accel) / DT).max() <= 5.0 + 1e-9
    assert (np.diff(rec.xyhv[:, 0]) >= -1e-12).all()  # never reverses


def _bend(radius: float) -> PolylinePath:
    """80 m straight, a 30 m curvature ramp, a 90 degree arc of ``radius`` (left +), the ramp back, 80 m straight."""
    ramp = [(3.0, (k + 0.5) / 10 / radius) for k in range(10)]
    segments = [(80.0, 0.0), *ramp, (np.pi / 2 * abs(radius), 1.0 / radius), *ramp[::-1], (80.0, 0.0)]
    return PolylinePath.from_points(arc_reference(np.zeros(2), 0.0, segments, step=1.0))


def test_the_inward_shift_fits_the_lane_and_is_capped():
    assert curve_inside_cap(3.0) == pytest.approx((3.0 - EGO_WIDTH) / 2 - 0.1)
    assert curve_inside_cap(3.9) == pytest.approx(0.5)
    assert curve_inside_cap(2.3) == 0.0


@pytest.mark.parametrize("radius", [50.0, -50.0, 120.0])
def test_the_line_through_a_bend_keeps_to_its_inside_and_eases_in_and_out(radius):
    path, cap = _bend(radius), curve_inside_cap(3.5)
    profile = curve_inside_profile(path, cap)
    mid = 80.0 + 30.0 + np.pi / 4 * abs(radius)  # the middle of the arc
    offset_mid = float(profile.at(mid)[0])
    assert np.sign(offset_mid) == np.sign(radius)  # towards the inside
    assert abs(offset_mid) == pytest.approx(cap * min(1.0, 45.0 / abs(radius)), rel=0.02)
    assert abs(float(profile.at(20.0)[0])) < 1e-9 and abs(float(profile.at(path.length - 10.0)[0])) < 1e-9
    assert np.abs(profile.offset).max() <= cap + 1e-12
    assert np.abs(profile.slope).max() < 0.03  # eased in: the heading change it adds stays below 2 degrees


def test_the_expert_drives_the_inside_line_without_jumps_and_returns_to_the_centre():
    path = _bend(50.0)
    ego = EgoExpert(path=path, s=5.0, v=10.0, v0=10.0, curve_inside=curve_inside_cap(3.5))
    states = _drive(ego, _obstacles([], []), 320)
    s, lateral, _ = project_window(path, 0.0, path.length, states[:, :2])
    expected = ego.inside_profile().at(s)[0]
    assert np.abs(lateral - expected).max() < 0.02
    assert lateral.max() > 0.3  # it did cut in
    assert np.abs(np.diff(lateral)).max() < 0.05  # no step
    assert abs(lateral[-1]) < 0.01 and s[-1] > 80.0 + 60.0 + np.pi / 2 * 50.0  # on the centre line after the bend


def test_a_lane_change_without_room_at_speed_waits_in_its_lane_instead_of_jumping():
    # a stopped car 50 m ahead: 38 m of room, less than the 54 m a lane change at 12 m/s needs
    left = PolylinePath.from_points(STRAIGHT.xy + np.array([0.0, 3.5]))
    ego = EgoExpert(path=STRAIGHT, s=10.0, v=12.0, v0=12.0, adjacent_paths={0: left, 1: STRAIGHT}, lane_index=1)
    obs = _obstacles([10.0 + EGO_REAR_TO_CENTER + 50.0], [0.0], owner=[5])
    states = _drive(ego, obs, 300)
    assert np.abs(states[:, 1]).max() < 1e-9  # never teleports sideways into the free lane
    front = states[-1, 0] + EGO_REAR_TO_CENTER + EGO_LENGTH / 2
    assert states[-1, 3] < 0.05 and 1.0 < obs.x[0] - 2.25 - front < 8.0  # it stops behind the car instead


def _junction_log(seed: int, family: str, event: str = "crossing_traffic"):
    """(tile, map API, simulated log world) of a 60-frame junction log with one event."""
    from prodrive.maps.api import MapAPI
    from prodrive.world.scenario import build_log_world
    from prodrive.world.tiles import build_tile

    tile = build_tile(np.random.default_rng([seed, 1]), family, np.zeros(2), 10_000, 520.0, "EPSG:32611", "varied")
    api = MapAPI.from_layers("us-ma-boston", tile.layers)
    return tile, api, build_log_world(np.random.default_rng([seed, 2]), tile, api, 60, [event])


def test_the_egos_signal_turns_green_around_its_arrival_at_the_stop_line():
    from prodrive.maps.api import MapAPI
    from prodrive.world.scenario import (
        EGO_GREEN_WINDOW,
        lane_sequence_path,
        phase_ego_green,
        speed_limits_and_stop_lines,
    )
    from prodrive.world.tiles import build_tile

    for seed in range(6):
        tile = build_tile(np.random.default_rng(seed), "cross_junction", np.zeros(2), 10_000, 400.0, "EPSG:32611")
        api = MapAPI.from_layers("us-ma-boston", tile.layers)
        _, spans = lane_sequence_path(api, tile.ego_lane_ids)
        _, stops = speed_limits_and_stop_lines(api, tile, spans)
        s_stop, conn = stops[0]
        s_ego, v_ego = s_stop - 60.0, 12.0
        phased = phase_ego_green(np.random.default_rng(seed), tile, stops, s_ego, v_ego)
        t_arrive = 60.0 / v_ego
        ts = np.arange(t_arrive + EGO_GREEN_WINDOW[0] - 0.05, t_arrive + EGO_GREEN_WINDOW[1] + 0.05, 0.01)
        red = np.array([phased.is_red(conn, t) for t in ts])
        onsets = ts[1:][red[:-1] & ~red[1:]]
        assert len(onsets) == 1, seed  # one green onset inside the window (the cycle is longer than the window)
        assert phased.green_time == tile.green_time and phased.lights == tile.lights  # only the offset moves


def test_a_junction_log_is_driven_through_within_the_log():
    # cross junctions whose route turns: with a random signal offset, 7-10 s greens and a queue ahead, the ego of
    # these three logs stood at the red light or in the queue until the 30 s log ended (72-92 m, no turn)
    for seed in (2, 4, 6):
        tile, _, world = _junction_log(seed, "cross_junction")
        assert tile.connector_turn[tile.ego_lane_ids[1]] != "straight"
        e = world.ego_states
        travelled = float(np.linalg.norm(np.diff(e[:, :2], axis=0), axis=1).sum())
        turned = abs(float(np.unwrap(e[:, 2])[-1] - e[0, 2]))
        assert travelled > 150.0 and turned > np.radians(60.0), seed


def test_turn_speed_caps_cover_the_connector_and_hold_past_its_end():
    from prodrive.world.simulation import TURN_EXIT_HOLD, turn_speed_caps

    # straight 30 m, a quarter circle of radius 15 m, straight 30 m
    a = np.linspace(0.0, np.pi / 2, 60)
    arc = np.stack([30.0 + 15.0 * np.sin(a), -15.0 * (1 - np.cos(a))], -1)
    pts = np.concatenate(
        [
            np.stack([np.arange(0.0, 30.0, 1.0), np.zeros(30)], -1),
            arc,
            arc[-1] + np.stack([np.zeros(30), -np.arange(1.0, 31.0)], -1),
        ]
    )
    path = PolylinePath.from_points(pts)
    span = (30.0, 30.0 + 15.0 * np.pi / 2)
    caps = turn_speed_caps(path, span, a_lat=1.2)
    assert caps and min(v for _, _, v in caps) == pytest.approx(np.sqrt(1.2 * 15.0), rel=0.1)
    assert min(a for a, _, _ in caps) >= span[0] - 4.0 and min(a for a, _, _ in caps) < span[0] + 4.0
    assert max(b for _, b, _ in caps) == pytest.approx(span[1] + TURN_EXIT_HOLD, abs=4.0)
    assert turn_speed_caps(path, (0.0, 25.0)) == []  # a straight connector gets no cap


@pytest.mark.parametrize("family,seed", [("t_junction", 7), ("cross_junction", 4)])
def test_the_scorer_keeps_the_tracked_replay_of_a_right_turn_on_the_road(family, seed):
    # navsim's replay of a turn starts with zero steering, runs wide, then overshoots to the inside kerb at the exit;
    # when the expert turned at 3 m/s^2 and up to 7 m/s the scorer faulted the logged human on DAC in 6 scenes of
    # each of these right turns (benchmarks/junction_turns.py --old-turns; docs/world.md)
    from prodrive.evaluation.curation import judge_expert
    from prodrive.world.calibration import build_camera_rig
    from prodrive.world.frames import build_frames

    tile, api, world = _junction_log(seed, family, "crossing_traffic" if seed % 2 == 0 else "ped_crosswalk")
    assert tile.connector_turn[tile.ego_lane_ids[1]] == "right"
    assert abs(float(np.unwrap(world.ego_states[:, 2])[-1] - world.ego_states[0, 2])) > np.radians(60.0)
    frames = build_frames(
        np.random.default_rng([seed, 3]),
        world,
        "2021.05.03.00.47.06_veh-11_00000_00099",
        "us-ma-boston",
        1_620_000_000_000_000,
        build_camera_rig(64, 32),
        vehicle_name="veh-11",
    )
    # the scenes around the turn: frames from 8 s before to 8 s after the middle of the heading change
    h = np.unwrap(world.ego_states[:, 2])
    mid = int(np.argmin(np.abs(h - (h[0] + h[-1]) / 2))) // 5  # 10 Hz step -> 2 Hz frame
    window = frames[max(0, mid - 16) : mid + 16]
    verdict = judge_expert(window, api)
    assert len(verdict.human_pdms) == len(window) - 13  # every scene of the window was scored
    assert not [t for t, f in verdict.faults.items() if "drivable_area_compliance" in f]


def _walker(y: float, v: float = 1.2, steps: int = 100) -> TrackRecord:
    """A pedestrian walking along +x at height ``y`` from x = 30 m."""
    xyhv = np.stack([30.0 + v * DT * np.arange(steps), np.full(steps, y), np.zeros(steps), np.full(steps, v)], -1)
    z = np.zeros(steps)
    return TrackRecord("ab" * 8, "pedestrian", 0.6, 0.6, 1.7, xyhv, np.ones(steps, bool), z, z.astype(int))


def test_a_walker_strolling_beside_the_kerb_lane_does_not_hold_the_expert_up_but_one_on_the_road_does():
    road = shapely.box(-10.0, -1.75, 400.0, 5.25)  # the ego's lane |y| < 1.75 and the one to its left
    stroller, crossing = _walker(-3.35), _walker(-1.6)  # 1.6 m beyond the kerb; at the kerb's edge
    on_road = walkers_on_road(road, [stroller, crossing])
    assert not on_road[id(stroller)].any() and on_road[id(crossing)].all()
    half_l, half_w = EGO_LENGTH / 2, EGO_WIDTH / 2
    lead = lambda obs: find_leader(STRAIGHT, 10.0, half_l, half_w, obs, -1, 0.5)  # noqa: E731  (the expert's margin)
    assert lead(record_obstacles([stroller], 0, (0.0,), on_road))[0] == np.inf
    # without the road test (the walker margin everywhere) the stroller was a leader the expert crawled behind
    assert np.isfinite(lead(record_obstacles([stroller], 0, (0.0,)))[0])
    gap, v = lead(record_obstacles([crossing], 0, (0.0,), on_road))
    assert gap == pytest.approx(30.0 - 10.0 - half_l - 0.3 - PED_EXTRA_GAP) and v == pytest.approx(1.2)


@pytest.mark.parametrize("anticipation", [0.0, 3.5])
def test_the_expert_brakes_for_a_walker_only_as_far_ahead_as_it_anticipates(anticipation):
    from prodrive.maps.api import MapAPI
    from prodrive.world.scenario import lane_sequence_path
    from prodrive.world.simulation import simulate
    from prodrive.world.tiles import build_tile

    tile = build_tile(np.random.default_rng([3, 1]), "straight", np.zeros(2), 10_000, 520.0, "EPSG:32611", "varied")
    path, _ = lane_sequence_path(MapAPI.from_layers("us-ma-boston", tile.layers), tile.ego_lane_ids)
    steps, t_walk = 100, 3.0  # the walker stands 6 m right of the ego's lane, then crosses it at 1.4 m/s
    t = DT * np.arange(steps)
    lateral = np.clip(-6.0 + 1.4 * (t - t_walk), -6.0, None)  # [m] left of the ego's path
    x, y, h = path.interpolate(100.0)
    xyhv = np.stack(
        [x - lateral * np.sin(h), y + lateral * np.cos(h), np.full(steps, h + np.pi / 2), 1.4 * (t >= t_walk)], 1
    )
    walker = TrackRecord(
        "walker", "pedestrian", 0.6, 0.6, 1.8, xyhv, np.ones(steps, bool), np.zeros(steps), np.zeros(steps, np.int8)
    )
    ego = EgoExpert(path=path, s=30.0, v=10.0, v0=10.0)
    simulate(tile, ego, [], [walker], steps, anticipation)
    a = np.asarray(ego.states)[:, 4]  # (steps,) the expert's acceleration [m/s^2]
    assert a.min() < -0.5
    first = int(np.argmax(a < -0.5)) * DT  # [s] when it first brakes
    if anticipation == 0.0:
        assert first > t_walk + 1.0  # it reacts once the walker nears its lane
    else:
        assert first < t_walk  # it brakes for a step into the road that has not begun


def test_the_uniform_driver_is_the_expert_every_earlier_world_drove_with():
    from prodrive.world.simulation import EGO_LATERAL_ACCEL, DriverStyle

    style, ego = DriverStyle(), EgoExpert(path=STRAIGHT, s=0.0, v=0.0, v0=10.0)
    # the constants of the expert before driver styles existed (headway, acceleration, braking, bend look-ahead)
    assert (ego.T, ego.a_max, ego.b, ego.curve_brake) == (1.5, 1.5, 2.0, 1.5)
    assert (style.headway, style.accel, style.decel, style.curve_brake) == (ego.T, ego.a_max, ego.b, ego.curve_brake)
    assert style.speed_factor == 1.0 and style.curve_lateral_accel == EGO_LATERAL_ACCEL == 3.5


def _following_gap(style) -> float:
    """[m] bumper gap the expert of ``style`` settles at behind a car that drives at 8 m/s on a straight."""
    from prodrive.maps.api import MapAPI
    from prodrive.world.scenario import lane_sequence_path
    from prodrive.world.simulation import simulate
    from prodrive.world.tiles import build_tile

    tile = build_tile(np.random.default_rng([3, 1]), "straight", np.zeros(2), 10_000, 520.0, "EPSG:32611", "varied")
    path, _ = lane_sequence_path(MapAPI.from_layers("us-ma-boston", tile.layers), tile.ego_lane_ids)
    steps = 400
    s_lead = 80.0 + 8.0 * DT * np.arange(steps)
    pose = path.interpolate(s_lead)
    xyhv = np.concatenate([pose, np.full((steps, 1), 8.0)], 1)
    lead = TrackRecord("lead", "vehicle", 4.5, 1.9, 1.6, xyhv, np.ones(steps, bool), np.zeros(steps), np.zeros(steps))
    ego = EgoExpert(path=path, s=40.0, v=8.0, v0=13.0, T=style.headway, a_max=style.accel, b=style.decel)
    simulate(tile, ego, [], [lead], steps, 0.0)
    return float(s_lead[-1] - (ego.s + EGO_REAR_TO_CENTER) - EGO_LENGTH / 2 - 4.5 / 2)


def test_drawn_drivers_lie_in_their_ranges_and_a_longer_headway_follows_further_back():
    from prodrive.world.simulation import DRIVER_STYLE_RANGES, DriverStyle

    rng = np.random.default_rng(0)
    styles = [DriverStyle.draw(rng) for _ in range(200)]
    for name, (lo, hi) in DRIVER_STYLE_RANGES.items():
        values = np.array([getattr(s, name) for s in styles])
        assert lo <= values.min() and values.max() <= hi and values.std() > 0.2 * (hi - lo), name
    assert styles[0].record().keys() == DRIVER_STYLE_RANGES.keys()
    close, far = (_following_gap(DriverStyle(headway=t)) for t in (1.0, 2.0))
    # IDM's equilibrium gap s0 + v T: 8 m more at 8 m/s for one more second of headway
    assert far - close == pytest.approx(8.0, abs=1.5) and close > 2.0 + 8.0 * 1.0 - 1.5


def _straight_log(seed: int, events: list[str], **kw):
    """(tile, simulated 60-frame log world) on a straight road tile."""
    from prodrive.maps.api import MapAPI
    from prodrive.world.scenario import build_log_world
    from prodrive.world.tiles import build_tile

    tile = build_tile(np.random.default_rng([seed, 1]), "straight", np.zeros(2), 10_000, 520.0, "EPSG:32611", "varied")
    api = MapAPI.from_layers("us-ma-boston", tile.layers)
    return tile, build_log_world(np.random.default_rng([seed, 2]), tile, api, 60, events, **kw)


def test_a_stop_and_go_leader_brakes_again_and_again_and_the_expert_follows_without_contact():
    from prodrive.world.checks import expert_collisions

    for seed in (0, 1, 2):
        _, world = _straight_log(seed, ["lead_brake"], anticipation=1.0, leader_braking="stop_and_go")
        onsets = world.info["lead_brake_onsets"]
        assert len(onsets) >= 2, seed  # several brake onsets in one 30 s log
        assert world.info["lead_brake_time"] == pytest.approx(onsets[0], abs=0.11)
        leader = world.tracks[0]
        assert leader.braking[[round(t / 0.1) + 3 for t in onsets]].all(), seed  # brake lights show every onset
        assert not expert_collisions(world), seed
        a = world.ego_states[:, 4]  # (S,) the expert's acceleration [m/s^2]
        # the ego's acceleration reverses several times: braking phases alternate with pulling away
        signs = np.sign(np.where(np.abs(a) > 0.5, a, 0.0))
        changes = np.count_nonzero(np.diff(signs[signs != 0]))
        assert changes >= 2, seed


def test_the_default_leader_brakes_once_and_the_option_is_checked_and_recorded_only_where_set():
    from prodrive.errors import ConfigError
    from prodrive.world.config import config_record, world_config

    _, world = _straight_log(0, ["lead_brake"])
    assert "lead_brake_onsets" not in world.info  # the once-braking leader of every earlier world
    assert "leader_braking" not in config_record(world_config("small"))
    assert config_record(world_config("small", leader_braking="stop_and_go"))["leader_braking"] == "stop_and_go"
    with pytest.raises(ConfigError, match="leader_braking 'sometimes'"):
        world_config("ci", leader_braking="sometimes")


def test_a_cautious_driver_takes_the_same_junction_turn_slower():
    from prodrive.maps.api import MapAPI
    from prodrive.world.scenario import build_log_world, lane_sequence_path
    from prodrive.world.simulation import DriverStyle
    from prodrive.world.tiles import build_tile

    tile = build_tile(
        np.random.default_rng([3, 1]), "t_junction", np.zeros(2), 10_000, 520.0, "EPSG:32611", turn_share=1.0
    )
    api = MapAPI.from_layers("us-ma-boston", tile.layers)
    path, spans = lane_sequence_path(api, tile.ego_lane_ids)
    s0, s1 = spans[1][:2]

    def turning_speed(a_lat):  # the expert's highest speed in the middle third of the turn connector [m/s]
        w = build_log_world(
            np.random.default_rng([3, 2]),
            tile,
            api,
            60,
            ["crossing_traffic"],
            style=DriverStyle(turn_lateral_accel=a_lat),
        )
        s = path.project(w.ego_states[:, :2])[0]
        on = (s > s0 + (s1 - s0) / 3) & (s < s1 - (s1 - s0) / 3)
        assert on.sum() > 5  # the log reaches and drives the turn
        return float(w.ego_states[on, 3].max())

    fast, slow = turning_speed(1.2), turning_speed(0.5)
    assert slow < 0.8 * fast  # the turn's radius no longer sets one speed (sqrt(0.5 / 1.2) = 0.65)


def test_a_slowdown_ramps_the_desired_speed_down_holds_and_recovers():
    from prodrive.world.agents import SLOWDOWN_RAMPS, slowdown_factor

    down, hold, up = SLOWDOWN_RAMPS
    sd = ((10.0, 0.3),)
    assert slowdown_factor(sd, 9.0) == 1.0 and slowdown_factor(sd, 10.0 + down + hold + up + 0.1) == 1.0
    assert slowdown_factor(sd, 10.0 + down / 2) == pytest.approx(0.65)
    assert slowdown_factor(sd, 10.0 + down + hold / 2) == pytest.approx(0.3)
    assert slowdown_factor(sd, 10.0 + down + hold + up / 2) == pytest.approx(0.65)
    assert slowdown_factor(((10.0, 0.3), (11.0, 0.5)), 12.0) == pytest.approx(1.0 - 0.7 * 2.0 / down)  # lowest wins


def test_stop_and_go_traffic_keeps_the_traffic_of_the_log_and_makes_it_slow_down_again_and_again():
    from prodrive.world.checks import expert_collisions

    _, steady = _straight_log(5, ["static_objects"], anticipation=1.0)
    _, sg = _straight_log(5, ["static_objects"], anticipation=1.0, leader_braking="stop_and_go")
    bg = [t for t in sg.tracks if not t.scripted]
    assert bg and len(bg) == len([t for t in steady.tracks if not t.scripted])

    # the same cars start where they started (the slow-downs come from a child stream of the log's generator)
    def start(w):  # the background cars' first recorded positions
        return sorted(tuple(np.round(t.xyhv[t.valid][0, :2], 6)) for t in w.tracks if not t.scripted and t.valid[0])

    assert start(sg) == start(steady)
    moving = [t for t in bg if t.valid.sum() > 100 and t.xyhv[t.valid, 3].max() > 5.0]
    # a car that drives most of the log slows to under 70 % of its top speed at least once and speeds up again
    dips = [t for t in moving if t.xyhv[t.valid, 3].min() < 0.7 * t.xyhv[t.valid, 3].max()]
    assert len(dips) >= len(moving) // 2
    assert not expert_collisions(sg)
