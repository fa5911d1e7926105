"""Polyline paths with arc-length parametrisation (interpolation and projection)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prodrive.geometry.angles import wrap_angle


@dataclass(frozen=True)
class PolylinePath:
    """A path through ordered (x, y) points with cumulative arc length.

    Attributes:
        xy: (P, 2) points [m].
        s: (P,) cumulative arc length from the first point [m].
    """

    xy: np.ndarray
    s: np.ndarray

    @classmethod
    def from_points(cls, xy: np.ndarray) -> "PolylinePath":
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2:
            raise ValueError(f"a path needs (P>=2, 2) points, got shape {xy.shape}")
        seg = np.hypot(*np.diff(xy, axis=0).T)
        return cls(xy=xy, s=np.concatenate([[0.0], np.cumsum(seg)]))

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def interpolate(self, s: np.ndarray) -> np.ndarray:
        """Poses at arc lengths ``s`` (clipped to the path): (..., 3) x, y [m], heading [rad]."""
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        idx = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2)
        seg_len = np.maximum(self.s[idx + 1] - self.s[idx], 1e-12)
        t = (s - self.s[idx]) / seg_len
        p0, p1 = self.xy[idx], self.xy[idx + 1]
        xy = p0 + (p1 - p0) * t[..., None]
        d = p1 - p0
        heading = np.arctan2(d[..., 1], d[..., 0])
        return np.concatenate([xy, heading[..., None]], axis=-1)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest-point arc length and signed lateral offset (left positive) of (..., 2) points."""
        pts = np.asarray(points, dtype=np.float64)
        p0, p1 = self.xy[:-1], self.xy[1:]  # (P-1, 2)
        d = p1 - p0
        dd = np.maximum((d * d).sum(-1), 1e-12)
        rel = pts[..., None, :] - p0  # (..., P-1, 2)
        t = np.clip((rel * d).sum(-1) / dd, 0.0, 1.0)
        near = p0 + d * t[..., None]
        dist2 = ((pts[..., None, :] - near) ** 2).sum(-1)
        k = np.argmin(dist2, axis=-1)
        tk = np.take_along_axis(t, k[..., None], -1)[..., 0]
        s = self.s[k] + tk * np.sqrt(dd[k])
        relk = np.take_along_axis(rel, k[..., None, None].repeat(2, -1), -2)[..., 0, :]
        lateral_sign = np.sign(d[k, 0] * relk[..., 1] - d[k, 1] * relk[..., 0])
        lateral = lateral_sign * np.sqrt(np.take_along_axis(dist2, k[..., None], -1)[..., 0])
        return s, lateral

    def offset(self, lateral: float) -> "PolylinePath":
        """A parallel path shifted ``lateral`` metres to the left (negative: right)."""
        h = np.arctan2(*np.gradient(self.xy, axis=0)[:, ::-1].T)
        normal = np.stack([-np.sin(h), np.cos(h)], axis=-1)
        return PolylinePath.from_points(self.xy + lateral * normal)

    def heading_at(self, s: np.ndarray) -> np.ndarray:
        return wrap_angle(self.interpolate(s)[..., 2])
