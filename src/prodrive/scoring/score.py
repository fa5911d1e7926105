"""Scoring entry points: proposals (B, K, 8, 3) against B scenes, with navsim's pairwise EP normalisation."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import torch

from prodrive.datatypes.enums import PoseIndex  # noqa: F401  (documents the pose column order)
from prodrive.scoring.comfort import COMFORT_TERMS, comfort_terms
from prodrive.scoring.config import INTERVAL, PACIFICA, PDMScorerConfig, VehicleParameters
from prodrive.scoring.geometry import ego_coords, heading_cos_sin_of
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


@dataclass
class ProposalMetrics:
    """Every metric of N simulated proposals in each of B scenes (navsim ``PDMScorer``'s per-proposal arrays).

    All (B, N) unless stated: NC, DAC, DDC, TTC, comfort (float), raw centre progress [m], first at-fault collision
    step / object and first TTC step / object (-1 if none), ego areas (B, N, 41, 3) bool, comfort terms name -> (B, N).
    """

    no_at_fault_collisions: torch.Tensor
    drivable_area_compliance: torch.Tensor
    driving_direction_compliance: torch.Tensor
    time_to_collision_within_bound: torch.Tensor
    comfort: torch.Tensor
    progress_raw: torch.Tensor
    collision_time_idx: torch.Tensor
    collision_agent_idx: torch.Tensor
    ttc_time_idx: torch.Tensor
    ttc_agent_idx: torch.Tensor
    ego_areas: torch.Tensor
    comfort_terms: dict[str, torch.Tensor]

    @property
    def multiplicative(self) -> torch.Tensor:
        """NC x DAC, the factor that gates progress and the score."""
        return self.no_at_fault_collisions * self.drivable_area_compliance

    def take(self, index) -> "ProposalMetrics":
        """The metrics of proposals ``index`` (an index of the second dim: slice, int or tensor)."""
        pick = lambda t: t[:, index]  # noqa: E731
        kw = {f.name: pick(getattr(self, f.name)) for f in fields(self) if f.name != "comfort_terms"}
        return ProposalMetrics(**kw, comfort_terms={n: pick(v) for n, v in self.comfort_terms.items()})


def proposal_metrics(
    states: torch.Tensor, batch: SceneBatch, config: PDMScorerConfig, vehicle: VehicleParameters
) -> ProposalMetrics:
    """All metrics of (B, N, 41, 11) simulated states in B scenes."""
    cos_sin = heading_cos_sin_of(states)  # (B, N, 41) each
    coords = ego_coords(states, vehicle, cos_sin)  # (B, N, 41, 5, 2) global
    areas, in_inter = ego_areas(coords, states, batch)
    nc, c_t, c_a = no_at_fault_collisions(coords, states, areas, batch)
    ttc, t_t, t_a = time_to_collision(coords, states, areas, in_inter, batch, config, INTERVAL, cos_sin)
    terms = comfort_terms(states)
    comfort = torch.stack([terms[k] for k in COMFORT_TERMS], -1).all(-1)
    return ProposalMetrics(
        no_at_fault_collisions=nc,
        drivable_area_compliance=drivable_area_compliance(areas),
        driving_direction_compliance=driving_direction_compliance(coords, areas, config, INTERVAL),
        time_to_collision_within_bound=ttc,
        comfort=comfort.to(states.dtype),
        progress_raw=ego_progress_raw(coords, batch.centerline),
        collision_time_idx=c_t,
        collision_agent_idx=c_a,
        ttc_time_idx=t_t,
        ttc_agent_idx=t_a,
        ego_areas=areas,
        comfort_terms=terms,
    )


def normalised_progress(m: ProposalMetrics, best: torch.Tensor, config: PDMScorerConfig) -> torch.Tensor:
    """navsim's EP: gated raw progress over ``best`` (the largest gated progress it is normalised against,
    broadcastable), or 1 for every proposal with NC x DAC > 0 when ``best`` is within the 5 m rule."""
    multi = m.multiplicative
    raw = m.progress_raw * multi
    safe = torch.where(best > 0, best, torch.ones_like(best))
    return torch.where(best > config.progress_distance_threshold, raw / safe, (multi != 0).to(raw.dtype))


def weighted_score(m: ProposalMetrics, ep: torch.Tensor, config: PDMScorerConfig) -> torch.Tensor:
    """navsim's aggregation: NC x DAC x (5 EP + 5 TTC + 2 C + 0 DDC) / 12 (the weights of ``config``)."""
    w = (config.progress_weight, config.ttc_weight, config.comfortable_weight, config.driving_direction_weight)
    weighted = (
        w[0] * ep + w[1] * m.time_to_collision_within_bound + w[2] * m.comfort + w[3] * m.driving_direction_compliance
    ) / sum(w)
    return m.multiplicative * weighted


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
    metrics = proposal_metrics(states, batch, config, vehicle)
    ref, m = metrics.take(slice(0, 1)), metrics.take(slice(1, None))
    gated = metrics.progress_raw * metrics.multiplicative
    # navsim normalises each proposal against PDM-Closed only (pdm_score scores the pair)
    ep = normalised_progress(m, torch.maximum(gated[:, :1], gated[:, 1:]), config)
    return PDMSubscores(
        no_at_fault_collisions=m.no_at_fault_collisions,
        drivable_area_compliance=m.drivable_area_compliance,
        driving_direction_compliance=m.driving_direction_compliance,
        time_to_collision_within_bound=m.time_to_collision_within_bound,
        ego_progress=ep,
        comfort=m.comfort,
        score=weighted_score(m, ep, config),
        progress_raw=m.progress_raw,
        multiplicative=m.multiplicative,
        collision_time_idx=m.collision_time_idx,
        collision_agent_idx=m.collision_agent_idx,
        ttc_time_idx=m.ttc_time_idx,
        ttc_agent_idx=m.ttc_agent_idx,
        ego_areas=m.ego_areas,
        comfort_terms=m.comfort_terms,
        pdm_closed={
            "no_at_fault_collisions": ref.no_at_fault_collisions[:, 0],
            "drivable_area_compliance": ref.drivable_area_compliance[:, 0],
            "progress_raw": ref.progress_raw[:, 0],
            "time_to_collision_within_bound": ref.time_to_collision_within_bound[:, 0],
            "comfort": ref.comfort[:, 0],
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
