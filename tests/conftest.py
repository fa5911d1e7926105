"""Shared fixtures: one small synthetic world per test session (generated with the `ci` preset)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # torch-free parts of the package are tested without it
    pass


@pytest.fixture(scope="session")
def ci_world(tmp_path_factory) -> Path:
    """A `ci` world (seed 0): 4 train logs, 2 test logs, 24 frames each; expert-checked and curated as `prodrive
    world`.
    """
    from prodrive.evaluation.curation import generate_benchmark_world
    from prodrive.world.config import world_config

    out = tmp_path_factory.mktemp("ci_world")
    generate_benchmark_world(world_config("ci"), out, seed=0, workers=2, progress=False)
    return out


@pytest.fixture(scope="session")
def ci_manifest(ci_world: Path) -> dict:
    import json

    return json.loads((ci_world / "world.json").read_text())
