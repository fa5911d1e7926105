"""World observations for scoring: the GT future interpolated to 10 Hz (metric cache) and PDM-Closed's forecast.

Mirrors navsim …/metric_caching/metric_cache_processor.py ``_interpolate_gt_observation`` with
``StateInterpolator``, and …/pdm_planner/observation/{pdm_observation,pdm_object_manager}.py (@v1.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import interp1d

from prodrive.scoring.config import AGENT_TYPES

HALF_PI = np.pi / 2.0
MAX_DYNAMIC = {"vehicle": 50, "pedestrian": 25, "bicycle": 10}
MAX_STATIC = 50


@dataclass
class TrackedBox:
    """One object at one time: box centre pose (global), size, velocity (global), category."""

    token: str
    category: str
    x: float
    y: float
    heading: float
    length: float
    width: float
    height: float
    vx: float = 0.0
    vy: float = 0.0

    @property
    def is_agent(self) -> bool:
        return self.category in AGENT_TYPES


def box_corners(x: float, y: float, heading: float, length: float, width: float) -> list[list[float]]:
    """nuPlan ``OrientedBox.all_corners`` (FL, RL, RR, FR) with nuPlan's arithmetic."""
    out = []
    for lon, lat in (
        (length / 2.0, width / 2.0),
        (-length / 2.0, width / 2.0),
        (-length / 2.0, -width / 2.0),
        (length / 2.0, -width / 2.0),
    ):
        dx = (lat * np.cos(heading + HALF_PI)) + (lon * np.cos(heading))
        dy = (lat * np.sin(heading + HALF_PI)) + (lon * np.sin(heading))
        out.append([x + dx, y + dy])
    return out


def box_corners_array(x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: float, width: float) -> np.ndarray:
    """:func:`box_corners` of (N,) poses at once: (N, 4, 2), the same arithmetic element by element."""
    out = np.empty(np.shape(x) + (4, 2))
    for i, (lon, lat) in enumerate(
        (
            (length / 2.0, width / 2.0),
            (-length / 2.0, width / 2.0),
            (-length / 2.0, -width / 2.0),
            (length / 2.0, -width / 2.0),
        )
    ):
        out[..., i, 0] = x + ((lat * np.cos(heading + HALF_PI)) + (lon * np.cos(heading)))
        out[..., i, 1] = y + ((lat * np.sin(heading + HALF_PI)) + (lon * np.sin(heading)))
    return out


def interpolate_gt(frames: list[list[TrackedBox]]) -> list[list[dict]]:
    """The 51-frame (0.0 ... 5.0 s) observation from 11 annotated frames at 2 Hz.

    Tracks exist between first and last sighting (bridged linearly, heading unwrapped); a track seen once stays in
    every frame unchanged; box sizes and ``unique`` attributes come from the first sighting.

    Returns:
        51 lists of interchange entries {token, type, polygon, is_agent_instance, unique_velocity, unique_heading}.
    """
    rel_t = np.arange(0, 5.0 * 1 / 0.5 + 1, 1, dtype=float) * 0.5
    states: dict[str, list] = {}
    first: dict[str, TrackedBox] = {}
    for t, frame in zip(rel_t, frames):
        for ob in frame:
            st = np.zeros(6)
            st[:4] = (t, ob.x, ob.y, ob.heading)
            if ob.is_agent:
                st[4:] = (ob.vx, ob.vy)
            if ob.token not in states:
                states[ob.token] = [st]
                first[ob.token] = ob
            else:
                states[ob.token].append(st)
    out_t = np.arange(0, int(5.0 / 0.1) + 1, 1, dtype=float) * 0.1
    # per track: the output frames it is present in and its (x, y, heading, vx, vy) there, evaluated in one call
    # (interp1d is elementwise, so a vector of times gives the bits of one call per time)
    tracks = []
    for tok, sl in states.items():
        ob = first[tok]
        arr = np.array(sl, dtype=np.float64)
        time, vals = arr[:, 0], arr[:, 1:].copy()
        if time[0] == time[-1]:  # seen once: unchanged in every frame
            present = np.ones(len(out_t), dtype=bool)
            vx, vy = (ob.vx, ob.vy) if ob.is_agent else (0.0, 0.0)
            row = np.array([ob.x, ob.y, ob.heading, vx, vy], dtype=np.float64)
            sv = np.repeat(row[None], len(out_t), 0)
        else:
            vals[:, 2] = np.unwrap(vals[:, 2], axis=0)
            present = (time[0] <= out_t) & (out_t <= time[-1])
            sv = np.zeros((len(out_t), 5))
            sv[present] = interp1d(time, vals, axis=0)(out_t[present])
            sv[present, 2] = np.arctan2(np.sin(sv[present, 2]), np.cos(sv[present, 2]))
        corners = box_corners_array(sv[:, 0], sv[:, 1], sv[:, 2], ob.length, ob.width)  # (51, 4, 2)
        k0 = int(np.argmax(present))  # the first frame it appears in gives its unique attributes
        unique_v = [float(sv[k0, 3]), float(sv[k0, 4])] if ob.is_agent else None
        tracks.append((tok, ob, present, corners.tolist(), unique_v, float(sv[k0, 2])))
    frames_out = []
    for k in range(len(out_t)):
        frames_out.append(
            [
                {
                    "token": tok,
                    "type": ob.category,
                    "polygon": corners[k],
                    "is_agent_instance": ob.is_agent,
                    "unique_velocity": unique_v,
                    "unique_heading": unique_h,
                }
                for tok, ob, present, corners, unique_v, unique_h in tracks
                if present[k]
            ]
        )
    return frames_out


@dataclass
class ForecastObject:
    """An object of PDM-Closed's constant-velocity forecast: corners at t = 0 and velocity along its heading."""

    token: str
    corners: np.ndarray  # (4, 2) at t = 0
    dxy: np.ndarray  # (2,) [m/s]
    is_agent: bool
    speed: float
    heading: float
    center: np.ndarray  # (2,)


def forecast_objects(objects: list[TrackedBox], ego_center: np.ndarray, radius: float = 100.0) -> list[ForecastObject]:
    """Objects of PDM-Closed's world at t = 0: within ``radius`` of the ego centre, nearest first per class and capped.

    Order: static objects, then vehicles, pedestrians, bicycles (as navsim's object manager concatenates them).
    """
    dyn = {k: [] for k in MAX_DYNAMIC}
    static = []
    for ob in objects:
        if ob.category == "ego" or np.hypot(ob.x - ego_center[0], ob.y - ego_center[1]) > radius:
            continue
        corners = np.asarray(box_corners(ob.x, ob.y, ob.heading, ob.length, ob.width))
        if ob.is_agent:
            vel_angle = np.arctan2(ob.vy, ob.vx)
            forward = np.abs(np.arctan2(np.sin(ob.heading - vel_angle), np.cos(ob.heading - vel_angle))) < np.pi / 2
            h = ob.heading if forward else np.arctan2(np.sin(ob.heading + np.pi), np.cos(ob.heading + np.pi))
            speed = float(np.hypot(ob.vx, ob.vy))
            dyn[ob.category].append(
                ForecastObject(
                    ob.token,
                    corners,
                    np.array([np.cos(h) * speed, np.sin(h) * speed]),
                    True,
                    speed,
                    ob.heading,
                    np.array([ob.x, ob.y]),
                )
            )
        else:
            static.append(
                ForecastObject(ob.token, corners, np.zeros(2), False, 0.0, ob.heading, np.array([ob.x, ob.y]))
            )

    def nearest(items, cap):
        if not items:
            return []
        dist = ((np.stack([it.center for it in items]) - ego_center[None]) ** 2.0).sum(-1) ** 0.5
        return [items[i] for i in np.argsort(dist)][:cap]

    out = nearest(static, MAX_STATIC)
    for k in MAX_DYNAMIC:
        out += nearest(dyn[k], MAX_DYNAMIC[k])
    return out
