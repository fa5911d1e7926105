import shutil

from prodrive.cli.demo import run_demo


def test_quick_demo_runs_end_to_end_and_reports_every_agent(tmp_path, ci_world):
    # the quick demo's world is the `ci` preset of seed 0, which the session's ci_world fixture generated with the same
    # call (generate_benchmark_world): the demo resumes it (every log, cache and curation row done), not redoing it
    shutil.copytree(ci_world, tmp_path / "demo" / "world")
    report = run_demo(tmp_path / "demo", quick=True, workers=2, progress=False)
    text = report.read_text()
    for agent in ("human", "constant_velocity", "pdm_closed", "ego_status_mlp", "prodrive"):
        assert agent in text
    assert "PDMS" in text and (tmp_path / "demo" / "pictures" / "scored_scene.png").is_file()
    assert len(list((tmp_path / "demo" / "pictures").glob("*.png"))) >= 3
    for pic in ("proposals.png", "prodrive_training.png"):
        assert (tmp_path / "demo" / "pictures" / pic).is_file() and f"pictures/{pic}" in text
    for agent in ("transfuser",):
        assert agent in text
    assert "reranking gain" in text and "comfort" in text  # what ProDrive's world model adds, and its comfort
