"""Per-class IoU of a learned agent's BEV semantic head on a split: is the planner's input perceived?

The prediction is the argmax of the head's 7-class logits (TransFuser / LTF: the BEV semantic head; ProDrive: the
Environment Module's current-map decoder M_0), the target the 7-class BEV raster of the current frame that training
uses (map + annotated boxes, ``maps.raster.bev_semantic_map``). IoU per class is accumulated over all scenes
(intersection and union summed, as segmentation benchmarks do), so rare classes are not averaged over empty scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from prodrive.agents.base import AbstractAgent
from prodrive.data.loader import SceneLoader
from prodrive.maps.raster import BEV_CLASSES, bev_raster_config, bev_semantic_map


@dataclass(frozen=True)
class BEVIoU:
    """IoU per class (``BEV_CLASSES`` order), the mean over classes 1..6 that occur, and the scene count."""

    per_class: dict[str, float]
    mean_iou: float
    scenes: int

    def to_dict(self) -> dict:
        return {"per_class": self.per_class, "mean_iou": self.mean_iou, "scenes": self.scenes}


def _bev_logits(agent: AbstractAgent, agent_input, scene) -> torch.Tensor:
    """(7, H, W) logits of the agent's BEV head."""
    name = agent.name()
    if name in ("transfuser", "ltf"):
        return agent.outputs(agent_input, scene)["bev"][0]
    if name == "prodrive":
        out = agent.plan(agent_input)
        if out.bev_current is None:
            raise ValueError("this ProDrive has no current-map decoder (model.world_model=false?)")
        return out.bev_current[0]
    raise ValueError(f"agent {name!r} has no BEV head")


def evaluate_bev_iou(agent: AbstractAgent, loader: SceneLoader, max_scenes: int = 0, progress: bool = True) -> BEVIoU:
    """IoU of ``agent``'s BEV head over the scenes of ``loader`` (which must load maps and the agent's sensors)."""
    agent.initialize()
    tokens = loader.tokens[:max_scenes] if max_scenes else loader.tokens
    inter = np.zeros(len(BEV_CLASSES))
    union = np.zeros(len(BEV_CLASSES))
    for tok in tqdm(tokens, desc=f"BEV IoU {agent.name()}", unit="scene", disable=not progress):
        scene = loader.get_scene_from_token(tok)
        logits = _bev_logits(agent, loader.get_agent_input_from_token(tok), scene)
        pred = logits.argmax(0).numpy()
        fr = scene.current_frame
        target = bev_semantic_map(
            scene.map_api,
            fr.ego_status.ego_pose,
            fr.annotations.boxes,
            fr.annotations.names,
            bev_raster_config(pred.shape),
        )
        for c in range(len(BEV_CLASSES)):
            p, t = pred == c, target == c
            inter[c] += np.logical_and(p, t).sum()
            union[c] += np.logical_or(p, t).sum()
    iou = np.where(union > 0, inter / np.maximum(union, 1), np.nan)
    present = [c for c in range(1, len(BEV_CLASSES)) if union[c] > 0]
    return BEVIoU(
        {BEV_CLASSES[c]: float(iou[c]) for c in range(len(BEV_CLASSES))},
        float(np.mean(iou[present])) if present else float("nan"),
        len(tokens),
    )
