"""The one prepared GPU run: scorer parity and speed on the device, the paper models' inference and training step,
and a short ``prodrive train`` + ``prodrive eval`` on the device. Writes ``gpu_check.json`` and ``gpu_check.md``.

On the device machine (its image has torch, lightning, scipy, pillow, opencv; shapely and pyogrio travel as wheels,
``bash benchmarks/gpu_wheels.sh`` fetches them into .whl/, carried with ``carry=[".whl"]``):
    python3 -m pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl
    PYTHONPATH=/tmp/site:src PYTHONUNBUFFERED=1 python3 benchmarks/gpu_check.py --out $OUT
Built and tested here without a GPU (what CI can run; no GPU number comes from it):
    python benchmarks/gpu_check.py --device cpu --quick --out /tmp/gpu_check

Sections:
1. scorer parity on the device (float64): all 39 golden trajectories, the seven fields equal to the CPU results of
   the same run, simulated states within 1e-9;
2. scorer ms per trajectory for B x K = 1 x 64, 16 x 64, 64 x 64, 16 x 256 on golden and dense scenes, the CPU
   figure of the same batch beside it (the 1,024-proposal goal is <= 20 ms on one H100);
3. ``paper`` ProDrive and TransFuser: inference ms per scene at batch 1 (fp32 and bf16 autocast), a training step at
   batch 16 under bf16 autocast (every loss, online PDM targets on the device), peak device memory, the ratio;
4. ``prodrive train`` of the paper preset for ``--train-minutes`` on a generated world on the device (the loss goes
   down, a checkpoint is written) and ``prodrive eval`` from it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_model import batch, time_infer, time_train, training_module  # noqa: E402
from bench_scoring import inputs  # noqa: E402
from dense_scenes import dense_inputs  # noqa: E402
from prodrive.scoring import PDMScorerConfig, SceneBatch, score_proposals  # noqa: E402
from prodrive.scoring.interchange import load_interchange  # noqa: E402
from prodrive.scoring.score import RESULT_FIELDS  # noqa: E402

GOLDEN = HERE.parent / "tests" / "data" / "golden_pdm"


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def scorer_parity(device: str) -> dict:
    """Score every golden trajectory on ``device`` and on the CPU in one batched call each; compare."""
    names = sorted(p.name.replace(".result.json", "") for p in (GOLDEN / "full").glob("*.result.json"))
    props, counts = [], []
    for n in names:
        trajs = json.loads((GOLDEN / "scenes" / f"{n}.json").read_text())["trajectories"]
        props.append(torch.tensor(np.array(list(trajs.values()))))
        counts.append(len(trajs))
    k = max(counts)
    padded = torch.stack([torch.cat([p, p[:1].expand(k - len(p), -1, -1)]) for p in props])
    out = {}
    for dev in ("cpu", device):
        scenes = [load_interchange(GOLDEN / "full" / f"{n}.result.json", device=dev) for n in names]
        out[dev] = score_proposals(padded.to(dev), SceneBatch.collate(scenes), PDMScorerConfig(), keep_states=True)
    cpu, dev = out["cpu"], out[device]
    mask = torch.zeros(padded.shape[:2], dtype=torch.bool)
    for b, c in enumerate(counts):
        mask[b, :c] = True
    fields_equal = {f: bool(torch.equal(getattr(cpu, f)[mask], getattr(dev, f).cpu()[mask])) for f in RESULT_FIELDS}
    states = float((cpu.simulated_states[mask] - dev.simulated_states.cpu()[mask]).abs().max())
    return {
        "trajectories": int(mask.sum()),
        "fields_equal": fields_equal,
        "max_state_diff": states,
        "ok": all(fields_equal.values()) and states <= 1e-9,
    }


def scorer_speed(device: str, grid: list[tuple[int, int]], repeats: int) -> list[dict]:
    rows = []
    for kind, make in (("golden", inputs), ("dense", dense_inputs)):
        for b, k in grid:
            row = {"scenes": kind, "B": b, "K": k}
            for dev in dict.fromkeys(["cpu", device]):
                props, sb = make(dev, b, k)
                for idx, ego in zip(sb.polygon_indices, sb.ego_state.tolist()):
                    idx.grid((ego[0], ego[1]))
                score_proposals(props, sb)
                times = []
                for _ in range(repeats):
                    _sync(dev)
                    t0 = time.perf_counter()
                    score_proposals(props, sb)
                    _sync(dev)
                    times.append(time.perf_counter() - t0)
                row[f"{dev.split(':')[0]}_ms_per_traj"] = 1e3 * float(np.median(times)) / (b * k)
            rows.append(row)
    return rows


def models(device: str, preset: str, b: int, steps: int) -> list[dict]:
    from prodrive.models.prodrive_config import prodrive_config

    feats, targets, toks = batch(prodrive_config(preset), b, device)
    rows = []
    for agent in ("prodrive", "transfuser"):
        module = training_module(agent, preset, device)
        if device.startswith("cuda"):
            torch.cuda.reset_peak_memory_stats()
        fp32 = time_infer(module.model, feats, device, 5)
        with torch.autocast(device.split(":")[0], dtype=torch.bfloat16, enabled=device.startswith("cuda")):
            bf16 = time_infer(module.model, feats, device, 5)
            step, _ = time_train(module, (feats, targets, toks), device, steps, warmup=2)
        row = {
            "agent": agent,
            "preset": preset,
            "batch": b,
            "params_M": sum(p.numel() for p in module.parameters()) / 1e6,
            "infer_fp32_ms": 1e3 * fp32,
            "infer_bf16_ms": 1e3 * bf16,
            "train_step_bf16_s": step,
        }
        if device.startswith("cuda"):
            row["peak_gpu_mb"] = torch.cuda.max_memory_allocated() / 2**20
        rows.append(row)
        del module
    rows[0]["vs_transfuser_infer"] = rows[0]["infer_fp32_ms"] / rows[1]["infer_fp32_ms"]
    rows[0]["vs_transfuser_train"] = rows[0]["train_step_bf16_s"] / rows[1]["train_step_bf16_s"]
    return rows


def train_and_eval(device: str, out: Path, preset: str, world_preset: str, minutes: float) -> dict:
    """Generate a world, train ``preset`` ProDrive on the device for ``minutes``, evaluate the checkpoint."""
    exe = [sys.executable, "-m", "prodrive.cli.main"]
    world, run = out / "world", out / "run"
    t0 = time.perf_counter()
    subprocess.run(
        exe + ["world", "--preset", world_preset, "--out", str(world), "--train-logs", "2", "--test-logs", "1"],
        check=True,
        capture_output=True,
        text=True,
    )
    t_world = time.perf_counter() - t0
    accel = "gpu" if device.startswith("cuda") else "cpu"
    over = [
        "model=prodrive",
        f"model.preset={preset}",
        "loss.sim_target=online",  # no anchor table on the device; the paper recipe's other settings stay
        f"data.metric_cache={world / 'metric_cache' / 'synthetic_train'}",
        f"train.max_time_minutes={minutes}",
        "train.max_epochs=1000",
        f"train.accelerator={accel}",
        "train.devices=1",
        "train.batch_size=4",
        "train.progress=false",
    ]
    if device.startswith("cuda"):
        over.append("train.precision=bf16-mixed")
    t0 = time.perf_counter()
    tr = subprocess.run(exe + ["train", "--data", str(world), "--out", str(run), *over], capture_output=True, text=True)
    t_train = time.perf_counter() - t0
    ckpt = run / "checkpoints" / "last.ckpt"
    res = {
        "world_s": t_world,
        "train_s": t_train,
        "train_rc": tr.returncode,
        "checkpoint": ckpt.is_file(),
        "train_tail": tr.stdout[-600:] + tr.stderr[-600:],
    }
    metrics = sorted((run / "logs").rglob("metrics.csv"))
    if metrics:
        import csv

        losses = [float(r["train/loss_step"]) for r in csv.DictReader(metrics[-1].open()) if r.get("train/loss_step")]
        if losses:
            k = max(1, len(losses) // 5)
            res |= {
                "loss_first": float(np.mean(losses[:k])),
                "loss_last": float(np.mean(losses[-k:])),
                "steps": len(losses),
            }
    if ckpt.is_file():
        ev = subprocess.run(
            exe
            + [
                "eval",
                "--data",
                str(world),
                "--split",
                "synthetic_test",
                "--agent",
                "prodrive",
                "--checkpoint",
                str(ckpt),
                "--metric-cache",
                str(world / "metric_cache" / "synthetic_test"),
                "--out",
                str(out / "eval"),
            ],
            capture_output=True,
            text=True,
        )
        res["eval_rc"] = ev.returncode
        summary = out / "eval" / "prodrive.summary.json"
        if summary.is_file():
            res["eval_pdms"] = json.loads(summary.read_text())["pdms"]
    return res


def _markdown(res: dict) -> str:
    lines = [f"# GPU check: {res['device_name']} ({res['device']}), torch {res['torch']}", ""]
    p = res["parity"]
    lines += [
        f"Scorer parity on the device: {p['trajectories']} golden trajectories, seven fields equal to the CPU: "
        f"{all(p['fields_equal'].values())}; max state difference {p['max_state_diff']:.2e} -> "
        f"**{'ok' if p['ok'] else 'FAILED'}**",
        "",
    ]
    dev = res["device"].split(":")[0]
    lines += ["| scenes | B | K | device ms / traj | CPU ms / traj |", "|---|---|---|---|---|"]
    for r in res["scorer"]:
        lines.append(
            f"| {r['scenes']} | {r['B']} | {r['K']} | {r.get(f'{dev}_ms_per_traj', float('nan')):.4f} | "
            f"{r['cpu_ms_per_traj']:.4f} |"
        )
    lines += [
        "",
        "| model | preset | params M | infer fp32 ms | infer bf16 ms | train step bf16 s (batch) | peak MB |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in res["models"]:
        lines.append(
            f"| {r['agent']} | {r['preset']} | {r['params_M']:.1f} | {r['infer_fp32_ms']:.1f} | "
            f"{r['infer_bf16_ms']:.1f} | "
            f"{r['train_step_bf16_s']:.3f} ({r['batch']}) | {r.get('peak_gpu_mb', float('nan')):.0f} |"
        )
    t = res.get("train")
    if t:
        lines += [
            "",
            f"prodrive train: rc {t['train_rc']}, {t.get('steps', 0)} logged steps in {t['train_s']:.0f} s, loss "
            f"{t.get('loss_first', float('nan')):.3f} -> {t.get('loss_last', float('nan')):.3f}, checkpoint "
            f"{t['checkpoint']}; "
            f"prodrive eval rc {t.get('eval_rc')}, PDMS {t.get('eval_pdms', float('nan')):.3f}",
        ]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--quick", action="store_true", help="small sizes (a CPU build check; its numbers mean nothing)")
    ap.add_argument("--out", default=os.environ.get("OUT", "gpu_check_out"))
    ap.add_argument("--train-minutes", type=float, default=2.0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit(
            "error: --device cuda but torch sees no CUDA device (use --device cpu --quick for a build check)"
        )
    name = (
        torch.cuda.get_device_name(0) if args.device.startswith("cuda") else platform.processor() or platform.machine()
    )
    res: dict = {"device": args.device, "device_name": name, "torch": torch.__version__, "quick": args.quick}
    t0 = time.perf_counter()
    res["parity"] = scorer_parity(args.device)
    print(f"parity: {res['parity']}", flush=True)
    grid = [(1, 64), (16, 64)] if args.quick else [(1, 64), (16, 64), (64, 64), (16, 256)]
    res["scorer"] = scorer_speed(args.device, grid, 1 if args.quick else 5)
    print(f"scorer: {res['scorer']}", flush=True)
    preset, b, steps = ("ci", 2, 1) if args.quick else ("paper", 16, 5)
    res["models"] = models(args.device, preset, b, steps)
    print(f"models: {res['models']}", flush=True)
    res["train"] = train_and_eval(
        args.device, out / "work", "ci" if args.quick else "paper", "ci", 0.2 if args.quick else args.train_minutes
    )
    print(f"train: { {k: v for k, v in res['train'].items() if k != 'train_tail'} }", flush=True)
    res["seconds"] = time.perf_counter() - t0
    (out / "gpu_check.json").write_text(json.dumps(res, indent=1) + "\n")
    (out / "gpu_check.md").write_text(_markdown(res))
    print(_markdown(res))
    print(f"wrote {out / 'gpu_check.json'} and {out / 'gpu_check.md'} in {res['seconds']:.0f} s")


if __name__ == "__main__":
    main()
