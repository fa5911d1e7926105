import shutil

from prodrive.data.doctor import run_doctor
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter


def _run(root, split, **kw):
    paths, yaml_path = data_paths(root, split)
    return run_doctor(paths, load_scene_filter(yaml_path), **kw)


def test_doctor_passes_a_complete_world(ci_world):
    rep = _run(ci_world, "synthetic_test", sensors="all", deep=True)
    assert rep.ok, rep.format()
    assert rep.counts["scenes"] >= 20 and rep.counts["sensor_files_missing"] == 0


def test_doctor_lists_every_missing_piece(ci_world, tmp_path):
    root = tmp_path / "w"
    shutil.copytree(ci_world, root)
    blobs = sorted((root / "sensor_blobs" / "trainval").rglob("*.jpg"))
    blobs[0].unlink()
    blobs[1].unlink()
    logs = sorted((root / "navsim_logs" / "trainval").glob("*.pkl"))
    logs[-1].write_bytes(b"garbage")
    gpkg = next((root / "maps" / "us-ma-boston").rglob("map.gpkg"))
    gpkg.unlink()
    rep = _run(root, "synthetic_train", sensors="all")
    text = rep.format()
    assert not rep.ok
    assert "not a readable log pickle" in text and logs[-1].name in text
    assert "map file missing" in text
    missing = [p for p in rep.problems if p.startswith("sensor file missing")]
    assert len(missing) == 2
