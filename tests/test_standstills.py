"""benchmarks/standstills.py: NC failures on the scenes constant velocity solves, and the standstills among them."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import standstills  # noqa: E402


def _row(log, score, nc=1.0, end=(0.0, 0.0)):
    return {"log_name": log, "score": score, "no_at_fault_collisions": nc, "trajectory": [[0.0, 0.0, 0.0], [*end, 0.0]]}


def test_a_collision_where_the_human_waits_counts_as_a_standstill_and_unsolved_scenes_are_left_out():
    human = {"a": _row("L1", 1.0), "b": _row("L2", 1.0, end=(20.0, 0.0)), "c": _row("L1", 1.0)}
    cv = {"a": _row("L1", 0.95), "b": _row("L2", 0.9), "c": _row("L1", 0.5)}
    agent = {
        "a": _row("L1", 0.0, nc=0.0, end=(6.0, 0.0)),  # drives off while the human waits: a standstill, 6 m ahead
        "b": _row("L2", 0.0, nc=0.0, end=(22.0, 0.0)),  # collides while the human drives: not a standstill
        "c": _row("L1", 0.0, nc=0.0, end=(9.0, 0.0)),  # constant velocity does not solve it: not counted
    }
    out = standstills.standstill_collisions(agent, human, cv, {"L1": "straight", "L2": "curve"})
    assert out == {
        "solved": 2,
        "nc_fails": 2,
        "standstills": 1,
        "by_family": {"curve": 1, "straight": 1},
        "median_ahead_m": pytest.approx(6.0),
    }


def test_rows_missing_a_solved_scene_are_refused():
    human, cv = {"a": _row("L1", 1.0)}, {"a": _row("L1", 0.95)}
    with pytest.raises(ValueError, match="lack 1 of the 1 solved scenes"):
        standstills.standstill_collisions({}, human, cv, {})


def test_a_folder_that_is_not_a_world_exits_with_status_2(tmp_path, capsys):
    assert standstills.main(["--world", str(tmp_path)]) == 2
    assert "no world.json" in capsys.readouterr().err
