"""benchmarks/braking_cues.py: what at t = 0 explains the ego's braking, and the per-class scores."""

import math
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import braking_cues as bc  # noqa: E402
from collision_partners import track_states  # noqa: E402

ARGS = SimpleNamespace(
    brake=0.3, ahead=40.0, lane=1.8, walker_ahead=30.0, walker_side=5.0, slower=1.0, lag=2.0, bend=15.0, bend_ahead=40.0
)
STRAIGHT = [[100.0, 50.0 + d, math.pi / 2] for d in range(-20, 200, 5)]  # the route, due north past the ego


def _ego(accel: float) -> list[float]:
    """At (100, 50) heading north at 8 m/s, longitudinal acceleration ``accel``."""
    return [100.0, 50.0, math.pi / 2, 8.0, 0.0, accel, 0.0, 0.0, 0.0, 0.0, 0.0]


def _obj(token: str, kind: str, x: float, y: float, vy: float) -> dict:
    box = [[x - 1.0, y - 2.0], [x + 1.0, y - 2.0], [x + 1.0, y + 2.0], [x - 1.0, y + 2.0]]
    return {"token": token, "type": kind, "polygon": box, "unique_velocity": [0.0, vy], "unique_heading": math.pi / 2}


def _block(accel: float, objects_at, steps: int = 41, centerline=STRAIGHT) -> dict:
    """``objects_at(t)`` -> the objects of the 0.1-s frame t (global, north = ego's forward)."""
    frames = [objects_at(t) for t in range(steps)]
    return {"ego_state_array": _ego(accel), "observation_10hz": frames, "centerline": centerline}


def _class(block: dict) -> str:
    return bc.cue(block, track_states(block), ARGS)


def test_an_ego_that_does_not_brake_is_not_braking_whatever_lies_ahead():
    assert _class(_block(0.0, lambda t: [_obj("lead", "vehicle", 100.0, 70.0, 0.0)])) == "not braking"


def test_a_stopped_leader_and_a_red_light_explain_the_braking():
    assert _class(_block(-1.0, lambda t: [_obj("lead", "vehicle", 100.0, 80.0, 0.0)])) == "slower leader"
    light = [_obj(f"lane_1_{bc.RED_LIGHT_TOKEN}", "generic_object", 100.0, 75.0, 0.0)]
    assert _class(_block(-1.0, lambda t: light)) == "red light"


def test_a_route_that_turns_right_30_m_ahead_explains_the_braking_and_one_90_m_ahead_does_not():
    def turning(at: float) -> list[list[float]]:  # north to `at` m past the ego, then a 90-degree right turn
        north = [[100.0, 50.0 + d, math.pi / 2] for d in range(-20, int(at) + 1, 5)]
        return north + [[100.0 + d, 50.0 + at, 0.0] for d in range(5, 100, 5)]

    assert _class(_block(-1.0, lambda t: [], centerline=turning(30.0))) == "bend or turn ahead"
    assert _class(_block(-1.0, lambda t: [], centerline=turning(90.0))) == "no cue: other"


def test_a_far_steady_leader_that_brakes_later_is_no_cue_at_t0():
    def objects(t: int) -> list[dict]:  # 30 m ahead at the ego's 8 m/s, then brakes at 2 m/s^2 from 1 s on
        s = 0.1 * t
        y = 80.0 + 8.0 * s - (s - 1.0) ** 2 if s > 1.0 else 80.0 + 8.0 * s
        return [_obj("lead", "vehicle", 100.0, y, 8.0)]

    assert _class(_block(-1.0, objects)) == "no cue: a leader slows later"
    assert _class(_block(-1.0, lambda t: [_obj("lead", "vehicle", 100.0, 80.0 + 0.8 * t, 8.0)])) == "no cue: other"


def test_a_car_from_the_next_lane_that_will_cut_in_is_no_cue_at_t0():
    def objects(t: int) -> list[dict]:  # 3.5 m to the side (east = the ego's right), merging over 2 s
        return [_obj("merge", "vehicle", 103.5 - 3.5 * min(t, 20) / 20, 70.0 + 0.8 * t, 8.0)]

    assert _class(_block(-1.0, objects)) == "no cue: a cut-in comes"


def test_the_summary_averages_each_class_and_refuses_a_partial_agent():
    classes = {"a": "not braking", "b": "slower leader", "c": "slower leader"}
    rows = {"x": {"a": {"score": 1.0}, "b": {"score": 0.5}, "c": {"score": 0.0}}}
    report = bc.summary(classes, rows)
    assert report["per_class"]["slower leader"] == 2
    assert report["agents"]["x"]["slower leader"] == pytest.approx(25.0)
    assert report["agents"]["x"]["red light"] is None
    with pytest.raises(ValueError, match="agent y"):
        bc.summary(classes, {"y": {"a": {"score": 1.0}}})
