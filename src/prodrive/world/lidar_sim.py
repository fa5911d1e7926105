"""A spinning multi-beam LiDAR ray-cast against the ground plane and participant boxes (merged-cloud format)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prodrive.geometry.se2 import transform_points_to_frame
from prodrive.world.calibration import LidarConfig
from prodrive.world.scenery import RenderBox, Surface


def _ray_directions(cfg: LidarConfig) -> tuple[np.ndarray, np.ndarray]:
    elev = np.deg2rad(np.linspace(cfg.min_elevation_deg, cfg.max_elevation_deg, cfg.num_beams))
    az = np.linspace(-np.pi, np.pi, cfg.num_azimuths, endpoint=False)
    e, a = np.meshgrid(elev, az, indexing="ij")  # (beams, azimuths)
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    ring = np.repeat(np.arange(cfg.num_beams), cfg.num_azimuths)
    return d, ring


HEIGHT_FIELD_RES = 0.2  # [m] cells of the static-structure height field
MARCH_STEP = 0.1  # [m] horizontal step of the ray march through it


@dataclass(frozen=True)
class StaticStructure:
    """Static roadside boxes in the ego frame, for the LiDAR: (M, 4, 2) footprint corners [m], (M, 2) bottom / top
    heights [m], (M,) intensities. Overlapping footprints: later boxes overwrite earlier ones."""

    corners: np.ndarray
    z: np.ndarray
    intensity: np.ndarray


def _structure_ranges(cfg: LidarConfig, d: np.ndarray, structure: StaticStructure) -> tuple[np.ndarray, np.ndarray]:
    """First hit range of every ray against the static structure, and its intensity (inf / 0 where none).

    The structure is rasterised into a height field (bottom and top height per 0.2 m cell); every azimuth's ground
    track is sampled every 0.1 m, and each beam of that azimuth hits the first sample whose height band contains the
    beam's height there. All beams of one azimuth share the ground track, so the cost is beams x azimuths x samples
    comparisons, independent of the number of boxes.
    """
    half = cfg.max_range
    size = int(round(2 * half / HEIGHT_FIELD_RES))
    zbot = np.full((size, size), np.inf, dtype=np.float32)
    ztop = np.full((size, size), -np.inf, dtype=np.float32)
    inten = np.zeros((size, size), dtype=np.float32)
    pix = np.round((structure.corners + half) / HEIGHT_FIELD_RES * 16).astype(np.int32)  # (M, 4, 2) x, y -> col, row
    for k in range(len(pix)):
        cv2.fillPoly(zbot, [pix[k]], color=float(structure.z[k, 0]), shift=4)
        cv2.fillPoly(ztop, [pix[k]], color=float(structure.z[k, 1]), shift=4)
        cv2.fillPoly(inten, [pix[k]], color=float(structure.intensity[k]), shift=4)
    o = np.asarray(cfg.position, dtype=np.float64)
    r = np.arange(MARCH_STEP, cfg.max_range, MARCH_STEP)  # (R,) horizontal distance [m]
    az = np.linspace(-np.pi, np.pi, cfg.num_azimuths, endpoint=False)
    gx = o[0] + np.cos(az)[:, None] * r  # (A, R)
    gy = o[1] + np.sin(az)[:, None] * r
    ix = np.clip(((gx + half) / HEIGHT_FIELD_RES).astype(np.int64), 0, size - 1)
    iy = np.clip(((gy + half) / HEIGHT_FIELD_RES).astype(np.int64), 0, size - 1)
    bot, top = zbot[iy, ix], ztop[iy, ix]  # (A, R)
    occupied = np.isfinite(bot)
    t_out = np.full(len(d), np.inf)
    i_out = np.zeros(len(d), dtype=np.float32)
    if not occupied.any():
        return t_out, i_out
    # only the samples of azimuths that meet any structure, and only up to the last occupied sample
    last = int(np.nonzero(occupied.any(0))[0].max()) + 1
    elev = np.deg2rad(np.linspace(cfg.min_elevation_deg, cfg.max_elevation_deg, cfg.num_beams))
    z = (o[2] + np.tan(elev)[:, None] * r[None, :last]).astype(np.float32)  # (B, R') beam height over the track
    hit = (z[:, None, :] >= bot[None, :, :last]) & (z[:, None, :] <= top[None, :, :last])  # (B, A, R')
    first = hit.argmax(-1)  # (B, A)
    any_hit = hit.any(-1)
    t = np.where(any_hit, r[first] / np.cos(elev)[:, None], np.inf)  # horizontal distance -> range
    a_idx = np.broadcast_to(np.arange(len(az))[None], first.shape)
    t_out[:] = t.reshape(-1)
    i_out[:] = np.where(any_hit, inten[iy[a_idx, first], ix[a_idx, first]], 0.0).reshape(-1)
    return t_out, i_out


def simulate_lidar(
    rng: np.random.Generator,
    cfg: LidarConfig,
    ego_pose: np.ndarray,
    surfaces: list[Surface],
    boxes: list[RenderBox],
    structure: StaticStructure | None = None,
) -> np.ndarray:
    """Cast every beam and return the merged cloud.

    Args:
        rng: noise generator. ego_pose: (3,) global rear-axle pose. surfaces: ground polygons (global).
        boxes: obstacles in the ego frame. structure: static roadside boxes in the ego frame (height field).

    Returns:
        (6, N) float32 rows x, y, z [m] (ego frame), intensity [0, 255], ring, lidar id (0 = top).
    """
    d, ring = _ray_directions(cfg)
    o = np.asarray(cfg.position, dtype=np.float64)
    t_hit = np.full(len(d), np.inf)
    intensity = np.zeros(len(d))
    # ground plane z = 0
    down = d[:, 2] < -1e-6
    t_g = np.where(down, -o[2] / np.where(down, d[:, 2], -1.0), np.inf)
    t_hit = np.minimum(t_hit, t_g)
    # boxes: slab test in each box frame, only for the rays inside the box's azimuth sector
    ground = np.ones(len(d), dtype=bool)
    az_ray = np.arctan2(d[:, 1], d[:, 0])
    refl = {"vehicle": 90.0, "pedestrian": 40.0}
    if structure is not None and len(structure.corners):
        t_s, i_s = _structure_ranges(cfg, d, structure)
        closer = t_s < t_hit
        t_hit = np.where(closer, t_s, t_hit)
        intensity = np.where(closer, i_s, intensity)
        ground &= ~closer
    for b in boxes:
        rel = b.center - o
        dist = float(np.hypot(rel[0], rel[1]))
        if dist - max(b.size) > cfg.max_range:
            continue
        radius = 0.5 * float(np.hypot(b.size[0], b.size[1]))
        half_angle = np.pi if dist <= radius else float(np.arcsin(min(1.0, radius / dist))) + 1e-3
        daz = np.abs((az_ray - np.arctan2(rel[1], rel[0]) + np.pi) % (2 * np.pi) - np.pi)
        idx = np.nonzero(daz <= half_angle)[0]
        if not len(idx):
            continue
        c, s_ = np.cos(b.heading), np.sin(b.heading)
        ol = np.array([c * -rel[0] + s_ * -rel[1], -s_ * -rel[0] + c * -rel[1], -rel[2]])
        dd = d[idx]
        dl = np.stack([c * dd[:, 0] + s_ * dd[:, 1], -s_ * dd[:, 0] + c * dd[:, 1], dd[:, 2]], -1)
        half = np.asarray(b.size) / 2.0
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / np.where(np.abs(dl) < 1e-12, 1e-12, dl)
            t1 = (-half - ol) * inv
            t2 = (half - ol) * inv
        tmin = np.minimum(t1, t2).max(-1)
        tmax = np.maximum(t1, t2).min(-1)
        hit = (tmax >= np.maximum(tmin, 0.0)) & (tmin > 0.05) & (tmin < t_hit[idx])
        hi = idx[hit]
        t_hit[hi] = tmin[hit]
        intensity[hi] = refl.get(b.kind, 150.0)
        ground[hi] = False
    keep = np.isfinite(t_hit) & (t_hit <= cfg.max_range)
    r = t_hit[keep] + rng.normal(0.0, cfg.range_noise, size=int(keep.sum()))
    pts = o + d[keep] * r[:, None]
    inten = intensity[keep]
    g = ground[keep]
    if g.any() and surfaces:
        # ground reflectivity from a local raster of the surfaces (0.2 m cells), later surfaces over earlier ones
        res, half_extent = 0.2, cfg.max_range
        size = int(2 * half_extent / res)
        raster = np.full((size, size), 4.0, dtype=np.float32)
        for surf in surfaces:
            ext = transform_points_to_frame(ego_pose, np.asarray(surf.polygon.exterior.coords)[:, :2])
            pix = np.round((ext + half_extent) / res * 16).astype(np.int32)
            cv2.fillPoly(raster, [pix], color=float(surf.intensity), shift=4)
        ix = np.clip(((pts[g, 0] + half_extent) / res).astype(int), 0, size - 1)
        iy = np.clip(((pts[g, 1] + half_extent) / res).astype(int), 0, size - 1)
        inten[g] = raster[iy, ix]
    inten = np.clip(inten + rng.normal(0.0, 2.0, size=len(inten)), 0.0, 255.0)
    cloud = np.stack([pts[:, 0], pts[:, 1], pts[:, 2], inten, ring[keep].astype(np.float64), np.zeros(len(inten))])
    return cloud.astype(np.float32)
