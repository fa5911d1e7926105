import shutil

from prodrive.cli.main import main


def test_doctor_exit_codes(ci_world, tmp_path, capsys):
    assert main(["doctor", "--data", str(ci_world), "--split", "synthetic_test"]) == 0
    assert "OK" in capsys.readouterr().out
    root = tmp_path / "w"
    shutil.copytree(ci_world, root)
    next((root / "sensor_blobs" / "test").rglob("*.pcd")).unlink()
    assert main(["doctor", "--data", str(root), "--split", "synthetic_test", "--sensors", "all"]) == 1
    assert "sensor file missing" in capsys.readouterr().out
    assert main(["doctor", "--data", str(root), "--split", "no_such_split"]) == 2


def test_doctor_says_what_it_checked_and_finds_a_file_outside_every_scene(ci_world, tmp_path, capsys):
    import pickle

    root = tmp_path / "w"
    shutil.copytree(ci_world, root)
    log = next((root / "navsim_logs" / "test").glob("*.pkl"))
    last = pickle.loads(log.read_bytes())[-1]  # the last frame is in no scene's history
    (root / "sensor_blobs" / "test" / last["cams"]["CAM_F0"]["data_path"]).unlink()
    assert main(["doctor", "--data", str(root), "--split", "test"]) == 0
    out = capsys.readouterr().out
    assert "checked: sensor files exist for the agent's history frames of each scene" in out
    assert "OK: nothing missing or broken in what was checked" in out and "the split is complete" not in out
    assert main(["doctor", "--data", str(root), "--split", "test", "--all-frames"]) == 1
    out = capsys.readouterr().out
    assert "every frame of every log" in out and last["cams"]["CAM_F0"]["data_path"] in out


def test_viz_scene_and_families_write_pictures(ci_world, tmp_path):
    out = tmp_path / "s.png"
    assert main(["viz", "scene", "--data", str(ci_world), "--split", "synthetic_test", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert main(["viz", "families", "--data", str(ci_world), "--out-dir", str(tmp_path / "fam")]) == 0
    assert len(list((tmp_path / "fam").glob("*.png"))) >= 3


def test_world_command_reports_the_mix(tmp_path, capsys):
    assert (
        main(
            [
                "world",
                "--preset",
                "ci",
                "--out",
                str(tmp_path / "w"),
                "--train-logs",
                "1",
                "--test-logs",
                "1",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "families" in out and "scenes/s" in out and "synthetic_navtest:" in out and "expert repaired in" in out


def test_outputs_default_to_the_navsim_experiment_root(ci_world, tmp_path, monkeypatch):
    monkeypatch.setenv("NAVSIM_EXP_ROOT", str(tmp_path / "exp"))
    assert main(["cache-metrics", "--data", str(ci_world), "--split", "synthetic_test", "--workers", "1"]) == 0
    assert (tmp_path / "exp" / "metric_cache" / "manifest.json").is_file()
    assert main(["eval", "--data", str(ci_world), "--split", "synthetic_test", "--agent", "constant_velocity"]) == 0
    assert (tmp_path / "exp" / "eval" / "constant_velocity" / "constant_velocity.csv").is_file()
    monkeypatch.delenv("NAVSIM_EXP_ROOT")
    assert main(["cache-metrics", "--data", str(ci_world), "--split", "synthetic_test"]) == 2


def test_a_bad_family_weight_stops_the_world_command_with_one_line(tmp_path, capsys):
    assert main(["world", "--out", str(tmp_path / "w"), "--family-weights", "roundabout=1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown family 'roundabout'" in err and "Traceback" not in err
    assert not (tmp_path / "w").exists()
