"""The diagnostic scripts under benchmarks/ fail loudly: bad input is one line on stderr and exit status 2."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.parametrize(
    "script, extra",
    [
        ("braking_cues.py", []),
        ("collision_partners.py", []),
        ("curve_reliance.py", ["--agent", "cv=constant_velocity:"]),
        ("expert_progress.py", []),
        ("ttc_margin.py", []),
        ("turn_phases.py", []),
    ],
)
def test_a_missing_world_is_one_line_and_exit_status_2(script: str, extra: list[str], tmp_path: Path):
    argv = [sys.executable, str(BENCHMARKS / script), "--world", str(tmp_path / "nowhere"), *extra]
    r = subprocess.run(argv, capture_output=True, text=True)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "nowhere" in r.stderr
