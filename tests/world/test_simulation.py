"""The expert and its leader search (world/simulation.py)."""

import numpy as np
import pytest

from prodrive.geometry.polyline import PolylinePath
from prodrive.world.simulation import DT, EGO_LENGTH, EGO_REAR_TO_CENTER, EgoExpert, Obstacles, find_leader


def _obstacles(xs, ys, v=0.0, length=4.5, width=1.9, owner=None) -> Obstacles:
    n = len(xs)
    return Obstacles(np.asarray(xs, float), np.asarray(ys, float), np.zeros(n), np.full(n, length), np.full(n, width),
                     np.full(n, v), np.arange(n) if owner is None else np.asarray(owner), np.zeros(n))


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


def test_the_expert_stops_behind_a_stopped_car_without_touching_it_and_comfortably():
    ego = EgoExpert(path=STRAIGHT, s=10.0, v=13.0, v0=13.0)
    car_x = 120.0
    obs = _obstacles([car_x], [0.0], owner=[5])
    class NoSignals:  # the ego has no stop lines, so the tile is never asked
        def is_red(self, *_):
            return False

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
