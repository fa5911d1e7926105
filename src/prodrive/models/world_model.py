"""ProDrive's Environment Module: BEV world model and reward heads (paper Sec. 3.3; docs/model.md, after WoTE).

The TransFuser BEV (h*w tokens) is copied per candidate; the action token a^k (trajectory geometry + ego status) is
splatted into it at the ego origin; then a transformer runs N times over ``[a_i; s_i; B_i] + P_scene`` where s_i is
the injected ego token of the planner (ProDrive paper Sec. 3.4). The reward feature aggregates all BEV states, action
and state
tokens; an imitation head and five simulation heads [NC, DAC, EP, TTC, C] give the final score R^k.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from prodrive.models.layers import encoder, mlp


@dataclass
class RewardOutput:
    """Per-candidate rewards (B batch, K candidates)."""

    imitation_logits: torch.Tensor  # (B, K) softmax over K = r_im
    sim_logits: torch.Tensor  # (B, K, 5) sigmoid = [NC, DAC, EP, TTC, C]
    score: torch.Tensor  # (B, K) R^k (log domain)
    final_bev: torch.Tensor | None = None  # (B, K, h*w, D) B_N per candidate
    bev_states: list[torch.Tensor] | None = None  # N + 1 x (B, K, h*w, D): B_0 (action splat) ... B_N


def final_score(imitation_logits: torch.Tensor, sim_logits: torch.Tensor, weights: tuple[float, ...]) -> torch.Tensor:
    """R^k = w0 log r_im + w1 log S_NC + w2 log S_DAC + w3 log(5 S_TTC + 2 S_C + 5 S_EP) (WoTE
    ``weighted_reward_calculation``).

    Computed with log_softmax / logsigmoid (AMP-safe). Shapes: (B, K), (B, K, 5) -> (B, K).
    """
    log_im = F.log_softmax(imitation_logits.float(), dim=-1)
    s = sim_logits.float()
    p = torch.sigmoid(s)
    weighted = 5.0 * p[..., 3] + 2.0 * p[..., 4] + 5.0 * p[..., 2]
    return (
        weights[0] * log_im
        + weights[1] * F.logsigmoid(s[..., 0])
        + weights[2] * F.logsigmoid(s[..., 1])
        + weights[3] * torch.log(weighted.clamp(min=1e-6))
    )


class ActionEncoder(nn.Module):
    """a^k = MLP([status-enc ; TransformerEnc_K(MLP(flatten tau^k))]) (WoTE ``encode_traj_into_ego_feat``)."""

    def __init__(self, dim: int, heads: int, ffn: int, num_poses: int, dropout: float) -> None:
        super().__init__()
        self.traj = nn.Sequential(nn.Linear(num_poses * 3, dim // 2), nn.ReLU(inplace=True), nn.Linear(dim // 2, dim))
        self.across = encoder(dim, heads, ffn, 2, dropout)
        self.status = nn.Linear(8, dim)
        self.out = nn.Sequential(nn.Linear(2 * dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))

    def forward(self, trajectories: torch.Tensor, status: torch.Tensor) -> torch.Tensor:
        """(B, K, T, 3) + (B, 8) -> (B, K, D)."""
        x = self.across(self.traj(trajectories.flatten(2)))
        s = self.status(status)[:, None].expand_as(x)
        return self.out(torch.cat([s, x], -1))


def splat(bev: torch.Tensor, token: torch.Tensor, xy: torch.Tensor, bev_hw: tuple[int, int]) -> torch.Tensor:
    """Add ``token`` bilinearly into the BEV grid at metric positions (WoTE ``inject_ego_feat_to_bev_map``).

    Grid geometry (WoTE quirk, kept): rows cover x in [0, 32] m, columns y in [-32, 32] m, origin at (row 0, col w/2).

    Args:
        bev: (B, K, h*w, D). token: (B, K, D). xy: (B, K, 2) [m]; ego frame (detached by the caller).
    """
    h, w = bev_hw
    r = xy[..., 0] / (32.0 / h)
    c = xy[..., 1] / (64.0 / w) + w / 2.0
    r0, c0 = torch.floor(r), torch.floor(c)
    weights = torch.zeros(bev.shape[:2] + (h * w,), dtype=bev.dtype, device=bev.device)
    for dr in (0, 1):
        for dc in (0, 1):
            ri, ci = r0 + dr, c0 + dc
            wgt = (1 - (r - ri).abs()) * (1 - (c - ci).abs())
            ok = (ri >= 0) & (ri < h) & (ci >= 0) & (ci < w)
            idx = (ri.clamp(0, h - 1) * w + ci.clamp(0, w - 1)).long()
            weights.scatter_add_(-1, idx[..., None], (wgt * ok).to(bev.dtype)[..., None])
    return bev + weights[..., None] * token[:, :, None, :]


class RewardConv(nn.Module):
    """(B*K, (N+1) D, h, w) stacked BEV states -> (B*K, D): 2 x (conv3x3 - BN - ReLU), global average pool."""

    def __init__(self, in_ch: int, dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(in_ch, dim, 3, padding=1),
            nn.BatchNorm2d(dim),
            nn.ReLU(inplace=True),
            nn.Conv2d(dim, dim, 3, padding=1),
            nn.BatchNorm2d(dim),
            nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).mean((-1, -2))


class WorldModel(nn.Module):
    """The recurrent latent world model over all K candidates in parallel, and its reward heads.

    Args:
        dim, heads, ffn, layers: transformer sizes. bev_hw: BEV token grid. iterations: N. state_steps: t_i.
        ego_tokens: inject s_i (False = "w/o ET": WoTE's 1 + h*w sequence). splat_actions: WoTE's action splat.
        reward_uses_states: include the enriched state tokens in the reward feature.
    """

    def __init__(
        self,
        dim: int,
        heads: int,
        ffn: int,
        layers: int,
        bev_hw: tuple[int, int],
        iterations: int,
        state_steps: list[int],
        ego_tokens: bool,
        splat_actions: bool,
        reward_uses_states: bool,
        dropout: float,
    ) -> None:
        super().__init__()
        self.bev_hw, self.iterations, self.state_steps = bev_hw, iterations, state_steps
        self.ego_tokens, self.splat_actions = ego_tokens, splat_actions
        self.reward_uses_states = reward_uses_states and ego_tokens
        hw = bev_hw[0] * bev_hw[1]
        self.extra = 2 if ego_tokens else 1
        self.scene_pos = nn.Embedding(hw + self.extra, dim)  # P_scene
        self.transformer = encoder(dim, heads, ffn, layers, dropout)
        self.state_mlp = (
            nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))
            if ego_tokens
            else None
        )
        self.reward_conv = RewardConv((iterations + 1) * dim, dim)
        n_tok = (iterations + 1) + (iterations if self.reward_uses_states else 0) + 1
        self.reward_mlp = nn.Sequential(nn.Linear(n_tok * dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))
        self.imitation = mlp(dim, dim // 2, 1, layers=1, norm=False)
        self.sim = nn.ModuleList(mlp(dim, dim // 2, 1, layers=1, norm=False) for _ in range(5))

    def forward(
        self,
        bev: torch.Tensor,
        actions: torch.Tensor,
        plan_tokens: torch.Tensor | None,
        trajectories: torch.Tensor,
        weights: tuple[float, ...],
    ) -> RewardOutput:
        """bev (B, h*w, D) B_0; actions (B, K, D) a_0; plan_tokens (B, K, T, D) Q_plan (or None); trajectories
        (B, K, T, 3) for the splat positions (detached here)."""
        b, k, d = actions.shape
        hw = bev.shape[1]
        traj_xy = trajectories[..., :2].detach()
        cur_b = bev[:, None].expand(b, k, hw, d)
        if self.splat_actions:
            cur_b = splat(cur_b, actions, torch.zeros_like(traj_xy[:, :, 0]), self.bev_hw)
        a = actions
        bevs, acts, states = [cur_b], [a], []
        for i in range(self.iterations):
            parts = [a[:, :, None]]
            if self.ego_tokens:
                s = self.state_mlp(plan_tokens[:, :, self.state_steps[i]])  # (B, K, D) s_i = MLP_state(Q_plan[k, t_i])
                parts.append(s[:, :, None])
            seq = torch.cat(parts + [cur_b], 2).reshape(b * k, hw + self.extra, d) + self.scene_pos.weight[None]
            out = self.transformer(seq).view(b, k, hw + self.extra, d)
            a = out[:, :, 0]
            if self.ego_tokens:
                states.append(out[:, :, 1])
            cur_b = out[:, :, self.extra :]
            if self.splat_actions:
                cur_b = splat(cur_b, a, traj_xy[:, :, self.state_steps[i]], self.bev_hw)
            bevs.append(cur_b)
            acts.append(a)
        h, w = self.bev_hw
        stacked = torch.cat(bevs, -1).reshape(b * k, h, w, -1).permute(0, 3, 1, 2)  # (B*K, (N+1) D, h, w)
        conv = self.reward_conv(stacked).view(b, k, d)
        feats = acts + (states if self.reward_uses_states else []) + [conv]
        r = self.reward_mlp(torch.cat(feats, -1))  # (B, K, D)
        im = self.imitation(r)[..., 0]
        sim = torch.cat([head(r) for head in self.sim], -1)
        return RewardOutput(im, sim, final_score(im, sim, weights), final_bev=cur_b, bev_states=bevs)


class MLPRewardPredictor(nn.Module):
    """The "w/o WM" ablation: an MLP D -> H -> H -> 6 on the action token (output 0 imitation, 1-5 sim logits)."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(dim, hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, 6),
        )

    def forward(self, actions: torch.Tensor, weights: tuple[float, ...]) -> RewardOutput:
        out = self.net(actions)
        return RewardOutput(out[..., 0], out[..., 1:], final_score(out[..., 0], out[..., 1:], weights))
