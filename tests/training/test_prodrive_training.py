"""ProDrive training end to end on the ci world: caches, checkpoints, resumption, DDP, evaluation, baselines."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from prodrive.data.loader import SceneLoader
from prodrive.data.paths import data_paths
from prodrive.data.scene_filter import load_scene_filter
from prodrive.errors import ConfigError
from prodrive.training.config import ExperimentConfig, apply_overrides, from_dict, to_dict


@pytest.fixture(scope="module")
def ci_caches(ci_world):
    """The metric caches ``prodrive world`` built with the world."""
    return {split: ci_world / "metric_cache" / split for split in ("synthetic_train", "synthetic_test")}


def _loader(world):
    paths, yaml_path = data_paths(world, "synthetic_train")
    return SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path), maps_root=paths.maps_root)


def _cfg(cache, *extra):
    return apply_overrides(
        ExperimentConfig(),
        [
            "model=prodrive",
            "model.preset=ci",
            f"data.metric_cache={cache}",
            "train.batch_size=4",
            "train.progress=false",
            *extra,
        ],
    )


def test_config_names_the_ablations_and_rejects_unknown_keys():
    cfg = apply_overrides(
        ExperimentConfig(),
        [
            "model=prodrive",
            "model.preset=small",
            "model.world_model=false",
            "model.ego_token_injection=no",
            "model.proactive_gradient=0",
            "loss.lambda_div=0.05",
        ],
    )
    p = cfg.model.prodrive
    assert (p.num_proposals, p.world_model, p.ego_token_injection, p.proactive_gradient) == (16, False, False, False)
    assert from_dict(json.loads(json.dumps(to_dict(cfg)))) == cfg
    with pytest.raises(ConfigError, match="unknown config key 'model.num_proposal'"):
        apply_overrides(ExperimentConfig(), ["model=prodrive", "model.num_proposal=3"])
    with pytest.raises(ConfigError, match="unknown model"):
        apply_overrides(ExperimentConfig(), ["model=diffusiondrive"])
    with pytest.raises(ConfigError, match="sim_target"):
        apply_overrides(ExperimentConfig(), ["loss.sim_target=oracle"])


def test_ci_preset_trains_checkpoints_resumes_and_evaluates(ci_world, ci_caches, tmp_path):
    from prodrive.agents import build_agent
    from prodrive.evaluation.evaluate import EvalJob, evaluate_agent
    from prodrive.training.train import train

    loader = _loader(ci_world)
    last = train(
        loader,
        _cfg(ci_caches["synthetic_train"], "train.max_epochs=1", f"data.feature_cache={tmp_path / 'fc'}"),
        tmp_path / "run",
    )
    ck = torch.load(last, map_location="cpu", weights_only=True)
    assert ck["epoch"] == 1 or ck["epoch"] == 0
    assert ck["hyper_parameters"]["config"]["model"]["prodrive"]["num_proposals"] == 8
    step1 = ck["global_step"]
    summary = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    for term in (
        "traj",
        "score",
        "key_valid",
        "key_state",
        "area",
        "ego_bev",
        "det_cls",
        "det_box",
        "im",
        "sim",
        "align",
        "bev_cur",
        "bev_fut",
    ):
        assert f"train/loss_{term}" in summary["metrics"], term
    assert json.loads((tmp_path / "run" / "config.json").read_text())["model"]["agent"] == "prodrive"
    last = train(
        loader,
        _cfg(ci_caches["synthetic_train"], "train.max_epochs=2", f"data.feature_cache={tmp_path / 'fc'}"),
        tmp_path / "run",
    )
    assert torch.load(last, map_location="cpu", weights_only=True)["global_step"] == 2 * step1  # resumed, not restarted
    paths, yaml_path = data_paths(ci_world, "synthetic_test")
    res = evaluate_agent(
        build_agent("prodrive", str(last)),
        EvalJob(paths, load_scene_filter(yaml_path), ci_caches["synthetic_test"], tmp_path / "eval"),
        progress=False,
    )
    assert res["complete"] and res["scored"] == res["expected"] > 0 and 0.0 <= res["pdms"] <= 1.0
    wm = res["world_model"]  # every proposal scored: the world model's ranking against the truth
    assert wm["scenes"] == res["scored"] and -1.0 <= wm["wm_rank_corr"] <= 1.0
    assert wm["pdms_best_of_k"] >= max(
        wm["pdms_world_model_choice"], wm["pdms_ego_scorer_choice"], wm["pdms_random_proposal"]
    )
    assert abs(wm["pdms_world_model_choice"] - res["pdms"]) < 1e-9  # the agent drives the R-argmax
    for key in ("train/wm_rank_corr", "train/rerank_gain", "train/bev_future_miou"):
        assert key in summary["metrics"], key
    for it in (1, 2):  # the future BEV of every world-model iteration against the scene at its horizon, per class
        assert 0.0 <= summary["metrics"][f"val/bev_future_miou_it{it}"] <= 1.0
        assert 0.0 <= summary["metrics"][f"val/bev_future_iou_it{it}_road"] <= 1.0
    from prodrive.cli.main import main

    png = tmp_path / "rollout.png"
    argv = ["viz", "rollout", "--data", str(ci_world), "--split", "synthetic_test", "--checkpoint", str(last)]
    assert main(argv + ["--out", str(png)]) == 0 and png.stat().st_size > 20_000
    assert main(argv + ["--out", str(png), "--token", "0" * 16]) == 2  # not a scene: one line, exit 2


def test_feature_cache_is_reused_until_a_builder_setting_changes(ci_world, tmp_path, monkeypatch):
    from prodrive.models.prodrive_config import prodrive_config
    from prodrive.training.feature_cache import FeatureBuilderConfig, FeatureCacheDataset, build_feature_cache

    loader = _loader(ci_world)
    toks = loader.tokens[:3]
    cfg = FeatureBuilderConfig.from_model(prodrive_config("ci"))
    root = build_feature_cache(loader, tmp_path, cfg, toks, workers=1, progress=False)
    import prodrive.training.feature_cache as fc

    sent = []
    monkeypatch.setattr(fc, "map_logs", lambda worker, tasks, *a: sent.extend(tasks) or [])
    again = build_feature_cache(loader, tmp_path, cfg, toks, workers=1, progress=False)
    assert root == again and json.loads((root / "manifest.json").read_text())["counts"]["cached"] == 3
    assert sent == []  # a resume sends no worker the scenes that are cached
    monkeypatch.undo()
    other = build_feature_cache(
        loader,
        tmp_path,
        FeatureBuilderConfig.from_model(prodrive_config("ci", ego_image_hw=(16, 32))),
        toks,
        workers=1,
        progress=False,
    )
    assert other != root
    feats, targets, tok = FeatureCacheDataset(root, toks)[0]
    assert feats["ego_images"].shape == (4, 3, 32, 64) and targets["bev_future"].shape == (32, 64) and tok == toks[0]
    (root / loader.get_scene_metadata(toks[1]).log_name / f"{toks[1]}.npz").write_bytes(b"garbage")
    with pytest.raises(Exception, match=toks[1]):
        FeatureCacheDataset(root, toks)[1]


def test_training_refuses_a_metric_cache_that_misses_training_scenes(ci_world, ci_caches, tmp_path):
    from prodrive.errors import DataFormatError
    from prodrive.training.train import train

    with pytest.raises(DataFormatError, match="not in the metric cache"):
        train(_loader(ci_world), _cfg(ci_caches["synthetic_test"], "train.max_epochs=1"), tmp_path)


def test_two_process_ddp_smoke_run(ci_world, ci_caches, tmp_path):
    exe = Path(sys.executable).with_name("prodrive")
    cmd = [
        str(exe),
        "train",
        "--data",
        str(ci_world),
        "--out",
        str(tmp_path / "ddp"),
        "--workers",
        "1",
        "model=prodrive",
        "model.preset=ci",
        f"data.metric_cache={ci_caches['synthetic_train']}",
        "train.max_epochs=1",
        "train.batch_size=4",
        "train.progress=false",
        "train.accelerator=cpu",
        "train.devices=2",
        "train.strategy=ddp",
        "data.limit_scenes=16",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((tmp_path / "ddp" / "train_summary.json").read_text())
    assert summary["global_step"] == 2  # 16 scenes / (2 ranks x batch 4)


@pytest.mark.parametrize(
    ("agent", "bev_stride", "status_inputs"), [("transfuser", 16, "full"), ("ltf", 32, "no_acceleration")]
)
def test_transfuser_baselines_train_log_validation_pdms_and_drive(
    ci_world, ci_caches, tmp_path, agent, bev_stride, status_inputs
):
    from prodrive.agents import build_agent
    from prodrive.training.train import train

    loader = _loader(ci_world)
    cfg = apply_overrides(
        ExperimentConfig(),
        [
            f"model={agent}",
            "model.preset=ci",
            f"model.transfuser_bev_stride={bev_stride}",
            f"model.status_inputs={status_inputs}",
            f"data.metric_cache={ci_caches['synthetic_train']}",
            "train.max_epochs=1",
            "train.max_time_minutes=30",
            "train.batch_size=8",
            "train.progress=false",
            "data.limit_scenes=16",
        ],
    )
    last = train(loader, cfg, tmp_path / agent)
    # held-out logs: the exact PDMS of the planned trajectory and the wall time, the study's validation curve
    val = json.loads((tmp_path / agent / "train_summary.json").read_text())["metrics"]
    assert 0.0 <= val["val/pdms_selected"] <= 1.0 and 0.0 < val["val/train_minutes"] < 30.0
    a = build_agent(agent, str(last))
    ai = SceneLoader(
        loader.navsim_log_path, loader.sensor_blobs_path, loader.scene_filter, a.get_sensor_config()
    ).get_agent_input_from_token(loader.tokens[0])
    assert a.compute_trajectory(ai).poses.shape == (8, 3)
    assert a.model.cfg.bev_stride == bev_stride  # the checkpoint's token stride is rebuilt on load
    assert a.model.cfg.status_inputs == status_inputs  # and the status it sees


def test_privileged_transfuser_trains_on_the_true_bev_and_drives_from_the_scene_map(ci_world, ci_caches, tmp_path):
    from prodrive.agents import build_agent
    from prodrive.evaluation.evaluate import EvalJob, evaluate_agent
    from prodrive.training.train import train

    cfg = apply_overrides(
        ExperimentConfig(),
        [
            "model=transfuser",
            "model.transfuser_input=privileged",
            "model.preset=ci",
            "train.max_epochs=1",
            "train.batch_size=8",
            "train.progress=false",
            "data.limit_scenes=16",
        ],
    )
    last = train(_loader(ci_world), cfg, tmp_path / "tf_priv")
    agent = build_agent("transfuser", str(last))
    paths, yaml_path = data_paths(ci_world, "synthetic_navtest")
    summary = evaluate_agent(
        agent,
        EvalJob(paths, load_scene_filter(yaml_path), ci_caches["synthetic_test"], tmp_path / "eval"),
        progress=False,
    )
    assert agent.requires_map and summary["complete"] and summary["scored"] == summary["expected"] > 0
    with pytest.raises(ConfigError, match="transfuser_input"):
        apply_overrides(ExperimentConfig(), ["model=ltf", "model.transfuser_input=privileged"])


def test_anchor_table_targets_train_the_sim_heads(ci_world, ci_caches, tmp_path):
    """loss.sim_target=anchor: WoTE's nearest-anchor rows of the per-scene anchor table."""
    import numpy as np

    from prodrive.evaluation.anchor_scores import score_anchors
    from prodrive.training.anchors import collect_futures, fit_anchors
    from prodrive.training.pdm_targets import AnchorTargets
    from prodrive.training.train import train

    loader = _loader(ci_world)
    anchors = fit_anchors(collect_futures(loader, progress=False), num_anchors=6)
    np.save(tmp_path / "anchors.npy", anchors)
    score_anchors(ci_caches["synthetic_train"], torch.as_tensor(anchors), tmp_path / "table", progress=False)
    at = AnchorTargets(tmp_path / "anchors.npy", tmp_path / "table")
    tok = loader.tokens[0]
    rows = at(torch.as_tensor(anchors[[2, 5]], dtype=torch.float32)[None], [tok])  # the anchors themselves
    assert torch.allclose(rows[0], torch.from_numpy(at.table[tok][0][:, [2, 5]]).T)
    last = train(
        loader,
        _cfg(
            ci_caches["synthetic_train"],
            "train.max_epochs=1",
            "loss.sim_target=anchor",
            "data.limit_scenes=8",
            f"data.anchors={tmp_path / 'anchors.npy'}",
            f"data.anchor_table={tmp_path / 'table'}",
        ),
        tmp_path / "run",
    )
    assert last.is_file()


def test_a_killed_run_resumes_from_its_last_step_checkpoint(ci_world, ci_caches, tmp_path):
    import signal
    import time

    exe = Path(sys.executable).with_name("prodrive")
    cmd = [
        str(exe),
        "train",
        "--data",
        str(ci_world),
        "--out",
        str(tmp_path / "run"),
        "--workers",
        "1",
        "model=prodrive",
        "model.preset=ci",
        f"data.metric_cache={ci_caches['synthetic_train']}",
        "train.max_epochs=4",
        "train.batch_size=4",
        "train.progress=false",
        "train.checkpoint_every_n_steps=3",
        "data.limit_scenes=16",
        f"data.feature_cache={tmp_path / 'fc'}",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    t0 = time.time()
    while not last.is_file() and p.poll() is None and time.time() - t0 < 240:
        time.sleep(0.2)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert last.is_file(), "no checkpoint before the kill"
    step_at_kill = torch.load(last, map_location="cpu", weights_only=True)["global_step"]
    assert 0 < step_at_kill < 16
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads((tmp_path / "run" / "train_summary.json").read_text())["global_step"] == 16  # 4 epochs x 4 steps
    assert f"resuming from {last}" in r.stdout and f"step {step_at_kill})" in r.stdout, r.stdout[-500:]


def test_bev_iou_of_a_trained_transfuser_is_reported_per_class(ci_world, tmp_path):
    from prodrive.cli.main import main

    cfg = apply_overrides(
        ExperimentConfig(),
        [
            "model=transfuser",
            "model.preset=ci",
            "train.max_epochs=1",
            "train.batch_size=8",
            "train.progress=false",
            "data.limit_scenes=16",
        ],
    )
    from prodrive.training.train import train

    last = train(_loader(ci_world), cfg, tmp_path / "tf")
    assert (
        main(
            [
                "eval-bev",
                "--agent",
                "transfuser",
                "--checkpoint",
                str(last),
                "--data",
                str(ci_world),
                "--split",
                "synthetic_navtest",
                "--max-scenes",
                "4",
                "--out",
                str(tmp_path / "iou.json"),
            ]
        )
        == 0
    )
    res = json.loads((tmp_path / "iou.json").read_text())
    from prodrive.data.scene_filter import load_scene_filter

    curated = len(load_scene_filter(ci_world / "scene_filters" / "synthetic_navtest.yaml").tokens)
    assert res["scenes"] == min(4, curated) > 0 and set(res["per_class"]) >= {"road", "walkway", "vehicle"}
    assert 0.0 <= res["per_class"]["road"] <= 1.0


def test_one_validation_path_refuses_inapplicable_keys_for_every_agent_and_bad_saved_configs():
    import dataclasses

    with pytest.raises(
        ConfigError, match="model.num_proposals is a ProDrive field; it does not apply to model=transfuser"
    ):
        apply_overrides(ExperimentConfig(), ["model=transfuser", "model.num_proposals=8"])
    with pytest.raises(ConfigError, match="model.hidden_dim applies to model=ego_status_mlp only, not ltf"):
        apply_overrides(ExperimentConfig(), ["model=ltf", "model.hidden_dim=64"])
    with pytest.raises(ConfigError, match="model.preset applies to"):
        apply_overrides(ExperimentConfig(), ["model=ego_status_mlp", "model.preset=small"])
    with pytest.raises(ConfigError, match="train.logger must be one of"):
        apply_overrides(ExperimentConfig(), ["train.logger=wandb"])
    saved = to_dict(apply_overrides(ExperimentConfig(), ["model=prodrive", "model.preset=ci"]))
    saved["loss"]["align_norm"] = "zscore"  # a hand-edited config.json goes through the same checks
    with pytest.raises(ConfigError, match="loss.align_norm must be one of"):
        from_dict(saved)
    saved["loss"]["align_norm"], saved["train"]["epochs"] = "minmax", 3
    with pytest.raises(ConfigError, match=r"unknown TrainConfig key\(s\) \['epochs'\]"):
        from_dict(saved)
    with pytest.raises(ConfigError, match="applies to model=transfuser only"):
        dataclasses.replace(
            ExperimentConfig(), model=dataclasses.replace(ExperimentConfig().model, transfuser_input="privileged")
        )


def test_the_paper_preset_carries_the_paper_recipe_and_user_overrides_win():
    cfg = apply_overrides(ExperimentConfig(), ["model=prodrive"])  # the paper preset is the default
    t = cfg.train
    assert (t.max_epochs, t.batch_size, t.strategy, t.precision, t.num_workers) == (15, 16, "ddp", "bf16-mixed", 8)
    assert cfg.loss.sim_target == "anchor"
    mine = apply_overrides(ExperimentConfig(), ["train.max_epochs=3", "model=prodrive", "loss.sim_target=online"])
    assert (mine.train.max_epochs, mine.loss.sim_target, mine.train.batch_size) == (3, "online", 16)
    small = apply_overrides(ExperimentConfig(), ["model=prodrive", "model.preset=small"])
    assert (small.train.max_epochs, small.loss.sim_target) == (20, "online")
    assert apply_overrides(ExperimentConfig(), ["model=transfuser"]).train.max_epochs == 20


def test_without_proactive_gradient_the_align_loss_does_not_reach_the_planner(ci_caches):
    import sys
    from pathlib import Path

    from prodrive.models.prodrive_config import prodrive_config
    from prodrive.training.prodrive_module import ProDriveModule

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from bench_model import batch  # random inputs of the preset's shapes

    feats, targets, _ = batch(prodrive_config("ci"), 2, "cpu")
    for pg in (True, False):
        module = ProDriveModule(
            to_dict(_cfg(ci_caches["synthetic_train"], f"model.proactive_gradient={str(pg).lower()}"))
        )
        out = module.model(feats, "random", targets["trajectory"])
        _, terms, _ = module.compute_losses(out, targets, list(module.store.index)[:2])
        assert terms["align"].requires_grad == pg  # w/o PG: L_align (part of L_reward) trains nothing of the planner


def test_weight_ema_is_what_checkpoints_hold_and_agents_drive(ci_world, tmp_path):
    from prodrive.agents import build_agent
    from prodrive.training.train import train

    cfg = apply_overrides(
        ExperimentConfig(),
        [
            "model=transfuser",
            "model.preset=ci",
            "train.max_epochs=1",
            "train.batch_size=4",
            "train.ema_decay=0.5",
            "train.progress=false",
            "data.limit_scenes=16",
        ],
    )
    last = train(_loader(ci_world), cfg, tmp_path / "ema")
    epoch = torch.load(next((tmp_path / "ema" / "checkpoints").glob("epoch*.ckpt")), weights_only=True)
    # mid-run checkpoints: state_dict = the average (what agents load), current_model_state = the raw weights
    avg, raw = epoch["state_dict"], epoch["current_model_state"]
    assert any(not torch.equal(avg[k], raw[k]) for k in avg if avg[k].is_floating_point())
    final = torch.load(last, weights_only=True)["state_dict"]
    assert all(torch.equal(final[k], avg[k]) for k in avg)  # one epoch: the final model is that average
    agent = build_agent("transfuser", str(last))
    agent.initialize()
    w = "model.traj_head.0.weight"
    assert torch.equal(agent.model.traj_head[0].weight, avg[w])
    with pytest.raises(ConfigError, match="ema_decay"):
        apply_overrides(ExperimentConfig(), ["model=transfuser", "train.ema_decay=1.0"])


def test_accel_dropout_hides_the_ego_acceleration_from_training_steps_only(monkeypatch):
    import sys
    from pathlib import Path

    from prodrive.models.prodrive_config import prodrive_config
    from prodrive.training.transfuser_module import TransfuserModule

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from bench_model import batch  # random inputs of the preset's shapes

    feats, targets, tokens = batch(prodrive_config("ci"), 4, "cpu")
    module = TransfuserModule(
        to_dict(apply_overrides(ExperimentConfig(), ["model=transfuser", "model.preset=ci", "train.accel_dropout=1"]))
    )
    seen = []
    monkeypatch.setattr(module, "log_terms", lambda *a, **k: None)
    real = module.forward
    monkeypatch.setattr(module, "forward", lambda f: seen.append(f["env_status"].clone()) or real(f))
    module._step((feats, targets, tokens), "train")
    module._step((feats, targets, tokens), "val")
    train_status, val_status = seen
    assert torch.all(train_status[:, 6:8] == 0) and torch.equal(train_status[:, :6], feats["env_status"][:, :6])
    assert torch.equal(val_status, feats["env_status"])  # validation (and driving) see the true acceleration
    assert feats["env_status"][:, 6:8].abs().sum() > 0  # the caller's batch is not modified
    with pytest.raises(ConfigError, match="accel_dropout"):
        apply_overrides(ExperimentConfig(), ["model=transfuser", "train.accel_dropout=1.5"])
    with pytest.raises(ConfigError, match="transfuser / ltf only"):
        apply_overrides(ExperimentConfig(), ["model=ego_status_mlp", "train.accel_dropout=0.5"])
