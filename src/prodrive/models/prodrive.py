"""ProDrive: the Ego Module coupled with the Environment Module (paper Sec. 3; docs/model.md).

Coupling (paper Sec. 3.4): the planner's proposals tau^k become action tokens, its tokens Q_plan[k, t_i] are injected
into
the world model (ego-token injection), and the world model's losses flow back into the planner (the proactive
gradient) unless ``proactive_gradient=False`` ("w/o PG" detaches both). ``world_model=False`` is "w/o WM" (an MLP
reward predictor on the action token), ``ego_token_injection=False`` is "w/o ET" (WoTE's 1 + h*w sequence).
The driven trajectory is the proposal with the highest R^k (or the ego scorer's choice with ``selection``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from prodrive.models.bev_decoder import BEVSemanticDecoder
from prodrive.models.ego_module import EgoModule, EgoOutput
from prodrive.models.prodrive_config import ProDriveConfig
from prodrive.models.transfuser import TransfuserBackbone, TransfuserBackboneConfig
from prodrive.models.world_model import ActionEncoder, MLPRewardPredictor, RewardOutput, WorldModel

ENV_BEV_CLASSES = 8  # TransFuser's 7 + the ego box (WoTE)


@dataclass
class ProDriveOutput:
    ego: EgoOutput
    reward: RewardOutput
    bev_current: torch.Tensor | None  # (B, 8, H, W) logits of M_0
    bev_future: torch.Tensor | None  # (B, 8, H, W) logits of M_f for the sampled candidate
    future_index: torch.Tensor | None  # (B,) the candidate whose future map was decoded
    selected: torch.Tensor  # (B,) index of the driven proposal

    @property
    def trajectory(self) -> torch.Tensor:
        """(B, T, 3) the driven proposal; ego frame."""
        traj = self.ego.trajectories
        return traj[torch.arange(traj.shape[0], device=traj.device), self.selected]


def pool_to(x: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
    """Resize a (B, C, H, W) feature to ``hw`` by average pooling (or bilinear upsampling when it is smaller)."""
    if x.shape[-2] >= hw[0] and x.shape[-1] >= hw[1]:
        return F.adaptive_avg_pool2d(x, hw)
    return F.interpolate(x, size=hw, mode="bilinear", align_corners=False)


class ProDrive(nn.Module):
    """The full model. ``forward(features)`` with the tensors of :func:`prodrive.agents.features` (see ``forward``)."""

    def __init__(self, cfg: ProDriveConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.ego = EgoModule(cfg)
        self.action = ActionEncoder(d, cfg.num_heads, cfg.wm_ffn, cfg.num_poses, cfg.dropout)
        hw = cfg.bev_hw[0] * cfg.bev_hw[1]
        if cfg.world_model:
            self.backbone = TransfuserBackbone(
                TransfuserBackboneConfig(
                    image_hw=cfg.env_image_hw,
                    lidar_pixels=cfg.lidar_pixels,
                    layers=cfg.env_backbone_layers,
                    widths=cfg.env_backbone_widths,
                    image_anchors=cfg.fusion_image_anchors,
                    lidar_anchors=cfg.fusion_lidar_anchors,
                    fusion_layers=cfg.fusion_layers,
                    fusion_heads=cfg.fusion_heads,
                    dropout=cfg.dropout,
                    image_weights=cfg.image_backbone_weights,
                )
            )
            self.bev_proj = nn.Conv2d(self.backbone.out_channels, d, 1)
            self.bev_pos = nn.Embedding(hw, d)
            self.wm = WorldModel(
                d,
                cfg.num_heads,
                cfg.wm_ffn,
                cfg.wm_layers,
                cfg.bev_hw,
                cfg.wm_iterations,
                cfg.state_steps,
                cfg.ego_token_injection,
                cfg.action_splat,
                cfg.reward_uses_state_tokens,
                cfg.dropout,
            )
            self.bev_decoder = BEVSemanticDecoder(d, cfg.bev_hw, ENV_BEV_CLASSES, cfg.bev_map_hw)  # shared: M_0 and M_f
            self.future_pos = nn.Embedding(hw, d)
        else:
            self.reward_mlp = MLPRewardPredictor(d, cfg.wo_wm_hidden)

    def env_parameters(self) -> list[nn.Parameter]:
        """The Environment Module's parameters (the second Adam group: TransFuser, action encoder, WM, rewards)."""
        ego = {id(p) for p in self.ego.parameters()}
        return [p for p in self.parameters() if id(p) not in ego]

    def decode_iterations(self, out: ProDriveOutput, index: torch.Tensor) -> list[torch.Tensor]:
        """The world model's BEV after each iteration i = 1 ... N for candidate ``index`` (B,), decoded like M_f:
        N x (B, 8, H, W) logits (the last one is ``out.bev_future`` when ``index`` is the decoded candidate)."""
        states = out.reward.bev_states
        if states is None:
            raise ValueError("decode_iterations needs the world model (model.world_model=true)")
        bi = torch.arange(index.shape[0], device=index.device)
        return [self.bev_decoder(s[bi, index] + self.future_pos.weight[None]) for s in states[1:]]

    def forward(
        self,
        features: dict[str, torch.Tensor],
        future_index: torch.Tensor | str | None = None,
        gt_trajectory: torch.Tensor | None = None,
    ) -> ProDriveOutput:
        """Args:
        features: ``ego_images`` (B, C, 3, H, W) in [0, 1]; ``lidar2img`` (B, C, 4, 4); ``ego_status`` (B, 11);
            ``env_status`` (B, 8); ``env_image`` (B, 3, h, w); ``lidar`` (B, 1, P, P) (the last two only with the WM).
        future_index: (B,) candidate whose future BEV is decoded, or a rule: "random" (WoTE), "selected",
            "nearest_gt" (needs ``gt_trajectory`` (B, T, 3)); default random in training, selected at inference.
        """
        cfg = self.cfg
        ego = self.ego(features["ego_images"], features["lidar2img"], features["ego_status"])
        traj, q_plan = ego.trajectories, ego.tokens
        if not cfg.proactive_gradient:  # "w/o PG": the Env Module's losses do not reach the planner
            traj, q_plan = traj.detach(), q_plan.detach()
        actions = self.action(traj, features["env_status"])  # (B, K, D) a_0^k
        bev_cur = bev_fut = None
        if cfg.world_model:
            fused, _ = self.backbone(features["env_image"], features["lidar"])
            bev = (
                self.bev_proj(pool_to(fused, cfg.bev_hw)).flatten(2).transpose(1, 2) + self.bev_pos.weight[None]
            )  # (B, hw, D)
            bev_cur = self.bev_decoder(bev)
            reward = self.wm(bev, actions, q_plan if cfg.ego_token_injection else None, traj, cfg.reward_weights)
        else:
            reward = self.reward_mlp(actions, cfg.reward_weights)
        if cfg.selection == "world_model":
            selected = reward.score.argmax(-1)
        else:
            selected = ego.score_logits[..., -1].argmax(-1)
        if cfg.world_model:
            b, k = reward.score.shape
            if future_index is None:
                future_index = "random" if self.training else "selected"
            if future_index == "random":
                future_index = torch.randint(k, (b,), device=selected.device)
            elif future_index == "selected":
                future_index = selected
            elif future_index == "nearest_gt":
                if gt_trajectory is None:
                    raise ValueError("future_index='nearest_gt' needs gt_trajectory")
                future_index = (ego.trajectories.detach() - gt_trajectory[:, None]).abs().sum(-1).mean(-1).argmin(-1)
            elif isinstance(future_index, str):
                raise ValueError(f"unknown future_index rule {future_index!r}")
            fb = reward.final_bev[torch.arange(b, device=selected.device), future_index] + self.future_pos.weight[None]
            bev_fut = self.bev_decoder(fb)
        return ProDriveOutput(ego, reward, bev_cur, bev_fut, future_index if cfg.world_model else None, selected)
