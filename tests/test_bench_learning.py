"""The learning study's ``--keep`` folder (benchmarks/bench_learning.py) carries finished units across sittings."""

import argparse
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import bench_host  # noqa: E402
import bench_learning  # noqa: E402


def _args(tmp_path: Path, world: Path, out: str) -> argparse.Namespace:
    return argparse.Namespace(
        world=str(world),
        out=str(tmp_path / out),
        variants="transfuser",
        seeds="0",
        reference="",
        test_splits="synthetic_navtest",
        keep=str(tmp_path / "keep"),
        results=str(tmp_path / "res" / "study"),
        commit=False,
        evaluate_only=False,
        world_regenerated="",
    )


def _finish_unit(study: bench_learning.Study) -> None:
    """What a finished (transfuser, seed 0) unit leaves on disk: summary, log, checkpoint, evaluation."""
    run = study.run_dir("transfuser", 0)
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "last.ckpt").write_bytes(b"weights")
    (run / "train_summary.json").write_text("{}")
    ev = study.eval_dir("synthetic_navtest", "transfuser", 0)
    ev.mkdir(parents=True)
    (ev / "transfuser.summary.json").write_text(json.dumps({"complete": True}))
    (ev / "transfuser.csv").write_text("token,score\n")
    (ev / "transfuser.jsonl").write_text('{"token": "a", "score": 0.5}\n' * 50)


def test_keep_restores_finished_units_without_checkpoints_into_a_fresh_out(tmp_path):
    world = tmp_path / "world"
    world.mkdir()
    (world / "world.json").write_text('{"seed": 0}')
    first = bench_learning.Study(_args(tmp_path, world, "out1"))
    first.restore()  # stamps the world
    _finish_unit(first)
    first.archive()
    assert not list((tmp_path / "keep").rglob("*.ckpt"))
    assert not list((tmp_path / "keep").rglob("*.jsonl"))  # the per-scene logs are kept gzipped

    second = bench_learning.Study(_args(tmp_path, world, "out2"))
    second.out.mkdir()
    second.restore()
    assert (second.run_dir("transfuser", 0) / "train_summary.json").is_file()
    assert second.unit_done("transfuser", 0)  # the harness skips its training and evaluation
    assert not (second.run_dir("transfuser", 0) / "checkpoints").exists()
    log = "transfuser.jsonl"
    ev1, ev2 = (st.eval_dir("synthetic_navtest", "transfuser", 0) for st in (first, second))
    assert (ev2 / log).read_bytes() == (ev1 / log).read_bytes()


def test_keep_refuses_a_different_world_with_exit_status_2(tmp_path, capsys):
    world = tmp_path / "world"
    world.mkdir()
    (world / "world.json").write_text('{"seed": 0}')
    bench_learning.Study(_args(tmp_path, world, "out1")).restore()
    (world / "world.json").write_text('{"seed": 1}')
    with pytest.raises(SystemExit) as exc:
        bench_learning.Study(_args(tmp_path, world, "out2")).restore()
    assert exc.value.code == 2
    assert "world.json sha256" in capsys.readouterr().err


def test_a_regenerated_world_is_accepted_only_with_a_reason_and_recorded_with_the_kept_units(tmp_path):
    world = tmp_path / "world"
    world.mkdir()
    (world / "world.json").write_text('{"seed": 0}')
    first = bench_learning.Study(_args(tmp_path, world, "out1"))
    first.restore()
    _finish_unit(first)
    first.archive()
    old_sha = bench_learning.world_fingerprint(world)
    (world / "world.json").write_text('{"seed": 0, "regenerated": true}')
    args = _args(tmp_path, world, "out2")
    args.world_regenerated = "another CPU"
    second = bench_learning.Study(args)
    second.out.mkdir()
    second.restore()
    assert second.unit_done("transfuser", 0)  # the kept unit stays
    stamp = json.loads((tmp_path / "keep" / "world.json").read_text())
    assert stamp["world_sha256"] == bench_learning.world_fingerprint(world)
    assert stamp["history"] == [
        {
            "world_sha256": old_sha,
            "units": ["transfuser/seed0"],
            "reason": "another CPU",
            "cpu": bench_host.cpu_model(),
        }
    ]
    bench_learning.Study(_args(tmp_path, world, "out3")).restore()  # the new world is now the kept one


def test_a_variants_train_settings_override_the_harness_defaults(tmp_path):
    args = _args(tmp_path, tmp_path / "world", "out")
    args.lr, args.lr_env, args.minutes = "1e-3", "", 15.0
    study = bench_learning.Study(args)
    study.caches = {"synthetic_train": tmp_path / "mc", "synthetic_test": tmp_path / "mc"}

    def last(cmd: list[str], key: str) -> str:  # the trainer's overrides apply in order: the last one wins
        return [o.split("=", 1)[1] for o in cmd if o.startswith(key + "=")][-1]

    assert last(study.train_cmd("prodrive_lr_env", 0), "train.lr_env") == "1e-4"
    assert last(study.train_cmd("prodrive_lr_env", 0), "train.lr") == "1e-3"
    assert last(study.train_cmd("prodrive", 0), "train.lr_env") == "1e-3"
    wo_pg = study.train_cmd("wo_pg_lr_env", 1)
    assert wo_pg[wo_pg.index("--workers") + 2] == "model=prodrive"  # the agent stays the first override
    assert last(study.train_cmd("ego_status_mlp", 0), "train.batch_size") == "32"
    mlp = study.train_cmd("ego_status_mlp_navtrain", 0)  # an MLP variant gets the MLP's settings, not model.preset
    assert not any(o.startswith("model.preset=") for o in mlp) and last(mlp, "train.lr") == "1e-3"
    navtrain = str(tmp_path / "world" / "scene_filters" / "synthetic_navtrain.yaml")
    assert last(mlp, "data.train_filter") == navtrain
    assert last(study.train_cmd("transfuser_ema_navtrain", 0), "data.train_filter") == navtrain
    args.lr_env = "1e-4"  # --lr-env: every ProDrive variant at the paper's Ego:Env ratio
    assert last(study.train_cmd("wo_wm", 0), "train.lr_env") == "1e-4"


def test_the_reranking_table_averages_the_eval_summaries_world_model_over_seeds(tmp_path):
    study = bench_learning.Study(_args(tmp_path, tmp_path / "world", "out"))
    for seed, corr in ((0, 0.1), (1, 0.3)):
        ev = study.eval_dir("synthetic_navtest", "prodrive_lr_env", seed)
        ev.mkdir(parents=True)
        wm = {
            "wm_rank_corr": corr,
            "pdms_world_model_choice": 0.6,
            "pdms_ego_scorer_choice": 0.5 + corr,
            "pdms_best_of_k": 0.9,
            "pdms_random_proposal": 0.4,
        }
        (ev / "prodrive.summary.json").write_text(json.dumps({"complete": True, "world_model": wm}))
    ev = study.eval_dir("synthetic_navtest", "transfuser", 0)  # no world model: no row
    ev.mkdir(parents=True)
    (ev / "transfuser.summary.json").write_text(json.dumps({"complete": True}))
    md: list[str] = []
    out = study.world_model_table([("prodrive_lr_env", [0, 1]), ("transfuser", [0]), ("human", [None])], md)
    assert set(out) == {"prodrive_lr_env"} and out["prodrive_lr_env"]["seeds"] == 2
    assert out["prodrive_lr_env"]["wm_rank_corr"] == pytest.approx(0.2)
    assert "| prodrive_lr_env | 2 | 0.20 | 60.0 | 70.0 | 90.0 | 40.0 |" in md


def test_the_paper_tables_put_a_paper_ratio_variant_after_its_study_rate_row(tmp_path):
    study = bench_learning.Study(_args(tmp_path, tmp_path / "world", "out"))
    metrics = {m: [50.0, 1.0] for m, _ in bench_learning.METRICS}
    res = {v: {"metrics": metrics, "seeds": [0, 1, 2]} for v in ("wo_pg", "wo_pg_lr_env", "prodrive_lr_env")}
    rows = [line for line in study.paper_tables(res) if line.startswith("| ")]
    labels = [r.split(" | ")[0][2:] for r in rows if not r.startswith("| method")]
    assert labels == ["ProDrive, Env lr / 10", "w/o PG", "w/o PG, Env lr / 10", "ProDrive, Env lr / 10"]
    res = {v: {"metrics": metrics, "seeds": [0, 1]} for v in ("transfuser_ema", "ltf_ema", "ltf")}
    rows = [line for line in study.paper_tables(res) if line.startswith("| ") and not line.startswith("| method")]
    assert [r.split(" | ")[0][2:] for r in rows] == ["LTF", "LTF, weight EMA", "TransFuser, weight EMA"]


def test_an_anchor_target_variant_trains_on_the_studys_anchor_table(tmp_path):
    args = _args(tmp_path, tmp_path / "world", "out")
    args.lr, args.lr_env, args.minutes = "1e-3", "", 15.0
    study = bench_learning.Study(args)
    study.caches = {"synthetic_train": tmp_path / "mc", "synthetic_test": tmp_path / "mc"}
    cmd = study.train_cmd("prodrive_anchor_lr_env", 0)
    assert "loss.sim_target=anchor" in cmd
    assert f"data.anchors={study.out / 'anchors_256.npy'}" in cmd
    assert f"data.anchor_table={study.out / 'anchor_table'}" in cmd
    assert not any(o.startswith("data.anchor") for o in study.train_cmd("prodrive_lr_env", 0))


def test_an_evaluation_only_pass_builds_no_feature_cache(ci_world, tmp_path, monkeypatch):
    import prodrive.training.feature_cache as fc

    def refuse(*a, **k):
        raise AssertionError("an --evaluate-only pass built the training feature cache")

    monkeypatch.setattr(fc, "build_feature_cache", refuse)
    args = _args(tmp_path, ci_world, "out")
    args.evaluate_only, args.keep, args.workers = True, "", 1
    study = bench_learning.Study(args)
    study.prepare()  # the world's metric caches are used; the navval filter is still written
    assert study.navval.is_file() and not (study.out / "feature_cache").exists()
    args.evaluate_only = False
    with pytest.raises(AssertionError, match="feature cache"):
        bench_learning.Study(args).prepare()


def test_a_sitting_with_fewer_seeds_still_reports_the_seeds_an_earlier_one_finished(tmp_path):
    args = _args(tmp_path, tmp_path / "world", "out")
    args.seeds = "0,1"
    study = bench_learning.Study(args)
    for seed in (0, 1):
        ev = study.eval_dir("synthetic_navtest", "transfuser", seed)
        ev.mkdir(parents=True)
        (ev / "transfuser.summary.json").write_text(json.dumps({"complete": True}))
    later = bench_learning.Study(_args(tmp_path, tmp_path / "world", "out"))  # --seeds 0, to add a variant
    assert later.seeds_of("transfuser") == [0, 1]
    assert ("transfuser", [0, 1]) in later.rows()


def test_the_event_table_averages_each_events_scenes_and_counts_a_scene_under_every_event_of_its_log(tmp_path):
    from prodrive.evaluation.compare import SceneScores

    fam = {"a": "straight", "b": "curve"}
    events = {"a": ("lead_brake", "cut_in"), "b": ("lead_brake",)}
    scenes = {
        "transfuser": SceneScores({"a": 1.0, "b": 0.5}, fam, events),
        "human": SceneScores({"a": 0.0, "b": 1.0}, fam, events),
    }
    res = {"transfuser": {}, "human": {}}
    lines = bench_learning.Study.event_table([("transfuser", [0]), ("human", [None])], scenes, res)
    assert "| agent | lead_brake (2) | cut_in (1) |" in lines
    assert "| transfuser | 75.0 | 100.0 |" in lines and "| human | 50.0 | 0.0 |" in lines
    assert res["human"]["per_event"] == {"lead_brake": 50.0, "cut_in": 0.0}


def test_a_resumed_study_trains_its_remaining_units_side_by_side(tmp_path):
    args = _args(tmp_path, tmp_path / "world", "out")
    args.parallel = 2
    study = bench_learning.Study(args)
    units = [("transfuser", 0), ("ego_status_mlp", 0), ("ltf", 0), ("transfuser", 1), ("ego_status_mlp", 1)]
    for u in (units[0], units[1], units[3]):  # finished in an earlier sitting
        study.run_dir(*u).mkdir(parents=True)
        (study.run_dir(*u) / "train_summary.json").write_text("{}")
    assert study.chunks(units) == [
        [("transfuser", 0), ("ego_status_mlp", 0)],
        [("transfuser", 1)],
        [("ltf", 0), ("ego_status_mlp", 1)],  # not ltf alone, then the MLP alone
    ]


def test_a_world_without_validation_logs_gets_no_curated_validation_split(tmp_path):
    from prodrive.data.scene_filter import SceneFilter, save_scene_filter

    world = tmp_path / "world"
    save_scene_filter(world / "scene_filters" / "synthetic_navtrain.yaml", SceneFilter(tokens=("t1",)))

    class OneLog:  # a test-only world: its one training log is all there is, so no log is held out
        def get_tokens_list_per_log(self):
            return {"log_a": ["t1"]}

    study = bench_learning.Study(_args(tmp_path, world, "out"))
    study.write_navval(OneLog())
    assert not study.has_navval and study.eval_splits == ["synthetic_navtest"]
