"""What the scorer needs of one scene (the content of a navsim v1.1 metric cache) as tensors, and padded batches."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
import torch

from prodrive.scoring.config import AGENT_TYPES, NUM_OBS_FRAMES, MapType
from prodrive.scoring.geometry import corner_box, quad_centroid

RED_LIGHT_TOKEN = "red_light"


@dataclass
class ScoringScene:
    """One scene's metric cache (global frame, float64).

    Attributes:
        ego_state: (11,) initial state array (rear axle; velocity/acceleration in the ego frame).
        time_us: initial timestamp [us].
        pdm_closed_reference: (41, 3) PDM-Closed reference poses on the 10 Hz grid (x, y, heading).
        centerline: (N, 2) route centreline vertices [m].
        map_rings: per drivable-map polygon, a list of (V, 2) rings (exterior first, then holes), not closed.
        map_types: (M,) ``MapType`` ids. map_tokens: M ids. map_on_route: (M,) lane/connector on the route.
        obs_corners: (51, A, 4, 2) GT box corners per 0.1 s frame. obs_valid: (51, A) track present.
        obs_tokens: A track tokens. obs_is_agent: (A,) an ``Agent`` (vehicle, pedestrian, bicycle), not static.
        obs_stopped: (A,) first-seen speed <= 0.05 m/s or not an agent. obs_collision_score: (A,) 0 for agent types,
            0.5 for static types. obs_red_light: (A,) token contains "red_light".
    """

    ego_state: torch.Tensor
    time_us: int
    pdm_closed_reference: torch.Tensor
    centerline: torch.Tensor
    map_rings: list[list[np.ndarray]]
    map_types: torch.Tensor
    map_tokens: list[str]
    map_on_route: torch.Tensor
    obs_corners: torch.Tensor
    obs_valid: torch.Tensor
    obs_tokens: list[str]
    obs_is_agent: torch.Tensor
    obs_stopped: torch.Tensor
    obs_collision_score: torch.Tensor
    obs_red_light: torch.Tensor
    route_lane_ids: list[str] = field(default_factory=list)

    @property
    def num_objects(self) -> int:
        return len(self.obs_tokens)

    def obs_centroids(self) -> torch.Tensor:
        """(51, A, 2) GEOS centroids of the object boxes (cached: a scene is scored in many batches)."""
        cached = self.__dict__.get("_obs_centroids")
        if cached is None:
            cached = quad_centroid(self.obs_corners)
            self.__dict__["_obs_centroids"] = cached
        return cached

    def polygon_index(self):
        """The (cached) :class:`~prodrive.scoring.polygon_index.PolygonIndex` of the drivable-area polygons."""
        cached = self.__dict__.get("_polygon_index")
        if cached is None:
            from prodrive.scoring.polygon_index import PolygonIndex

            edges = []
            for rings in self.map_rings:
                parts = []
                for r in rings:
                    r = np.asarray(r, dtype=np.float64)
                    if len(r) > 1 and np.array_equal(r[0], r[-1]):
                        r = r[:-1]
                    parts.append(np.stack([r, np.roll(r, -1, axis=0)], axis=1))
                edges.append(np.concatenate(parts) if parts else np.zeros((0, 2, 2)))
            cached = PolygonIndex.build(edges, dtype=self.ego_state.dtype, device=self.ego_state.device)
            self.__dict__["_polygon_index"] = cached
        return cached

    def prepare(self, grid: bool = True) -> "ScoringScene":
        """Build the scene's polygon index now (and its cell grid around the ego), not on the first scoring call.

        Scoring builds both on demand (the grid once the scene has been asked enough points to repay it); a benchmark
        or a long-lived cache of scenes can pay for them up front. Scores do not depend on it.
        """
        idx = self.polygon_index()
        if grid:
            idx.grid((float(self.ego_state[0]), float(self.ego_state[1])))
        return self

    def to(self, device: torch.device | str) -> "ScoringScene":
        kw = {
            f.name: (
                getattr(self, f.name).to(device)
                if isinstance(getattr(self, f.name), torch.Tensor)
                else getattr(self, f.name)
            )
            for f in fields(self)
        }
        return ScoringScene(**kw)

    @classmethod
    def build(
        cls,
        *,
        ego_state,
        time_us,
        pdm_closed_reference,
        centerline,
        polygons,
        route_lane_ids,
        observation,
        dtype=torch.float64,
        device="cpu",
    ) -> "ScoringScene":
        """Build from plain data.

        Args:
            polygons: list of (token, type name, [exterior ring (V, 2), *holes]).
            observation: 51 frames, each a list of dicts with token, type, polygon (4 corners), is_agent_instance,
                unique_velocity (2,).
        """
        if len(observation) != NUM_OBS_FRAMES:
            raise ValueError(
                f"the observation must have {NUM_OBS_FRAMES} frames (0.0 ... 5.0 s), got {len(observation)}"
            )
        tokens: list[str] = []
        info: dict[str, dict] = {}
        for frame in observation:
            for obj in frame:
                tok = str(obj["token"])
                if tok not in info:
                    info[tok] = obj
                    tokens.append(tok)
        a = len(tokens)
        index = {tok: i for i, tok in enumerate(tokens)}
        corners = np.zeros((NUM_OBS_FRAMES, a, 4, 2))
        valid = np.zeros((NUM_OBS_FRAMES, a), dtype=bool)
        for f, frame in enumerate(observation):
            for obj in frame:
                poly = np.asarray(obj["polygon"], dtype=np.float64)
                if poly.shape == (5, 2) and np.array_equal(poly[0], poly[-1]):
                    poly = poly[:4]
                if poly.shape != (4, 2):
                    raise ValueError(f"observation polygon of {obj['token']} must have 4 corners, got {poly.shape}")
                corners[f, index[str(obj["token"])]] = poly
                valid[f, index[str(obj["token"])]] = True
        is_agent = np.array([bool(info[k]["is_agent_instance"]) for k in tokens], dtype=bool)
        speed = np.array([float(np.hypot(*(info[k].get("unique_velocity") or (0.0, 0.0)))) for k in tokens])
        is_static_type = np.array([str(info[k]["type"]).lower() not in AGENT_TYPES for k in tokens], dtype=bool)
        return cls.from_arrays(
            ego_state=ego_state,
            time_us=time_us,
            pdm_closed_reference=pdm_closed_reference,
            centerline=centerline,
            polygons=polygons,
            route_lane_ids=route_lane_ids,
            obs_tokens=tokens,
            obs_corners=corners,
            obs_valid=valid,
            obs_is_agent=is_agent,
            obs_speed=speed,
            obs_static_type=is_static_type,
            dtype=dtype,
            device=device,
        )

    @classmethod
    def from_arrays(
        cls,
        *,
        ego_state,
        time_us,
        pdm_closed_reference,
        centerline,
        polygons,
        route_lane_ids,
        obs_tokens: list[str],
        obs_corners: np.ndarray,
        obs_valid: np.ndarray,
        obs_is_agent: np.ndarray,
        obs_speed: np.ndarray,
        obs_static_type: np.ndarray,
        dtype=torch.float64,
        device="cpu",
    ) -> "ScoringScene":
        """Build from arrays: ``obs_corners`` (51, A, 4, 2) global, ``obs_valid`` (51, A), and per object whether it
        is an agent, its speed [m/s] (for the stopped-track class) and whether its type is static (NC 0.5)."""
        t = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float64), dtype=dtype, device=device)  # noqa: E731
        route = set(str(r) for r in route_lane_ids)
        stopped = ~np.asarray(obs_is_agent, dtype=bool) | (np.asarray(obs_speed, dtype=np.float64) <= 5e-2)
        score = np.where(np.asarray(obs_static_type, dtype=bool), 0.5, 0.0)
        rings, types, map_tokens, on_route = [], [], [], []
        for tok, typ, poly_rings in polygons:
            rings.append([np.asarray(r, dtype=np.float64)[:, :2] for r in poly_rings])
            mt = MapType[str(typ).upper()]
            types.append(int(mt))
            map_tokens.append(str(tok))
            on_route.append(mt in (MapType.LANE, MapType.LANE_CONNECTOR) and str(tok) in route)
        tokens = [str(k) for k in obs_tokens]
        return cls(
            ego_state=t(ego_state),
            time_us=int(time_us),
            pdm_closed_reference=t(np.asarray(pdm_closed_reference)[:, :3]),
            centerline=t(np.asarray(centerline)[:, :2]),
            map_rings=rings,
            map_types=torch.as_tensor(types, dtype=torch.long, device=device),
            map_tokens=map_tokens,
            map_on_route=torch.as_tensor(on_route, dtype=torch.bool, device=device),
            obs_corners=t(np.asarray(obs_corners, dtype=np.float64).reshape(NUM_OBS_FRAMES, len(tokens), 4, 2)),
            obs_valid=torch.as_tensor(
                np.asarray(obs_valid, dtype=bool).reshape(NUM_OBS_FRAMES, len(tokens)), device=device
            ),
            obs_tokens=tokens,
            obs_is_agent=torch.as_tensor(np.asarray(obs_is_agent, dtype=bool), device=device),
            obs_stopped=torch.as_tensor(stopped, device=device),
            obs_collision_score=t(score),
            obs_red_light=torch.as_tensor([RED_LIGHT_TOKEN in k for k in tokens], dtype=torch.bool, device=device),
            route_lane_ids=[str(r) for r in route_lane_ids],
        )


@dataclass
class SceneBatch:
    """B scenes padded to common sizes (padding never matches anything).

    Attributes:
        ego_state (B, 11), time_us (B,) list, pdm_closed_reference (B, 41, 3), centerline (B, N, 2) padded by
        repeating the last vertex, map_types (B, M) (-1 pad),
        map_on_route (B, M), obs_corners (B, 51, A, 4, 2), obs_valid (B, 51, A), obs_is_agent / obs_stopped /
        obs_red_light (B, A), obs_collision_score (B, A).
    """

    ego_state: torch.Tensor
    time_us: list[int]
    pdm_closed_reference: torch.Tensor
    centerline: torch.Tensor
    map_types: torch.Tensor
    map_on_route: torch.Tensor
    obs_corners: torch.Tensor
    obs_valid: torch.Tensor
    obs_is_agent: torch.Tensor
    obs_stopped: torch.Tensor
    obs_red_light: torch.Tensor
    obs_collision_score: torch.Tensor
    obs_tokens: list[list[str]]
    polygon_indices: list  # B PolygonIndex of the drivable-area polygons (ScoringScene.polygon_index)
    obs_centroids: torch.Tensor  # (B, 51, A, 2) GEOS centroids of obs_corners (padding: 0, never gathered)
    obs_box_min: torch.Tensor  # (B, 51, A, 2) axis-aligned bounds of obs_corners
    obs_box_max: torch.Tensor

    @property
    def size(self) -> int:
        return self.ego_state.shape[0]

    @property
    def device(self) -> torch.device:
        return self.ego_state.device

    @classmethod
    def collate(cls, scenes: list[ScoringScene]) -> "SceneBatch":
        if not scenes:
            raise ValueError("SceneBatch.collate needs at least one scene")
        dev, dt = scenes[0].ego_state.device, scenes[0].ego_state.dtype
        b = len(scenes)
        n = max(len(s.centerline) for s in scenes)
        cl = torch.empty((b, n, 2), dtype=dt, device=dev)
        for i, s in enumerate(scenes):
            cl[i, : len(s.centerline)] = s.centerline
            cl[i, len(s.centerline) :] = s.centerline[-1]
        m = max(1, max(len(s.map_rings) for s in scenes))
        types = torch.full((b, m), -1, dtype=torch.long, device=dev)
        route = torch.zeros((b, m), dtype=torch.bool, device=dev)
        for i, s in enumerate(scenes):
            types[i, : len(s.map_rings)] = s.map_types
            route[i, : len(s.map_rings)] = s.map_on_route
        a = max(1, max(s.num_objects for s in scenes))
        corners = torch.zeros((b, NUM_OBS_FRAMES, a, 4, 2), dtype=dt, device=dev)
        valid = torch.zeros((b, NUM_OBS_FRAMES, a), dtype=torch.bool, device=dev)
        is_agent = torch.zeros((b, a), dtype=torch.bool, device=dev)
        stopped = torch.ones((b, a), dtype=torch.bool, device=dev)
        red = torch.zeros((b, a), dtype=torch.bool, device=dev)
        score = torch.ones((b, a), dtype=dt, device=dev)
        centroids = torch.zeros((b, NUM_OBS_FRAMES, a, 2), dtype=dt, device=dev)  # padding is never gathered
        for i, s in enumerate(scenes):
            na = s.num_objects
            corners[i, :, :na] = s.obs_corners
            centroids[i, :, :na] = s.obs_centroids()
            valid[i, :, :na] = s.obs_valid
            is_agent[i, :na] = s.obs_is_agent
            stopped[i, :na] = s.obs_stopped
            red[i, :na] = s.obs_red_light
            score[i, :na] = s.obs_collision_score
        box_min, box_max = corner_box(corners)
        return cls(
            ego_state=torch.stack([s.ego_state for s in scenes]),
            time_us=[s.time_us for s in scenes],
            pdm_closed_reference=torch.stack([s.pdm_closed_reference for s in scenes]),
            centerline=cl,
            map_types=types,
            map_on_route=route,
            obs_corners=corners,
            obs_valid=valid,
            obs_is_agent=is_agent,
            obs_stopped=stopped,
            obs_red_light=red,
            obs_collision_score=score,
            obs_tokens=[s.obs_tokens for s in scenes],
            polygon_indices=[s.polygon_index() for s in scenes],
            obs_centroids=centroids,
            obs_box_min=box_min,
            obs_box_max=box_max,
        )
