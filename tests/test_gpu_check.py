"""The prepared GPU run (benchmarks/gpu_check.py) builds and its parity section passes on the CPU."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import gpu_check  # noqa: E402


def test_gpu_check_parity_section_and_report_run_on_the_cpu():
    parity = gpu_check.scorer_parity("cpu")
    assert parity["trajectories"] == 39 and parity["ok"] and parity["max_state_diff"] == 0.0
    report = gpu_check._markdown(
        {
            "device": "cpu",
            "device_name": "test",
            "torch": "x",
            "parity": parity,
            "scorer": [{"scenes": "golden", "B": 1, "K": 64, "cpu_ms_per_traj": 0.4}],
            "models": [
                {
                    "agent": "prodrive",
                    "preset": "ci",
                    "params_M": 0.8,
                    "infer_fp32_ms": 15.0,
                    "infer_bf16_ms": 15.0,
                    "train_step_bf16_s": 0.1,
                    "batch": 2,
                }
            ],
            "train": {"train_rc": 0, "train_s": 10.0, "checkpoint": True, "eval_rc": 0},
        }
    )
    assert "**ok**" in report and "| golden | 1 | 64 |" in report
