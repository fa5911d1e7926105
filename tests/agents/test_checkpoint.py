"""Checkpoints are read with weights_only and checked for kind; a bad one is refused in one line naming the file."""

import os

import pytest
import torch

from prodrive.agents.checkpoint import checkpoint_meta, read_checkpoint
from prodrive.cli.main import main
from prodrive.errors import DataFormatError


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_checkpoint_that_would_run_code_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "x": _Payload(marker)}, path)
    with pytest.raises(DataFormatError, match="evil.ckpt"):
        read_checkpoint(path, "prodrive")
    assert not marker.exists()


def test_non_checkpoints_and_other_kinds_are_refused_by_name(tmp_path):
    text = tmp_path / "notes.ckpt"
    text.write_text("not a checkpoint")
    with pytest.raises(DataFormatError, match="notes.ckpt: not a readable checkpoint"):
        read_checkpoint(text, "prodrive")
    plain = tmp_path / "plain.pt"
    torch.save({"weights": torch.zeros(2)}, plain)
    with pytest.raises(DataFormatError, match="no state_dict"):
        read_checkpoint(plain, "prodrive")
    tf = tmp_path / "tf.ckpt"
    torch.save({"state_dict": {}, "prodrive": checkpoint_meta("transfuser", "small")}, tf)
    with pytest.raises(DataFormatError, match="a transfuser checkpoint, not prodrive"):
        read_checkpoint(tf, "prodrive")
    with pytest.raises(DataFormatError, match="preset small, not ci"):
        read_checkpoint(tf, "transfuser", preset="ci")
    assert read_checkpoint(tf, "transfuser", preset="small")["prodrive"]["agent"] == "transfuser"
    future = tmp_path / "future.ckpt"
    torch.save({"state_dict": {}, "prodrive": {**checkpoint_meta("transfuser", "small"), "format": 99}}, future)
    with pytest.raises(DataFormatError, match="newer"):
        read_checkpoint(future, "transfuser")


def test_eval_with_a_malicious_checkpoint_prints_one_line_and_exits_2(ci_world, tmp_path, capsys):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "x": _Payload(marker)}, path)
    rc = main(
        [
            "eval",
            "--data",
            str(ci_world),
            "--split",
            "synthetic_test",
            "--agent",
            "prodrive",
            "--checkpoint",
            str(path),
            "--metric-cache",
            str(ci_world / "metric_cache" / "synthetic_test"),
            "--out",
            str(tmp_path / "eval"),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "evil.ckpt" in err and "Traceback" not in err
    assert not marker.exists()
