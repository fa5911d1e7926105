"""ProDrive's K proposals in one scene, coloured by the world model's score R^k; the driven one and the log's future."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402

from prodrive.viz.figure import save_figure  # noqa: E402
from prodrive.viz.scored import TYPE_COLORS, _local  # noqa: E402


def _ego_to_plot(poses: np.ndarray) -> np.ndarray:
    return np.stack([-poses[..., 1], poses[..., 0]], -1)


def save_proposals_picture(
    block: dict,
    proposals: np.ndarray,
    scores: np.ndarray,
    selected: int,
    path: str | Path,
    gt: np.ndarray | None = None,
    pdms: np.ndarray | None = None,
    title: str = "",
    radius: float = 40.0,
) -> Path:
    """BEV of a metric cache with (K, 8, 3) ego-frame proposals coloured by (K,) scores; returns the file.

    ``pdms`` (K,), when given, is drawn in a second panel (the scorer's truth for the same proposals).
    """
    ego = np.asarray(block["ego_state_array"][:3])
    panels = [("world-model score $R^k$", scores)] + ([("PDMS (scorer)", pdms)] if pdms is not None else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 6.5), squeeze=False)
    for ax, (label, vals) in zip(axes[0], panels):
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
        for o in block["observation_10hz"][0]:
            ax.add_patch(
                MplPolygon(
                    _local(np.asarray(o["polygon"]), ego),
                    closed=True,
                    fc="#1f77b4" if o["is_agent_instance"] else "#ff7f0e",
                    ec="k",
                    lw=0.5,
                )
            )
        v = np.asarray(vals, dtype=float)
        norm = (v - v.min()) / (np.ptp(v) + 1e-9)
        cmap = plt.get_cmap("viridis")
        for k in np.argsort(norm):
            xy = _ego_to_plot(np.concatenate([np.zeros((1, 3)), proposals[k]]))
            ax.plot(xy[:, 0], xy[:, 1], color=cmap(norm[k]), lw=1.0, alpha=0.8, zorder=3)
        xy = _ego_to_plot(np.concatenate([np.zeros((1, 3)), proposals[selected]]))
        ax.plot(xy[:, 0], xy[:, 1], color="#d62728", lw=2.5, label=f"driven (#{selected})", zorder=4)
        if gt is not None:
            g = _ego_to_plot(np.concatenate([np.zeros((1, 3)), gt]))
            ax.plot(g[:, 0], g[:, 1], "k--", lw=1.5, label="log (human)", zorder=5)
        ax.add_patch(
            MplPolygon(
                _ego_to_plot(np.array([[4.05, 1.15], [-1.1, 1.15], [-1.1, -1.15], [4.05, -1.15]])),
                closed=True,
                fc="#f4a6a6",
                ec="k",
                lw=0.8,
                alpha=0.6,
                zorder=1,
            )
        )
        sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(v.min(), v.max()))
        fig.colorbar(sm, ax=ax, fraction=0.046, pad=0.02, label=label)
        ax.set_xlim(-radius / 2, radius / 2)
        ax.set_ylim(-radius / 4, radius)
        ax.set_aspect("equal")
        ax.legend(loc="lower left", fontsize=8)
        ax.set_title(f"{title}\n{label}", fontsize=9)
    return save_figure(fig, path)


def save_agent_proposals(agent, loader, block: dict, token: str, path: str | Path) -> Path:
    """Run a ProDrive agent (``agent.plan``) on one scene and draw its proposals with their true PDMS.

    Args:
        agent: a :class:`~prodrive.agents.prodrive_agent.ProDriveAgent`. loader: a SceneLoader with the agent's
            sensor config. block: the scene's metric cache (interchange (docs/scoring.md)).
    """
    import torch

    from prodrive.scoring import SceneBatch, score_proposals
    from prodrive.scoring.interchange import scene_from_interchange

    res = agent.plan(loader.get_agent_input_from_token(token))
    props = res.ego.trajectories[0].double().numpy()
    pdms = (
        score_proposals(torch.as_tensor(props)[None], SceneBatch.collate([scene_from_interchange(block)]))
        .score[0]
        .numpy()
    )
    gt = np.asarray(loader.get_scene_from_token(token).get_future_trajectory(8).poses)
    sel = int(res.selected[0])
    return save_proposals_picture(
        block,
        props,
        res.reward.score[0].numpy(),
        sel,
        path,
        gt=gt,
        pdms=pdms,
        title=f"{token}: driven PDMS {pdms[sel]:.2f}",
    )
