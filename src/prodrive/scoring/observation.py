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


def box_corners_array(x: np.ndarray, y: np.ndarray, heading: np.ndarray, length, width) -> np.ndarray:
    """:func:`box_corners` of (N,) poses at once: (N, 4, 2), the same arithmetic element by element.

    ``length`` / ``width`` are scalars or arrays broadcasting against ``x``; each trigonometric term is evaluated
    once (the scalar code computes the same value four times).
    """
    c90, s90 = np.cos(heading + HALF_PI), np.sin(heading + HALF_PI)
    c, s = np.cos(heading), np.sin(heading)
    half_l, half_w = np.divide(length, 2.0), np.divide(width, 2.0)
    out = np.empty(np.broadcast_shapes(np.shape(x), np.shape(half_l)) + (4, 2))
    for i, (lon, lat) in enumerate(((half_l, half_w), (-half_l, half_w), (-half_l, -half_w), (half_l, -half_w))):
        out[..., i, 0] = x + ((lat * c90) + (lon * c))
        out[..., i, 1] = y + ((lat * s90) + (lon * s))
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
    for t, frame in zip(rel_t.tolist(), frames):
        for ob in frame:
            st = (t, ob.x, ob.y, ob.heading) + ((ob.vx, ob.vy) if ob.is_agent else (0.0, 0.0))
            if ob.token not in states:
                states[ob.token] = [st]
                first[ob.token] = ob
            else:
                states[ob.token].append(st)
    out_t = np.arange(0, int(5.0 / 0.1) + 1, 1, dtype=float) * 0.1
    # tracks sighted at the same times are interpolated together, one column block per track (interp1d, unwrap and
    # the trigonometry are elementwise per column, so a group gives the bits of one call per track and time)
    toks = list(states)
    n = len(toks)
    sv = np.zeros((n, len(out_t), 5))  # (tracks, 51, 5) x, y, heading, vx, vy; global
    present = np.zeros((n, len(out_t)), dtype=bool)
    groups: dict[tuple, list[int]] = {}
    for i, tok in enumerate(toks):
        groups.setdefault(tuple(st[0] for st in states[tok]), []).append(i)
    for times, idx in groups.items():
        time = np.asarray(times, dtype=np.float64)
        if time[0] == time[-1]:  # seen once: unchanged in every frame
            for i in idx:
                ob = first[toks[i]]
                vx, vy = (ob.vx, ob.vy) if ob.is_agent else (0.0, 0.0)
                sv[i] = np.array([ob.x, ob.y, ob.heading, vx, vy], dtype=np.float64)[None]
                present[i] = True
            continue
        vals = np.stack([np.array(states[toks[i]], dtype=np.float64)[:, 1:] for i in idx], axis=1)  # (T, G, 5)
        vals[:, :, 2] = np.unwrap(vals[:, :, 2], axis=0)
        here = (time[0] <= out_t) & (out_t <= time[-1])
        v = interp1d(time, vals.reshape(len(time), -1), axis=0)(out_t[here]).reshape(-1, len(idx), 5)
        v[:, :, 2] = np.arctan2(np.sin(v[:, :, 2]), np.cos(v[:, :, 2]))
        sv[np.ix_(idx, np.nonzero(here)[0])] = v.transpose(1, 0, 2)
        present[idx] = here
    size = np.array([[first[t].length, first[t].width] for t in toks]).reshape(n, 2)
    corners = box_corners_array(sv[..., 0], sv[..., 1], sv[..., 2], size[:, 0:1], size[:, 1:2]).tolist()
    k0 = np.argmax(present, axis=1) if n else np.zeros(0, dtype=int)  # first frame: the unique attributes
    unique = sv[np.arange(n), k0].tolist()
    tracks = []
    for i, tok in enumerate(toks):
        ob, u = first[tok], unique[i]
        tracks.append((tok, ob.category, ob.is_agent, [u[3], u[4]] if ob.is_agent else None, u[2], corners[i]))
    rows = [np.nonzero(present[:, k])[0].tolist() for k in range(len(out_t))]
    return [
        [
            {
                "token": tracks[i][0],
                "type": tracks[i][1],
                "polygon": tracks[i][5][k],
                "is_agent_instance": tracks[i][2],
                "unique_velocity": tracks[i][3],
                "unique_heading": tracks[i][4],
            }
            for i in rows[k]
        ]
        for k in range(len(out_t))
    ]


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
