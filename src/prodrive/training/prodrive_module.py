"""Lightning training of ProDrive and its ablations (docs/model.md): every loss term logged on its own.

Targets per step: the GT trajectory, boxes and BEV maps from the feature cache; per-proposal PDM targets from our
scorer on the detached final proposals (online, iPad-style) or, for the world model's sim heads, the nearest-anchor
table (``loss.sim_target=anchor``, WoTE-style); the future-BEV target gets the sampled proposal's ego box drawn here.
Adam with two parameter groups (Ego ``train.lr``, Env ``train.lr_env``).
"""

from __future__ import annotations

import torch

from prodrive.maps.raster import BEV_CLASSES
from prodrive.models.prodrive import ProDrive, ProDriveOutput
from prodrive.training import losses as Ls
from prodrive.training.config import ExperimentConfig, from_dict
from prodrive.training.diagnostics import class_counts, class_iou, iou_from_counts, reranking
from prodrive.training.lightning_base import TermLoggingModule
from prodrive.training.pdm_targets import AnchorTargets, online_targets

EGO_CLASS = 7  # the ego box class of the Env Module's 8-class maps


class ProDriveModule(TermLoggingModule):
    def __init__(self, config: dict) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.cfg: ExperimentConfig = from_dict(config)
        self.model = ProDrive(self.cfg.model.prodrive)
        self._anchor: AnchorTargets | None = None
        self._future_counts: torch.Tensor | None = None  # (N, 8, 2) validation [intersection, union] per iteration

    # --- targets -------------------------------------------------------------------------------------------------
    @property
    def anchor_targets(self) -> AnchorTargets:
        if self._anchor is None:
            if not (self.cfg.data.anchors and self.cfg.data.anchor_table):
                raise ValueError("loss.sim_target=anchor needs data.anchors and data.anchor_table")
            self._anchor = AnchorTargets(self.cfg.data.anchors, self.cfg.data.anchor_table)
        return self._anchor

    def forward(self, features: dict) -> ProDriveOutput:
        return self.model(features)

    # --- losses --------------------------------------------------------------------------------------------------
    def term_weights(self) -> dict[str, float]:
        """The weight of every loss term in the total (paper Eq. 13 and the auxiliary heads; docs/model.md)."""
        lw = self.cfg.loss
        return {
            "traj": lw.traj,
            "score": lw.final,
            "key_valid": lw.valid,
            "key_state": lw.state,
            "area": lw.area,
            "ego_bev": lw.bev,
            "det_cls": lw.det_cls,
            "det_box": lw.det_box,
            "im": lw.im,
            "sim": lw.sim,
            "align": lw.align,
            "bev_cur": lw.cur,
            "bev_fut": lw.fut,
        }

    def compute_losses(
        self, out: ProDriveOutput, targets: dict, tokens: list[str], stage: str = "train"
    ) -> tuple[torch.Tensor, dict, dict]:
        cfg, lw = self.cfg.model.prodrive, self.cfg.loss
        gt = targets["trajectory"]
        traj = out.ego.trajectories
        terms: dict[str, torch.Tensor] = {}
        terms["traj"], div = Ls.trajectory_loss(out.ego.proposals, gt, lw.gamma, lw.lambda_div)
        tg = online_targets(traj, [self.store.get(t) for t in tokens], sim_steps=cfg.sim_steps)
        terms["score"] = Ls.score_loss(out.ego.score_logits, tg["pdms"], tg["subscores"], lw.sub)
        terms["key_valid"], terms["key_state"] = Ls.key_agent_loss(
            out.ego.key_agents, tg["key_corners"], tg["key_valid"]
        )
        terms["area"] = Ls.area_loss(out.ego.ego_area, tg["area"])
        if out.ego.bev is not None:
            terms["ego_bev"] = Ls.bev_ce_loss(out.ego.bev, targets["bev"])
        if out.ego.det_states is not None:
            terms["det_cls"], terms["det_box"] = Ls.detection_loss(
                out.ego.det_states, out.ego.det_logits, targets["agent_states"], targets["agent_labels"]
            )
        r = out.reward
        terms["im"] = Ls.imitation_loss(r.imitation_logits, traj, gt)
        sim_t = tg["subscores"] if lw.sim_target == "online" else self.anchor_targets(traj, tokens)
        terms["sim"] = Ls.sim_loss(r.sim_logits, sim_t)
        terms["align"] = Ls.align_loss(
            out.ego.score_logits[..., -1], Ls.normalised_reward(r.score, r.sim_logits, lw.align_norm)
        )
        if not cfg.proactive_gradient:  # "w/o PG" blocks the whole reward loss (L_align is part of it) from the planner
            terms["align"] = terms["align"].detach()
        if out.bev_current is not None:
            px = 32.0 / cfg.bev_map_hw[0]
            zero = torch.zeros(gt.shape[0], 3, device=gt.device)
            cur_t = Ls.draw_ego_boxes(targets["bev"], zero, EGO_CLASS, px)
            terms["bev_cur"] = Ls.focal_loss(out.bev_current, cur_t, lw.focal_alpha, lw.focal_gamma)
            bi = torch.arange(gt.shape[0], device=gt.device)
            pose = traj[bi, out.future_index, -1].detach()
            fut_t = Ls.draw_ego_boxes(targets["bev_future"], pose, EGO_CLASS, px)
            terms["bev_fut"] = Ls.focal_loss(out.bev_future, fut_t, lw.focal_alpha, lw.focal_gamma)
        weights = self.term_weights()
        total = sum(weights[k] * v for k, v in terms.items())
        bi = torch.arange(traj.shape[0], device=traj.device)
        rr = reranking(r.score.detach(), out.ego.score_logits[..., -1].detach(), tg["pdms"])
        corr = rr["wm_rank_corr"]
        metrics = {
            "diversity": div.detach(),
            "pdms_selected": tg["pdms"][bi, out.selected].mean(),
            "pdms_ego_scorer": rr["pdms_ego_scorer_choice"].mean(),
            "pdms_best_proposal": rr["pdms_best_of_k"].mean(),
            "pdms_mean_proposal": rr["pdms_random_proposal"].mean(),
            # how much the world model's reranking gains over the ego scorer, and how well R ranks the K proposals
            "rerank_gain": (rr["pdms_world_model_choice"] - rr["pdms_ego_scorer_choice"]).float().mean(),
            # float32 scalars on every rank (DDP reduces them together); NaN when no sample has a defined value
            # (a batch where every sample's K proposals score alike has no defined correlation: it counts as 0)
            "wm_rank_corr": torch.nan_to_num(torch.nanmean(corr.float()), nan=0.0),
            "l2_selected": (traj[bi, out.selected, :, :2] - gt[..., :2]).norm(dim=-1).mean().detach(),
        }
        if out.bev_future is not None and out.bev_current is not None:
            iou = class_iou(out.bev_future.detach(), fut_t, out.bev_future.shape[1])
            metrics["bev_future_miou"] = torch.nan_to_num(torch.nanmean(iou[1:].float()), nan=0.0)
            if stage == "val" and "bev_future_steps" in targets:
                self._accumulate_future_iou(out, targets["bev_future_steps"], traj, px)
        return total, terms, metrics

    def _accumulate_future_iou(self, out: ProDriveOutput, steps: torch.Tensor, traj: torch.Tensor, px: float) -> None:
        """Add the [intersection, union] counts of every world-model iteration's decoded BEV against the scene at that
        iteration's horizon (``steps`` (B, N, H, W)), the ego box drawn at the candidate's pose of that waypoint."""
        bi = torch.arange(traj.shape[0], device=traj.device)
        counts = []
        with torch.no_grad():
            for i, logits in enumerate(self.model.decode_iterations(out, out.future_index)):
                pose = traj[bi, out.future_index, self.cfg.model.prodrive.state_steps[i]].detach()
                target = Ls.draw_ego_boxes(steps[:, i], pose, EGO_CLASS, px)
                counts.append(class_counts(logits, target, logits.shape[1]))
        acc = torch.stack(counts)  # (N, 8, 2)
        self._future_counts = acc if self._future_counts is None else self._future_counts + acc

    def on_validation_epoch_start(self) -> None:
        self._future_counts = None

    def on_validation_epoch_end(self) -> None:
        """``val/bev_future_iou_it<i>_<class>`` and ``val/bev_future_miou_it<i>`` over the whole validation split."""
        super().on_validation_epoch_end()
        if self._future_counts is None:
            return
        counts = self.trainer.strategy.reduce(self._future_counts, reduce_op="sum")
        names = (*BEV_CLASSES, "ego")
        for i, per_class in enumerate(counts):
            iou = iou_from_counts(per_class)
            for c in range(1, len(names)):
                if not torch.isnan(iou[c]):
                    self.log(f"val/bev_future_iou_it{i + 1}_{names[c]}", iou[c].float(), sync_dist=False)
            self.log(f"val/bev_future_miou_it{i + 1}", torch.nanmean(iou[1:]).float(), sync_dist=False)
        self._future_counts = None

    def _step(self, batch, stage: str) -> torch.Tensor:
        feats, targets, tokens = batch
        out = self.model(feats, self.cfg.loss.future_proposal, targets["trajectory"])
        total, terms, metrics = self.compute_losses(out, targets, list(tokens), stage)
        self.log_terms(stage, total, terms, metrics, len(tokens))
        return total

    def configure_optimizers(self):
        """Adam with the Ego and Environment Modules' rates; warm-up and decay are ``training.lr_schedule``'s."""
        return torch.optim.Adam(
            [
                {"params": list(self.model.ego.parameters()), "lr": self.cfg.train.lr, "name": "ego"},
                {"params": self.model.env_parameters(), "lr": self.cfg.train.lr_env, "name": "env"},
            ]
        )
