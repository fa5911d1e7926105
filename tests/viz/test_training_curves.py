"""`prodrive viz training` draws a run's CSV logs and names the folder when there are none."""

import pytest

from prodrive.cli.main import main


def test_training_curves_from_csv_logs(tmp_path):
    log = tmp_path / "run" / "logs" / "version_0"
    log.mkdir(parents=True)
    rows = ["epoch,step,train/loss_traj_epoch,train/loss_sim_epoch,val/pdms_selected,val/pdms_best_proposal"]
    rows += [f"{e},{10 * e},{5.0 / (e + 1)},{1.5},{0.5 + 0.05 * e},{0.6 + 0.05 * e}" for e in range(4)]
    (log / "metrics.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "curves.png"
    assert main(["viz", "training", "--run", str(tmp_path / "run"), "--out", str(out)]) == 0
    assert out.is_file() and out.stat().st_size > 10_000


def test_training_curves_need_logs(tmp_path):
    from prodrive.viz.training import save_training_curves

    with pytest.raises(FileNotFoundError, match="no CSV logs"):
        save_training_curves(tmp_path, tmp_path / "x.png")
