"""A scored scene: the tracked ego footprints over 4 s, the GT agents, the reference trajectories, the verdict."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402

from prodrive.scoring import SceneBatch, score_proposals  # noqa: E402
from prodrive.scoring.config import PACIFICA  # noqa: E402
from prodrive.scoring.geometry import ego_coords  # noqa: E402
from prodrive.scoring.interchange import scene_from_interchange  # noqa: E402

TYPE_COLORS = {"ROADBLOCK": "#e8e8e8", "INTERSECTION": "#d8d8d8", "CARPARK_AREA": "#f0e6a0"}


def _local(xy: np.ndarray, ego: np.ndarray) -> np.ndarray:
    c, s = np.cos(ego[2]), np.sin(ego[2])
    d = xy - ego[:2]
    x = c * d[..., 0] + s * d[..., 1]
    y = -s * d[..., 0] + c * d[..., 1]
    return np.stack([-y, x], -1)  # plot: horizontal = -y (left is left), vertical = x (forward up)


def plot_scored_scene(block: dict, trajectories: dict[str, np.ndarray], title: str = "", radius: float = 40.0):
    """BEV of one metric cache with each named trajectory's tracked footprints coloured by time.

    Args:
        block: the scene's interchange (docs/scoring.md) metric cache. trajectories: name -> (8, 3) ego-frame poses.
    """
    scene = scene_from_interchange(block)
    names = list(trajectories)
    props = torch.tensor(np.stack([trajectories[n] for n in names]))[None]
    res = score_proposals(props, SceneBatch.collate([scene]), keep_states=True)
    ego = np.asarray(block["ego_state_array"][:3])
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 6.5), squeeze=False)
    for k, name in enumerate(names):
        ax = axes[0, k]
        for d in block["drivable_area_map"]:
            if d["type"] in TYPE_COLORS:
                ax.add_patch(
                    MplPolygon(
                        _local(np.asarray(d["polygon"]), ego),
                        closed=True,
                        fc=TYPE_COLORS[d["type"]],
                        ec="#aaaaaa",
                        lw=0.5,
                    )
                )
        for d in block["drivable_area_map"]:
            if d["type"] in ("LANE", "LANE_CONNECTOR"):
                ring = _local(np.asarray(d["polygon"]), ego)
                ax.plot(*np.vstack([ring, ring[:1]]).T, color="#bbbbbb", lw=0.4)
        cl = _local(np.asarray(block["centerline"])[:, :2], ego)
        ax.plot(cl[:, 0], cl[:, 1], "--", color="#6a8fc8", lw=1, label="centreline")
        obs = block["observation_10hz"]
        for t in (0, 20, 40):
            for o in obs[t]:
                ax.add_patch(
                    MplPolygon(
                        _local(np.asarray(o["polygon"]), ego),
                        closed=True,
                        fc="#1f77b4" if o["is_agent_instance"] else "#ff7f0e",
                        ec="k",
                        lw=0.5,
                        alpha=1.0 if t == 0 else 0.25,
                    )
                )
        coords = ego_coords(res.simulated_states[0, k], PACIFICA).numpy()  # (41, 5, 2)
        cmap = plt.get_cmap("viridis")
        for t in range(0, 41, 4):
            ax.add_patch(MplPolygon(_local(coords[t, :4], ego), closed=True, fill=False, ec=cmap(t / 40), lw=1.2))
        pdm = _local(np.asarray(block["pdm_closed_states_10hz"])[:, :2], ego)
        ax.plot(pdm[:, 0], pdm[:, 1], color="#9467bd", lw=1.5, label="PDM-Closed")
        r = res.result(0, k)
        fails = [
            f"{m}={r[key]:.2f}"
            for m, key in (
                ("NC", "no_at_fault_collisions"),
                ("DAC", "drivable_area_compliance"),
                ("TTC", "time_to_collision_within_bound"),
                ("C", "comfort"),
            )
            if r[key] < 1.0
        ]
        ct, tt = int(res.collision_time_idx[0, k]), int(res.ttc_time_idx[0, k])
        if ct >= 0:
            ax.add_patch(
                MplPolygon(
                    _local(coords[ct, :4], ego),
                    closed=True,
                    fc="red",
                    alpha=0.6,
                    label=f"at-fault collision t={ct / 10:.1f}s",
                )
            )
        if tt >= 0:
            ax.add_patch(
                MplPolygon(
                    _local(coords[tt, :4], ego),
                    closed=True,
                    fc="orange",
                    alpha=0.5,
                    label=f"TTC violation t={tt / 10:.1f}s",
                )
            )
        off = np.nonzero(res.ego_areas[0, k, :, 1].numpy())[0]
        if len(off):
            ax.add_patch(
                MplPolygon(
                    _local(coords[off[0], :4], ego),
                    closed=True,
                    fc="magenta",
                    alpha=0.5,
                    label=f"off road t={off[0] / 10:.1f}s",
                )
            )
        ax.set_title(
            f"{name}: PDMS {r['score']:.3f}  EP {r['ego_progress']:.2f}"
            + ("  fails: " + ", ".join(fails) if fails else ""),
            fontsize=9,
        )
        ax.set_xlim(-radius, radius)
        ax.set_ylim(-radius / 2, 1.5 * radius)
        ax.set_aspect("equal")
        ax.legend(loc="lower left", fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def save_scored_scene(block: dict, trajectories: dict[str, np.ndarray], out: str | Path, title: str = "") -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plot_scored_scene(block, trajectories, title)
    fig.savefig(out, dpi=80, bbox_inches="tight")
    plt.close(fig)
    return out
