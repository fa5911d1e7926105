"""Scoring entry points: proposals (B, K, 8, 3) against B scenes, with navsim's pairwise EP normalisation."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from prodrive.datatypes.enums import PoseIndex  # noqa: F401  (documents the pose column order)
from prodrive.scoring.comfort import COMFORT_TERMS, comfort_terms
from prodrive.scoring.config import INTERVAL, PACIFICA, PDMScorerConfig, VehicleParameters
from prodrive.scoring.geometry import ego_coords
from prodrive.scoring.interpolate import reference_poses
from prodrive.scoring.metrics import (
    drivable_area_compliance,
    driving_direction_compliance,
    ego_areas,
    ego_progress_raw,
    no_at_fault_collisions,
    time_to_collision,
)
from prodrive.scoring.scene import SceneBatch, ScoringScene
from prodrive.scoring.simulate import simulate

RESULT_FIELDS = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "time_to_collision_within_bound",
    "ego_progress",
    "comfort",
    "score",
)


@dataclass
class PDMSubscores:
    """Scores of B scenes x K proposals (all (B, K) unless stated).

    Attributes:
        no_at_fault_collisions, drivable_area_compliance, driving_direction_compliance,
        time_to_collision_within_bound, ego_progress, comfort, score: navsim's PDMResults fields.
        progress_raw: tracked centre progress [m]. multiplicative: NC * DAC.
        collision_time_idx / collision_agent_idx: first at-fault step (0.1 s) and object index, -1 if none.
        ttc_time_idx / ttc_agent_idx: first TTC violation step and object index, -1 if none.
        ego_areas: (B, K, 41, 3) bool multiple-lanes / non-drivable / oncoming flags per step.
        comfort_terms: term -> (B, K) bool.
        pdm_closed: per-scene (B,) metrics of the PDM-Closed reference (nc, dac, progress_raw).
        simulated_states: (B, K, 41, 11) tracked states.
    """

    no_at_fault_collisions: torch.Tensor
    drivable_area_compliance: torch.Tensor
    driving_direction_compliance: torch.Tensor
    time_to_collision_within_bound: torch.Tensor
    ego_progress: torch.Tensor
    comfort: torch.Tensor
    score: torch.Tensor
    progress_raw: torch.Tensor
    multiplicative: torch.Tensor
    collision_time_idx: torch.Tensor
    collision_agent_idx: torch.Tensor
    ttc_time_idx: torch.Tensor
    ttc_agent_idx: torch.Tensor
    ego_areas: torch.Tensor
    comfort_terms: dict[str, torch.Tensor] = field(default_factory=dict)
    pdm_closed: dict[str, torch.Tensor] = field(default_factory=dict)
    simulated_states: torch.Tensor | None = None

    def result(self, b: int, k: int) -> dict[str, float]:
        """navsim's 7 PDMResults fields of one proposal as floats."""
        return {f: float(getattr(self, f)[b, k]) for f in RESULT_FIELDS}


def batch_metrics(states: torch.Tensor, batch: SceneBatch, config: PDMScorerConfig, vehicle: VehicleParameters) -> dict:
    """All proposal-wise metrics of (B, N, 41, 11) simulated states in B scenes, each (B, N) unless stated."""
    coords = ego_coords(states, vehicle)  # (B, N, 41, 5, 2) global
    areas, in_inter = ego_areas(coords, states, batch)
    nc, c_t, c_a = no_at_fault_collisions(coords, states, areas, batch)
    ttc, t_t, t_a = time_to_collision(coords, states, areas, in_inter, batch, config, INTERVAL)
    terms = comfort_terms(states)
    comfort = torch.stack([terms[k] for k in COMFORT_TERMS], -1).all(-1)
    return {
        "nc": nc,
        "dac": drivable_area_compliance(areas),
        "ddc": driving_direction_compliance(coords, areas, config, INTERVAL),
        "ttc": ttc,
        "comfort": comfort.to(states.dtype),
        "progress": ego_progress_raw(coords, batch.centerline),
        "areas": areas,
        "c_t": c_t,
        "c_a": c_a,
        "t_t": t_t,
        "t_a": t_a,
        "terms": terms,
    }


def score_proposals(
    proposals: torch.Tensor,
    batch: SceneBatch,
    config: PDMScorerConfig = PDMScorerConfig(),
    vehicle: VehicleParameters = PACIFICA,
    keep_states: bool = False,
) -> PDMSubscores:
    """Score K proposals per scene exactly as K separate navsim ``pdm_score`` calls would.

    Args:
        proposals: (B, K, 8, 3) x, y [m], heading [rad]; ego rear-axle frame; t = 0.5 ... 4.0 s.
        batch: the B scenes (metric caches) on the proposals' device.
        config: scorer configuration (``config.mode`` picks navsim parity or the stable variant).

    Returns:
        :class:`PDMSubscores` on the proposals' device.
    """
    if proposals.ndim != 4 or proposals.shape[-1] != 3 or proposals.shape[0] != batch.size:
        raise ValueError(f"proposals must have shape (B={batch.size}, K, T, 3), got {tuple(proposals.shape)}")
    if not torch.isfinite(proposals).all():
        raise ValueError("proposals contain NaN or inf")
    proposals = proposals.to(dtype=batch.ego_state.dtype, device=batch.device)
    # index 0 of every scene = the PDM-Closed reference, then one batched closed-loop simulation and metric pass
    refs = torch.cat(
        [batch.pdm_closed_reference[:, None], reference_poses(proposals, batch.ego_state, batch.time_us)], dim=1
    )  # (B, K + 1, 41, 3)
    states = simulate(
        refs, batch.ego_state[:, None, :], config.mode, vehicle, config.lstsq_solver
    )  # (B, K + 1, 41, 11)
    m = batch_metrics(states, batch, config, vehicle)
    multi = m["nc"] * m["dac"]
    raw = m["progress"] * multi
    pair_max = torch.maximum(raw[:, :1], raw[:, 1:])  # navsim normalises each proposal against PDM-Closed only
    ep = torch.where(
        pair_max > config.progress_distance_threshold,
        raw[:, 1:] / torch.where(pair_max > 0, pair_max, torch.ones_like(pair_max)),
        (multi[:, 1:] != 0).to(raw.dtype),
    )
    weights = (config.progress_weight, config.ttc_weight, config.comfortable_weight, config.driving_direction_weight)
    weighted = (
        weights[0] * ep + weights[1] * m["ttc"][:, 1:] + weights[2] * m["comfort"][:, 1:] + weights[3] * m["ddc"][:, 1:]
    ) / sum(weights)
    return PDMSubscores(
        no_at_fault_collisions=m["nc"][:, 1:],
        drivable_area_compliance=m["dac"][:, 1:],
        driving_direction_compliance=m["ddc"][:, 1:],
        time_to_collision_within_bound=m["ttc"][:, 1:],
        ego_progress=ep,
        comfort=m["comfort"][:, 1:],
        score=multi[:, 1:] * weighted,
        progress_raw=m["progress"][:, 1:],
        multiplicative=multi[:, 1:],
        collision_time_idx=m["c_t"][:, 1:],
        collision_agent_idx=m["c_a"][:, 1:],
        ttc_time_idx=m["t_t"][:, 1:],
        ttc_agent_idx=m["t_a"][:, 1:],
        ego_areas=m["areas"][:, 1:],
        comfort_terms={n: m["terms"][n][:, 1:] for n in COMFORT_TERMS},
        pdm_closed={
            "no_at_fault_collisions": m["nc"][:, 0],
            "drivable_area_compliance": m["dac"][:, 0],
            "progress_raw": m["progress"][:, 0],
            "time_to_collision_within_bound": m["ttc"][:, 0],
            "comfort": m["comfort"][:, 0],
            "states": states[:, 0] if keep_states else None,
        },
        simulated_states=states[:, 1:] if keep_states else None,
    )


def pdm_score(
    poses: torch.Tensor, scene: ScoringScene, config: PDMScorerConfig = PDMScorerConfig()
) -> dict[str, float]:
    """One (8, 3) ego-frame trajectory against one scene: navsim's PDMResults as a dict of floats."""
    res = score_proposals(torch.as_tensor(poses)[None, None], SceneBatch.collate([scene]), config)
    return res.result(0, 0)
