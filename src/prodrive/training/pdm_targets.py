"""Per-proposal PDM targets for training (docs/model.md), computed with our exact scorer.

* :func:`online_targets`: every proposal of the batch is simulated and scored against its scene's metric cache
  (iPad's online targets): PDMS and the five sub-scores, the first at-fault-collision / TTC agents' corners per
  0.1 s step in the ego frame up to the infraction, and the per-step [non-drivable, oncoming] ego-area flags.
* :class:`AnchorTargets`: WoTE's nearest-anchor lookup into the precomputed anchor metric table.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import torch

from prodrive.scoring import PDMScorerConfig, SceneBatch, score_proposals
from prodrive.scoring.anchor_table import load_anchor_table
from prodrive.scoring.cache_io import load_manifest, read_verified
from prodrive.scoring.config import EgoAreaIndex
from prodrive.scoring.interchange import scene_from_interchange
from prodrive.scoring.scene import ScoringScene

SUBSCORES = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "ego_progress",
    "time_to_collision_within_bound",
    "comfort",
)


class MetricCacheStore:
    """Loads the :class:`ScoringScene` of a token from a complete metric cache, keeping the last ``capacity`` in
    memory.
    """

    def __init__(self, cache_dir: str | Path, capacity: int = 1024, verify: bool = True) -> None:
        self.dir = Path(cache_dir)
        self.manifest = load_manifest(self.dir, require_complete=True)
        self.index = self.manifest["tokens"]
        self.capacity = capacity
        self.verify = verify  # every file read is checked against the manifest's SHA-256
        self._lru: OrderedDict[str, ScoringScene] = OrderedDict()

    def __contains__(self, token: str) -> bool:
        return token in self.index

    def get(self, token: str) -> ScoringScene:
        if token in self._lru:
            self._lru.move_to_end(token)
            return self._lru[token]
        if token not in self.index:
            raise KeyError(f"token {token} is not in the metric cache {self.dir}")
        path = self.dir / self.index[token] / f"{token}.json.gz"
        scene = scene_from_interchange(
            read_verified(self.dir, self.manifest, self.index[token], token, self.verify), source=str(path)
        )
        self._lru[token] = scene
        if len(self._lru) > self.capacity:
            self._lru.popitem(last=False)
        return scene


def _to_ego_frame(corners: torch.Tensor, ego: torch.Tensor) -> torch.Tensor:
    """(B, ..., 2) global points -> ego frame of (B, 3) rear-axle poses."""
    shape = corners.shape
    pts = corners.reshape(shape[0], -1, 2) - ego[:, None, :2]
    c, s = torch.cos(ego[:, 2])[:, None], torch.sin(ego[:, 2])[:, None]
    x = pts[..., 0] * c + pts[..., 1] * s
    y = -pts[..., 0] * s + pts[..., 1] * c
    return torch.stack([x, y], -1).reshape(shape)


@torch.no_grad()
def online_targets(
    proposals: torch.Tensor,
    scenes: list[ScoringScene],
    config: PDMScorerConfig = PDMScorerConfig(),
    sim_steps: int = 40,
) -> dict[str, torch.Tensor]:
    """Score (B, K, T, 3) ego-frame proposals against B scenes; targets on the proposals' device (float32).

    Returns:
        pdms (B, K); subscores (B, K, 5) [NC, DAC, EP, TTC, C]; area (B, K, S, 2) [non-drivable, oncoming];
        key_corners (B, K, S, 2, 4, 2) ego frame [m]; key_valid (B, K, S, 2) bool (agent 0: first at-fault collision,
        agent 1: first TTC violation; valid up to and including the infraction step).
    """
    dev = proposals.device
    batch = SceneBatch.collate(scenes)
    res = score_proposals(proposals.detach().to(torch.float64).to(batch.device), batch, config)
    b, k = res.score.shape
    steps = torch.arange(1, sim_steps + 1, device=batch.device)  # state index of each 0.1 s step
    corners_all = _to_ego_frame(batch.obs_corners, batch.ego_state[:, :3])  # (B, 51, A, 4, 2)
    key_c, key_v = [], []
    for agent, time in ((res.collision_agent_idx, res.collision_time_idx), (res.ttc_agent_idx, res.ttc_time_idx)):
        a = agent.clamp(min=0)  # (B, K)
        bi = torch.arange(b, device=batch.device)[:, None, None]
        si = steps[None, None, :].expand(b, k, -1)
        ai = a[:, :, None].expand(-1, -1, sim_steps)
        c = corners_all[bi, si, ai]  # (B, K, S, 4, 2)
        v = (agent[:, :, None] >= 0) & (si <= time[:, :, None]) & batch.obs_valid[bi, si, ai]
        key_c.append(c)
        key_v.append(v)
    area = res.ego_areas[:, :, 1 : sim_steps + 1][..., [EgoAreaIndex.NON_DRIVABLE_AREA, EgoAreaIndex.ONCOMING_TRAFFIC]]
    out = {
        "pdms": res.score,
        "subscores": torch.stack([getattr(res, n) for n in SUBSCORES], -1),
        "area": area,
        "key_corners": torch.stack(key_c, 3),
        "key_valid": torch.stack(key_v, 3),
    }
    return {n: (v.to(dev, torch.float32) if v.is_floating_point() else v.to(dev)) for n, v in out.items()}


class AnchorTargets:
    """WoTE's simulation targets: the anchor table row of the nearest anchor (24-d L2, detached) per proposal."""

    def __init__(self, anchors_path: str | Path, table_dir: str | Path) -> None:
        from prodrive.training.anchors import load_anchors

        self.anchors = load_anchors(anchors_path)  # (N, 8, 3) ego frame
        self.table = load_anchor_table(table_dir)
        n = self.anchors.shape[0]
        some = next(iter(self.table.values()))[0]
        if some.shape[-1] != n:
            raise ValueError(f"anchor table {table_dir} has {some.shape[-1]} anchors, {anchors_path} has {n}")

    @torch.no_grad()
    def __call__(self, proposals: torch.Tensor, tokens: list[str]) -> torch.Tensor:
        """(B, K, T, 3) -> (B, K, 5) sub-scores of the nearest anchors."""
        missing = [t for t in tokens if t not in self.table]
        if missing:
            raise KeyError(f"{len(missing)} token(s) have no anchor-table row, e.g. {missing[0]}")
        d = torch.cdist(
            proposals.detach().flatten(2).float().cpu(), self.anchors.flatten(1)[None].expand(len(tokens), -1, -1)
        )
        idx = d.argmin(-1)  # (B, K)
        rows = torch.stack([torch.from_numpy(self.table[t][0]) for t in tokens])  # (B, 5, N)
        return torch.gather(rows, 2, idx[:, None].expand(-1, 5, -1)).transpose(1, 2).to(proposals.device)
