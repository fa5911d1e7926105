"""benchmarks/turn_phases.py: scenes by whether a turn lies ahead that the ego status does not announce."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import turn_phases  # noqa: E402


def test_a_turn_the_ego_is_not_yet_taking_is_ahead_and_one_it_is_taking_is_turning():
    turn = np.radians(15.0)
    assert turn_phases.phase(np.radians(40.0), 0.05, turn, 0.3) == "turn ahead"
    assert turn_phases.phase(np.radians(-40.0), -1.2, turn, 0.3) == "turning"
    assert turn_phases.phase(np.radians(5.0), 1.2, turn, 0.3) == "no turn"  # the bend ends: no turn left in 4 s


def test_the_table_groups_per_road_and_phase_and_refuses_an_agent_that_misses_scenes():
    phases = {"a": ("curve", "turn ahead"), "b": ("curve", "turning"), "c": ("junction", "turn ahead")}
    rows = {t: {"score": s, "drivable_area_compliance": d} for t, s, d in [("a", 0.2, 0.0), ("b", 0.9, 1.0)]}
    rows["c"] = {"score": 0.6, "drivable_area_compliance": 1.0}
    table = {(r["road"], r["phase"]): r for r in turn_phases.table(phases, {"x": rows})}
    assert table[("all", "turn ahead")]["scenes"] == 2
    assert table[("all", "turn ahead")]["x"]["pdms"] == pytest.approx(40.0)
    assert table[("all", "turn ahead")]["x"]["dac"] == pytest.approx(50.0)
    assert list(table)[-1][0] == "all"
    with pytest.raises(ValueError, match="agent y"):
        turn_phases.table(phases, {"y": {"a": rows["a"]}})
