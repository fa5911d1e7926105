"""Lightning training of the TransFuser / LTF baselines with navsim's loss (``transfuser_loss.py``@v1.1).

L = 10 L1(trajectory) + 10 BCE(agent labels) + 1 L1(matched agent boxes) + 10 CE(BEV semantic map), weights from
``loss.tf_*``; Hungarian matching as navsim's ``_agent_loss``. With ``data.metric_cache`` set, validation also logs
``val/pdms_selected``: the exact PDMS of the planned trajectory on the held-out logs (as ProDrive's selection).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from prodrive.agents.features import TRANSFUSER_STATUS_ACCEL
from prodrive.models.transfuser_model import TransfuserModel, privileged_raster, transfuser_config
from prodrive.training import losses as Ls
from prodrive.training.config import ExperimentConfig, from_dict
from prodrive.training.lightning_base import TermLoggingModule
from prodrive.training.pdm_targets import online_targets


class TransfuserModule(TermLoggingModule):
    def __init__(self, config: dict) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.cfg: ExperimentConfig = from_dict(config)
        self.privileged = self.cfg.model.transfuser_input == "privileged"
        self.model = TransfuserModel(
            transfuser_config(
                self.cfg.model.preset,
                latent=self.cfg.model.agent == "ltf",
                privileged=self.privileged,
                bev_stride=self.cfg.model.transfuser_bev_stride,
                status_inputs=self.cfg.model.status_inputs,
            )
        )

    def forward(self, features: dict) -> dict:
        return self.model(features)

    def _step(self, batch, stage: str) -> torch.Tensor:
        feats, targets, tokens = batch
        if self.privileged:  # perfect perception: the ground-truth BEV of the current frame in place of the LiDAR
            feats = {**feats, "lidar": privileged_raster(targets["bev"], self.model.cfg.backbone.lidar_pixels)}
        if stage == "train" and self.cfg.train.accel_dropout > 0.0:  # the road, not the lateral acceleration
            drop = torch.rand(len(tokens), device=feats["env_status"].device) < self.cfg.train.accel_dropout
            status = feats["env_status"].clone()  # (B, 8) command, velocity, acceleration; ego frame
            status[drop, TRANSFUSER_STATUS_ACCEL] = 0.0
            feats = {**feats, "env_status": status}
        out = self(feats)
        lw = self.cfg.loss
        terms = {"traj": F.l1_loss(out["trajectory"], targets["trajectory"])}
        terms["agent_class"], terms["agent_box"] = Ls.detection_loss(
            out["agent_states"], out["agent_logits"], targets["agent_states"], targets["agent_labels"]
        )
        terms["bev"] = Ls.bev_ce_loss(out["bev"], targets["bev"])
        total = (
            lw.tf_trajectory * terms["traj"]
            + lw.tf_agent_class * terms["agent_class"]
            + lw.tf_agent_box * terms["agent_box"]
            + lw.tf_bev * terms["bev"]
        )
        metrics = {}
        if stage == "val" and self.cfg.data.metric_cache:  # the PDMS of the planned trajectory, as ProDrive logs it
            scored = online_targets(out["trajectory"][:, None].detach(), [self.store.get(t) for t in tokens])
            metrics["pdms_selected"] = scored["pdms"][:, 0].mean()
        self.log_terms(stage, total, terms, metrics, batch_size=len(tokens))
        return total

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.cfg.train.lr)
