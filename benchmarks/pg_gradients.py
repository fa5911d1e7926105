"""Diagnostic: which loss terms pull ProDrive's planner, and which way (the proactive gradient, paper Sec. 3.4).

For a trained ProDrive run, on ``--batches`` training batches (the run's own config, feature and metric caches), the
gradient of every weighted loss term with respect to the Ego Module's parameters (the planner): its norm, and its
cosine with the planner's own losses (L_traj, L_score, key agents, ego area, BEV, detection) and with L_traj alone.
The Environment Module's terms (L_im, L_sim, L_align, the BEV decoders) reach the planner only through the proactive
gradient; with ``model.proactive_gradient=false`` (w/o PG) their rows are zero. A large Env-term norm with a negative
cosine is a world-model loss that pushes the planner against imitation.

    python benchmarks/pg_gradients.py --run OUT/runs/prodrive/seed0 --data W [--batches 8] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

PLANNER_TERMS = ("traj", "score", "key_valid", "key_state", "area", "ego_bev", "det_cls", "det_box")


def cos(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(torch.nn.functional.cosine_similarity(a, b, dim=0)) if a.norm() > 0 and b.norm() > 0 else 0.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", required=True, help="a `prodrive train` output folder (config.json, checkpoints/)")
    ap.add_argument("--data", required=True)
    ap.add_argument("--batches", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    torch.set_num_threads(1)
    from torch.utils.data import DataLoader

    from prodrive.data.loader import SceneLoader
    from prodrive.data.paths import data_paths
    from prodrive.data.scene_filter import load_scene_filter
    from prodrive.training.config import from_dict, to_dict
    from prodrive.training.prodrive_module import ProDriveModule
    from prodrive.training.train import collate, prodrive_datasets

    run = Path(args.run)
    cfg = from_dict(json.loads((run / "config.json").read_text()))
    if cfg.model.agent != "prodrive":
        raise SystemExit(f"{run}/config.json: agent {cfg.model.agent!r}, this diagnostic is for prodrive")
    paths, yaml_path = data_paths(args.data, "synthetic_train")
    loader = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path), maps_root=paths.maps_root)
    train_ds, _ = prodrive_datasets(loader, cfg, run)
    module = ProDriveModule(to_dict(cfg))
    state = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)["state_dict"]
    module.load_state_dict(state)
    module.train()
    weights = module.term_weights()
    params = [p for p in module.model.ego.parameters() if p.requires_grad]
    g = torch.Generator().manual_seed(args.seed)
    dl = DataLoader(train_ds, batch_size=cfg.train.batch_size, shuffle=True, collate_fn=collate, generator=g)
    rows: dict[str, list[dict]] = {}
    for i, (feats, targets, tokens) in enumerate(dl):
        if i == args.batches:
            break
        out = module.model(feats, cfg.loss.future_proposal, targets["trajectory"])
        _, terms, _ = module.compute_losses(out, targets, list(tokens))
        grads = {}
        for name, term in terms.items():
            if not term.requires_grad:  # w/o PG detaches L_align entirely
                grads[name] = torch.zeros(sum(p.numel() for p in params))
                continue
            gs = torch.autograd.grad(weights[name] * term, params, retain_graph=True, allow_unused=True)
            grads[name] = torch.cat([(torch.zeros_like(p) if x is None else x).reshape(-1) for x, p in zip(gs, params)])
        own = sum(v for k, v in grads.items() if k in PLANNER_TERMS)
        for name, v in grads.items():
            rows.setdefault(name, []).append(
                {"norm": float(v.norm()), "cos_planner": cos(v, own), "cos_traj": cos(v, grads["traj"])}
            )
        print(f"batch {i + 1}/{args.batches}", flush=True)
    table = {
        k: {m: sum(r[m] for r in rs) / len(rs) for m in ("norm", "cos_planner", "cos_traj")} for k, rs in rows.items()
    }
    lines = [
        f"Gradients on the planner (Ego Module) parameters, {run}, mean over {args.batches} batches:",
        "",
        "| term | weight | grad norm | cos with planner's own terms | cos with L_traj | reaches the planner via |",
        "|---|---|---|---|---|---|",
    ]
    for k, r in table.items():
        via = "its own heads" if k in PLANNER_TERMS else "the proactive gradient"
        lines.append(
            f"| {k} | {weights[k]:g} | {r['norm']:.4f} | {r['cos_planner']:+.2f} | {r['cos_traj']:+.2f} | {via} |"
        )
    print("\n".join(lines))
    if args.json:
        Path(args.json).write_text(json.dumps({"run": str(run), "batches": args.batches, "terms": table}, indent=1))


if __name__ == "__main__":
    main()
