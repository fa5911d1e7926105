"""training/lr_schedule.py: warm-up and cosine decay, over steps or over the wall-clock budget."""

from __future__ import annotations

import math
from types import SimpleNamespace

import lightning as L
import pytest
import torch

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.errors import ConfigError
from prodrive.training.config import ExperimentConfig, TrainConfig, apply_overrides
from prodrive.training.lr_schedule import LRSchedule, schedule_callbacks


def test_warmup_is_linear_and_cosine_decays_from_one_to_zero():
    s = LRSchedule(TrainConfig(warmup_steps=4, lr_schedule="cosine"))
    assert [s.factor(k, 0.0) for k in range(5)] == [0.25, 0.5, 0.75, 1.0, 1.0]
    assert s.factor(100, 0.5) == pytest.approx(0.5)
    assert s.factor(100, 1.0) == pytest.approx(0.0, abs=1e-15)
    assert LRSchedule(TrainConfig()).factor(0, 0.7) == 1.0
    assert schedule_callbacks(TrainConfig()) == []  # a constant rate leaves the optimiser alone


class _Timer(L.pytorch.callbacks.Timer):
    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = seconds

    def time_elapsed(self, stage="train") -> float:
        return self.seconds


def test_a_wall_clock_budget_is_the_progress_of_a_timed_run():
    s = LRSchedule(TrainConfig(max_time_minutes=10.0, lr_schedule="cosine"))
    assert s.progress(SimpleNamespace(callbacks=[_Timer(150.0)])) == pytest.approx(0.25)
    assert s.progress(SimpleNamespace(callbacks=[_Timer(900.0)])) == 1.0  # past the budget: clamped
    untimed = LRSchedule(TrainConfig(lr_schedule="cosine"))
    assert untimed.progress(SimpleNamespace(global_step=30, estimated_stepping_batches=120)) == 0.25


def test_a_cosine_run_ends_near_zero_rate_and_unknown_schedules_are_refused(ci_world, tmp_path):
    from prodrive.training.train import train

    cfg = apply_overrides(
        ExperimentConfig(),
        [
            "model=transfuser",
            "model.preset=ci",
            "train.max_epochs=2",
            "train.batch_size=4",
            "train.lr=1e-3",
            "train.lr_schedule=cosine",
            "train.progress=false",
            "data.limit_scenes=16",
        ],
    )
    paths, yaml_path = data_paths(ci_world, "synthetic_train")
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path), maps_root=paths.maps_root)
    last = train(loader, cfg, tmp_path / "cos")
    state = torch.load(last, weights_only=True)
    steps = state["global_step"]
    group = state["optimizer_states"][0]["param_groups"][0]
    assert group["initial_lr"] == 1e-3
    # the rate of the last step taken: progress (steps - 1) / steps
    assert group["lr"] == pytest.approx(1e-3 * 0.5 * (1 + math.cos(math.pi * (steps - 1) / steps)))
    assert group["lr"] < 0.1e-3
    with pytest.raises(ConfigError, match="lr_schedule"):
        apply_overrides(ExperimentConfig(), ["model=transfuser", "train.lr_schedule=linear"])
