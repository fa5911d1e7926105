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
    SceneTensors,
    driving_direction_compliance,
    drivable_area_compliance,
    ego_areas,
    ego_progress_raw,
    no_at_fault_collisions,
    time_to_collision,
)
from prodrive.scoring.scene import SceneBatch, ScoringScene
from prodrive.scoring.simulate import simulate

RESULT_FIELDS = ("no_at_fault_collisions", "drivable_area_compliance", "driving_direction_compliance",
                 "time_to_collision_within_bound", "ego_progress", "comfort", "score")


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


def _scene_tensors(batch: SceneBatch, b: int) -> SceneTensors:
    a = max(1, len(batch.obs_tokens[b]))  # drop the batch's object padding for this scene
    return SceneTensors(
        centerline=batch.centerline[b], map_edges=batch.map_edges[b], map_edge_valid=batch.map_edge_valid[b],
        map_types=batch.map_types[b], map_on_route=batch.map_on_route[b], obs_corners=batch.obs_corners[b, :, :a],
        obs_valid=batch.obs_valid[b, :, :a], obs_stopped=batch.obs_stopped[b, :a], obs_red_light=batch.obs_red_light[b, :a],
        obs_collision_score=batch.obs_collision_score[b, :a],
        polygon_index=batch.polygon_indices[b] if batch.polygon_indices else None,
        obs_centroid=None if batch.obs_centroids is None else batch.obs_centroids[b, :, :a],
    )


def _metrics(states: torch.Tensor, scene: SceneTensors, config: PDMScorerConfig, vehicle: VehicleParameters) -> dict:
    """All proposal-independent metrics of (K, 41, 11) simulated states in one scene."""
    coords = ego_coords(states, vehicle)  # (K, 41, 5, 2) global
    areas, in_inter = ego_areas(coords, states, scene)
    nc, c_t, c_a = no_at_fault_collisions(coords, states, areas, scene)
    ttc, t_t, t_a = time_to_collision(coords, states, areas, in_inter, scene, config, INTERVAL)
    terms = comfort_terms(states)
    comfort = torch.stack([terms[k] for k in COMFORT_TERMS], -1).all(-1)
    return {
        "nc": nc, "dac": drivable_area_compliance(areas), "ddc": driving_direction_compliance(coords, areas, config, INTERVAL),
        "ttc": ttc, "comfort": comfort.to(states.dtype), "progress": ego_progress_raw(coords, scene.centerline),
        "areas": areas, "c_t": c_t, "c_a": c_a, "t_t": t_t, "t_a": t_a, "terms": terms,
    }


def score_proposals(
    proposals: torch.Tensor, batch: SceneBatch, config: PDMScorerConfig = PDMScorerConfig(),
    vehicle: VehicleParameters = PACIFICA, keep_states: bool = False,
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
    bsz, k = proposals.shape[:2]
    out: dict[str, list] = {}
    # references of every scene (index 0 of each scene = PDM-Closed), then one batched closed-loop simulation
    refs = torch.stack([
        torch.cat([batch.pdm_closed_reference[b][None],
                   reference_poses(proposals[b], batch.ego_state[b].expand(k, -1), batch.time_us[b])], dim=0)
        for b in range(bsz)
    ])  # (B, K + 1, 41, 3)
    all_states = simulate(refs, batch.ego_state[:, None, :], config.mode, vehicle, config.lstsq_solver)  # (B, K + 1, 41, 11)
    for b in range(bsz):
        states = all_states[b]
        m = _metrics(states, _scene_tensors(batch, b), config, vehicle)
        multi = m["nc"] * m["dac"]
        raw = m["progress"] * multi
        pair_max = torch.maximum(raw[:1], raw[1:])
        ep = torch.where(pair_max > config.progress_distance_threshold, raw[1:] / torch.where(pair_max > 0, pair_max, torch.ones_like(pair_max)),
                         (multi[1:] != 0).to(raw.dtype))
        weights = (config.progress_weight, config.ttc_weight, config.comfortable_weight, config.driving_direction_weight)
        weighted = (weights[0] * ep + weights[1] * m["ttc"][1:] + weights[2] * m["comfort"][1:] + weights[3] * m["ddc"][1:]) / sum(weights)
        row = {
            "no_at_fault_collisions": m["nc"][1:], "drivable_area_compliance": m["dac"][1:],
            "driving_direction_compliance": m["ddc"][1:], "time_to_collision_within_bound": m["ttc"][1:],
            "ego_progress": ep, "comfort": m["comfort"][1:], "score": multi[1:] * weighted,
            "progress_raw": m["progress"][1:], "multiplicative": multi[1:],
            "collision_time_idx": m["c_t"][1:], "collision_agent_idx": m["c_a"][1:],
            "ttc_time_idx": m["t_t"][1:], "ttc_agent_idx": m["t_a"][1:], "ego_areas": m["areas"][1:],
            "pdm_nc": m["nc"][0], "pdm_dac": m["dac"][0], "pdm_progress": m["progress"][0],
            "pdm_ttc": m["ttc"][0], "pdm_comfort": m["comfort"][0],
        }
        for name, v in m["terms"].items():
            row[f"term_{name}"] = v[1:]
        if keep_states:
            row["states"] = states[1:]
            row["pdm_states"] = states[0]
        for key, v in row.items():
            out.setdefault(key, []).append(v)
    st = {key: torch.stack(v) for key, v in out.items()}
    return PDMSubscores(
        **{f: st[f] for f in RESULT_FIELDS + ("progress_raw", "multiplicative", "collision_time_idx", "collision_agent_idx",
                                            "ttc_time_idx", "ttc_agent_idx", "ego_areas")},
        comfort_terms={n: st[f"term_{n}"] for n in COMFORT_TERMS},
        pdm_closed={"no_at_fault_collisions": st["pdm_nc"], "drivable_area_compliance": st["pdm_dac"],
                    "progress_raw": st["pdm_progress"], "time_to_collision_within_bound": st["pdm_ttc"],
                    "comfort": st["pdm_comfort"], "states": st.get("pdm_states")},
        simulated_states=st.get("states"),
    )


def pdm_score(poses: torch.Tensor, scene: ScoringScene, config: PDMScorerConfig = PDMScorerConfig()) -> dict[str, float]:
    """One (8, 3) ego-frame trajectory against one scene: navsim's PDMResults as a dict of floats."""
    res = score_proposals(torch.as_tensor(poses)[None, None], SceneBatch.collate([scene]), config)
    return res.result(0, 0)
