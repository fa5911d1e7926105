"""benchmarks/collision_partners.py: which object a planner's fault involves, and whether the lane leader slows."""

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import collision_partners as cp  # noqa: E402

EGO = [100.0, 50.0, math.pi / 2, 8.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # heading north


def _box(x: float, y: float) -> list[list[float]]:
    return [[x - 1.0, y - 2.0], [x + 1.0, y - 2.0], [x + 1.0, y + 2.0], [x - 1.0, y + 2.0]]


def _block(positions: list[tuple[float, float]], velocity: tuple[float, float], heading: float, kind="vehicle"):
    """One object at ``positions[t]`` (global) per 0.1-s frame, its t = 0 velocity and heading repeated (as cached)."""
    frames = [
        [
            {
                "token": "o",
                "type": kind,
                "polygon": _box(x, y),
                "unique_velocity": list(velocity),
                "unique_heading": heading,
            }
        ]
        for x, y in positions
    ]
    return {"ego_state_array": EGO, "observation_10hz": frames}


def test_a_leader_that_brakes_to_a_stop_slows_and_one_that_keeps_its_speed_does_not():
    braking = [(100.0, 70.0 + min(t, 20) * 0.4 - 0.01 * min(t, 20) ** 2) for t in range(51)]  # 4 m/s, stops by 2 s
    block = _block(braking, (0.0, 4.0), math.pi / 2)
    tracks = cp.track_states(block)
    assert cp.forecast_lag(tracks["o"]["frames"], 40) == pytest.approx(16.0 - 4.0)
    assert cp.leader_slows(block, tracks, ahead=40.0, lane=1.8, lag=2.0)
    assert cp.partner_class(block, tracks["o"], 30, 40.0, 1.8, 2.0, False) == "slowing leader"
    steady = _block([(100.0, 70.0 + 0.4 * t) for t in range(51)], (0.0, 4.0), math.pi / 2)
    tracks = cp.track_states(steady)
    assert not cp.leader_slows(steady, tracks, 40.0, 1.8, 2.0)
    assert cp.partner_class(steady, tracks["o"], 30, 40.0, 1.8, 2.0, False) == "steady leader"


@pytest.mark.parametrize(
    "start, velocity, heading, kind, expected",
    [
        ((100.0, 65.0), (0.0, 0.0), math.pi / 2, "vehicle", "stopped leader"),
        ((100.0, 120.0), (0.0, -8.0), -math.pi / 2, "vehicle", "oncoming"),
        ((110.0, 60.0), (-5.0, 0.0), math.pi, "vehicle", "crossing or turning"),
        ((100.0, 40.0), (0.0, 9.0), math.pi / 2, "vehicle", "behind"),
        ((96.5, 62.0), (0.0, 6.0), math.pi / 2, "vehicle", "adjacent"),  # 3.5 m to the left, stays there
        ((96.5, 45.0), (0.0, 0.0), math.pi / 2, "vehicle", "stopped off the lane"),  # parked at the kerb
        ((103.0, 60.0), (0.0, 0.0), 0.0, "pedestrian", "walker"),
        ((103.0, 60.0), (0.0, 0.0), 0.0, "bicycle", "cyclist"),
        ((103.0, 60.0), (0.0, 0.0), 0.0, "barrier", "static object"),
    ],
)
def test_each_partner_falls_in_the_class_of_its_type_and_pose_at_t0(start, velocity, heading, kind, expected):
    block = _block(
        [(start[0] + velocity[0] * 0.1 * t, start[1] + velocity[1] * 0.1 * t) for t in range(51)],
        velocity,
        heading,
        kind,
    )
    track = cp.track_states(block)["o"]
    assert cp.partner_class(block, track, 20, 40.0, 1.8, 2.0, False) == expected


def test_a_vehicle_that_moves_into_the_ego_lane_is_a_cut_in_and_one_seen_later_appears_later():
    merging = [(96.5 + min(t, 20) * 0.175, 60.0 + 0.6 * t) for t in range(51)]  # 3.5 m left -> lane centre in 2 s
    block = _block(merging, (1.75, 6.0), math.pi / 2)
    assert cp.partner_class(block, cp.track_states(block)["o"], 25, 40.0, 1.8, 2.0, False) == "cut-in"
    late = _block([(100.0, 70.0)] * 51, (0.0, 0.0), math.pi / 2)
    late["observation_10hz"][0] = []
    assert cp.partner_class(late, cp.track_states(late)["o"], 25, 40.0, 1.8, 2.0, False) == "appears later"
    assert cp.partner_class(late, cp.track_states(late)["o"], 25, 40.0, 1.8, 2.0, True) == "red light"


def test_the_summary_splits_pdms_by_the_leader_flag_and_counts_faults_per_class():
    slows = {"a": True, "b": False, "c": False}
    rows = {"x": {"a": {"score": 0.2}, "b": {"score": 1.0}, "c": {"score": 0.6}}}
    faults = {"x": {"a": ["NC", "slowing leader"], "c": ["TTC", "walker"]}}
    out = cp.summary(slows, faults, rows, {"a": True, "b": True, "c": False})
    assert out["slowing_leader_scenes"] == 1
    assert out["ego_braking_share"] == {"slowing_leader": 1.0, "other": 0.5}
    x = out["agents"]["x"]
    assert x["pdms_slowing_leader"] == pytest.approx(20.0) and x["pdms_other"] == pytest.approx(80.0)
    assert x["faults"] == {"slowing leader": {"NC": 1, "TTC": 0}, "walker": {"NC": 0, "TTC": 1}}
    assert "faults_by_family" not in x
    fam = cp.summary(
        slows, faults, rows, {"a": True, "b": True, "c": False}, {"a": "curve", "b": "curve", "c": "straight"}
    )
    assert fam["agents"]["x"]["faults_by_family"] == {
        "curve": {"slowing leader": {"NC": 1, "TTC": 0}},
        "straight": {"walker": {"NC": 0, "TTC": 1}},
    }
