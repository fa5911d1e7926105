"""The metric-cache interchange format of docs/scoring.md (JSON): read, write, and score named trajectories.

A file is either a bare ``metric_cache`` block or a golden result file that contains one under ``"metric_cache"``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from prodrive.errors import DataFormatError
from prodrive.scoring.config import NUM_OBS_FRAMES, MapType
from prodrive.scoring.gc_pause import cyclic_gc_paused
from prodrive.scoring.scene import ScoringScene

REQUIRED = (
    "ego_state_array",
    "pdm_closed_states_10hz",
    "centerline",
    "route_lane_ids",
    "drivable_area_map",
    "observation_10hz",
)


@cyclic_gc_paused()  # thousands of vertex lists and boxes at once (scoring/gc_pause.py)
def scene_from_interchange(
    block: dict[str, Any], source: str = "<dict>", device: str | torch.device = "cpu"
) -> ScoringScene:
    """Build a :class:`ScoringScene` from a ``metric_cache`` block (docs/scoring.md).

    Raises:
        DataFormatError: a key is missing or an array has the wrong shape (the message names it).
    """
    if "metric_cache" in block and isinstance(block["metric_cache"], dict):
        block = block["metric_cache"]
    missing = [k for k in REQUIRED if k not in block]
    if missing:
        raise DataFormatError(f"{source}: metric cache lacks {missing}")
    ego = np.asarray(block["ego_state_array"], dtype=np.float64)
    if ego.shape != (11,):
        raise DataFormatError(f"{source}: ego_state_array must have 11 values, got shape {ego.shape}")
    pdm = np.asarray(block["pdm_closed_states_10hz"], dtype=np.float64)
    if pdm.ndim != 2 or pdm.shape[0] != 41 or pdm.shape[1] < 3:
        raise DataFormatError(f"{source}: pdm_closed_states_10hz must be 41 x 11, got {pdm.shape}")
    cl = np.asarray(block["centerline"], dtype=np.float64)
    if cl.ndim != 2 or cl.shape[0] < 2 or cl.shape[1] < 2:
        raise DataFormatError(f"{source}: centerline must be N x 3 with N >= 2, got {cl.shape}")
    obs = block["observation_10hz"]
    if len(obs) != NUM_OBS_FRAMES:
        raise DataFormatError(f"{source}: observation_10hz must have {NUM_OBS_FRAMES} frames, got {len(obs)}")
    polygons = []
    for entry in block["drivable_area_map"]:
        typ = str(entry["type"]).upper()
        if typ not in MapType.__members__:
            raise DataFormatError(
                f"{source}: drivable_area_map type {entry['type']!r} unknown; expected {list(MapType.__members__)}"
            )
        rings = [entry["polygon"]] + list(entry.get("holes", []))
        polygons.append((str(entry["token"]), typ, rings))
    try:
        return ScoringScene.build(
            ego_state=ego,
            time_us=int(block.get("time_us", 0)),
            pdm_closed_reference=pdm[:, :3],
            centerline=cl,
            polygons=polygons,
            route_lane_ids=block["route_lane_ids"],
            observation=obs,
            device=device,
        )
    except (KeyError, ValueError) as e:
        raise DataFormatError(f"{source}: {e}") from None


def load_interchange(path: str | Path, device: str | torch.device = "cpu") -> ScoringScene:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DataFormatError(f"{path}: not valid JSON ({e})") from None
    return scene_from_interchange(data, str(path), device)


def interchange_from_scene(scene: ScoringScene, pdm_closed_states: np.ndarray | None = None) -> dict[str, Any]:
    """The ``metric_cache`` block (docs/scoring.md) of a scene (inverse of :func:`scene_from_interchange`)."""
    pdm = np.zeros((41, 11))
    pdm[:, :3] = scene.pdm_closed_reference.cpu().numpy()
    if pdm_closed_states is not None:
        pdm = np.asarray(pdm_closed_states, dtype=np.float64)
    cl = scene.centerline.cpu().numpy()
    heading = np.concatenate([np.arctan2(np.diff(cl[:, 1]), np.diff(cl[:, 0])), [0.0]])
    heading[-1] = heading[-2] if len(heading) > 1 else 0.0
    corners = scene.obs_corners.cpu().numpy()
    valid = scene.obs_valid.cpu().numpy()
    stopped = scene.obs_stopped.cpu().numpy()
    obs = []
    for f in range(NUM_OBS_FRAMES):
        frame = []
        for a, tok in enumerate(scene.obs_tokens):
            if valid[f, a]:
                frame.append(
                    {
                        "token": tok,
                        "type": "vehicle" if float(scene.obs_collision_score[a]) == 0.0 else "generic_object",
                        "polygon": corners[f, a].tolist(),
                        "is_agent_instance": bool(scene.obs_is_agent[a]),
                        "unique_velocity": [0.0, 0.0] if stopped[a] else [1.0, 0.0],
                        "unique_heading": 0.0,
                    }
                )
        obs.append(frame)
    return {
        "time_us": int(scene.time_us),
        "ego_state_array": scene.ego_state.cpu().numpy().tolist(),
        "pdm_closed_states_10hz": pdm.tolist(),
        "centerline": np.concatenate([cl, heading[:, None]], 1).tolist(),
        "route_lane_ids": list(scene.route_lane_ids),
        "drivable_area_map": [
            {
                "token": tok,
                "type": MapType(int(t)).name,
                "polygon": np.asarray(rings[0]).tolist(),
                **({"holes": [np.asarray(h).tolist() for h in rings[1:]]} if len(rings) > 1 else {}),
            }
            for tok, t, rings in zip(scene.map_tokens, scene.map_types.tolist(), scene.map_rings)
        ],
        "observation_10hz": obs,
    }


def load_trajectories(path: str | Path) -> dict[str, np.ndarray]:
    """``{name: 8 x [x, y, heading]}`` (ego rear-axle frame); raises naming the bad entry."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DataFormatError(f"{path}: not valid JSON ({e})") from None
    if isinstance(data, dict) and "trajectories" in data and isinstance(data["trajectories"], dict):
        data = data["trajectories"]
    if not isinstance(data, dict) or not data:
        raise DataFormatError(f"{path}: expected a non-empty {{name: 8 x [x, y, heading]}} mapping")
    out = {}
    for name, poses in data.items():
        arr = np.asarray(poses, dtype=np.float64)
        if arr.shape != (8, 3):
            raise DataFormatError(f"{path}: trajectory {name!r} must be 8 x 3, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise DataFormatError(f"{path}: trajectory {name!r} contains NaN or inf")
        out[str(name)] = arr
    return out
