"""ProDrive as an agent for ``prodrive eval`` (navsim AbstractAgent semantics): checkpoint -> trajectory."""

from __future__ import annotations

from pathlib import Path

import torch

from prodrive.agents.base import AbstractAgent
from prodrive.agents.checkpoint import read_checkpoint
from prodrive.agents.features import TransfuserFeatureConfig, env_inputs, inputs_to_tensors, model_inputs
from prodrive.datatypes.scene import AgentInput, Scene
from prodrive.datatypes.sensors import SensorConfig
from prodrive.datatypes.trajectory import Trajectory, TrajectorySampling
from prodrive.maps.raster import bev_raster_config, bev_semantic_map
from prodrive.models.prodrive import ProDrive
from prodrive.models.prodrive_config import config_from_dict
from prodrive.models.transfuser_model import privileged_raster


def load_prodrive_checkpoint(path: str | Path) -> tuple[ProDrive, dict]:
    """Model and resolved experiment config (as a dict) from a Lightning checkpoint, loaded with ``weights_only``."""
    ck = read_checkpoint(path, "prodrive")
    config = ck["hyper_parameters"]["config"]
    model = ProDrive(config_from_dict(config["model"]["prodrive"]))
    sd = {k[len("model.") :]: v for k, v in ck["state_dict"].items() if k.startswith("model.")}
    model.load_state_dict(sd)
    return model.eval(), config


def prodrive_features(agent_input: AgentInput, cfg) -> dict[str, torch.Tensor]:
    """The model's input tensors (batch of 1) from an AgentInput, with the same builders as the training cache."""
    tf = TransfuserFeatureConfig(
        camera_width=cfg.env_image_hw[1], camera_height=cfg.env_image_hw[0], lidar_pixels=cfg.lidar_pixels
    )
    f = inputs_to_tensors(model_inputs(agent_input, tuple(cfg.ego_cameras), tuple(cfg.ego_image_hw), tf))
    return {k: v[None] for k, v in f.items()}


class ProDriveAgent(AbstractAgent):
    """Drives the proposal with the highest world-model score R^k (or the ego scorer's, per the config)."""

    def __init__(self, checkpoint: str | None = None) -> None:
        if checkpoint is None:
            raise ValueError("the prodrive agent needs --checkpoint")
        self.checkpoint = checkpoint
        self.model: ProDrive | None = None

    def name(self) -> str:
        return "prodrive"

    def initialize(self) -> None:
        self.model, _ = load_prodrive_checkpoint(self.checkpoint)

    def get_sensor_config(self) -> SensorConfig:
        return SensorConfig.build_all_sensors([3])

    @torch.no_grad()
    def plan(self, agent_input: AgentInput):
        """The full :class:`~prodrive.models.prodrive.ProDriveOutput` (all proposals and scores) for one input."""
        if self.model is None:
            self.initialize()
        return self.model(prodrive_features(agent_input, self.model.cfg))

    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory:
        out = self.plan(agent_input)
        self._last = {
            "proposals": out.ego.trajectories[0].double().numpy(),
            "reward": out.reward.score[0].double().numpy(),
            "ego_score": out.ego.score_logits[0, :, -1].double().numpy(),
        }
        return Trajectory(out.trajectory[0].double().numpy(), TrajectorySampling(num_poses=8, interval_length=0.5))

    def proposal_outputs(self) -> dict | None:
        return getattr(self, "_last", None)


class TransfuserAgent(AbstractAgent):
    """navsim's TransFuser (``latent=False``) or LTF from a ``prodrive train model=transfuser|ltf`` checkpoint."""

    def __init__(self, checkpoint: str | None = None, latent: bool = False) -> None:
        if checkpoint is None:
            raise ValueError("the transfuser / ltf agents need --checkpoint")
        self.checkpoint, self.latent = checkpoint, latent
        self.model = None

    def name(self) -> str:
        return "ltf" if self.latent else "transfuser"

    def initialize(self) -> None:
        from prodrive.models.transfuser_model import TransfuserModel, transfuser_config

        ck = read_checkpoint(self.checkpoint, self.name())
        config = ck["hyper_parameters"]["config"]
        self.privileged = config["model"].get("transfuser_input", "lidar") == "privileged"
        # the privileged model reads the ground-truth BEV of the scene's current frame (map + annotations)
        self.requires_scene = self.requires_map = self.privileged
        self.model = TransfuserModel(
            transfuser_config(
                config["model"]["preset"],
                latent=self.latent,
                privileged=self.privileged,
                bev_stride=config["model"].get("transfuser_bev_stride", 32),
                status_inputs=config["model"].get("status_inputs", "full"),
            )
        )
        self.model.load_state_dict(
            {k[len("model.") :]: v for k, v in ck["state_dict"].items() if k.startswith("model.")}
        )
        self.model.eval()
        self.preset = config["model"]["preset"]

    def get_sensor_config(self) -> SensorConfig:
        return SensorConfig.build_all_sensors([3])

    @torch.no_grad()
    def outputs(self, agent_input: AgentInput, scene: Scene | None = None) -> dict[str, torch.Tensor]:
        """Every model output for one input (batch of 1): trajectory, agent boxes and logits, BEV logits."""
        if self.model is None:
            self.initialize()
        bb = self.model.cfg.backbone
        tf = TransfuserFeatureConfig(
            camera_width=bb.image_hw[1], camera_height=bb.image_hw[0], lidar_pixels=bb.lidar_pixels
        )
        t = inputs_to_tensors(env_inputs(agent_input, tf))  # as in the training cache
        if self.latent:
            del t["lidar"]
        if self.privileged:
            if scene is None or scene.map_api is None:
                raise ValueError("the privileged TransFuser needs the scene with its map")
            fr = scene.current_frame
            bev = bev_semantic_map(
                scene.map_api,
                fr.ego_status.ego_pose,
                fr.annotations.boxes,
                fr.annotations.names,
                bev_raster_config(self.model.cfg.bev_map_hw),
            )
            t["lidar"] = privileged_raster(torch.from_numpy(bev).long()[None], bb.lidar_pixels)[0]
        return self.model({k: v[None] for k, v in t.items()})

    def compute_trajectory(
        self, agent_input: AgentInput, scene: Scene | None = None, metric_cache: dict | None = None
    ) -> Trajectory:
        traj = self.outputs(agent_input, scene)["trajectory"][0]
        return Trajectory(traj.double().numpy(), TrajectorySampling(num_poses=8, interval_length=0.5))
