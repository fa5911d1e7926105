"""Roadside structure: raised kerbs, frontages (buildings, walls, fences, hedges), street trees, lamp posts and signs.

Real nuPlan LiDAR is dominated by what stands beside the road: kerbs, facades, fences, vegetation and parked cars
outline the drivable area far more than the flat asphalt does. This module generates that structure for a tile, from
the tile's own map, so it never stands on the road:

* a **kerb** (a 0.2 m wide strip, 0.12-0.22 m high) along every kerb line, interrupted where a car park or a junction
  opens onto the road;
* a **frontage** per kerb in one of three styles drawn per kerb: ``urban`` (buildings 0-3 m behind the walkway, few
  gaps), ``suburban`` (a fence, hedge or wall at the back of the walkway with driveways, houses behind), ``open``
  (sparse fences, bushes and trees);
* **street furniture** on the walkway: trees (trunk + crown) near the kerb, lamp posts and sign posts.

Every piece is an oriented box with a bottom and a top height, global frame. Nothing is placed where its footprint
touches the drivable area (lanes, connectors, intersections, car parks) or, for frontage pieces, the walkways. Parked
vehicles are participants (annotated as ``vehicle``, as navsim annotates them) and live in the scenario, not here.
The LiDAR ray-casts these boxes through a height field (:mod:`prodrive.world.lidar_sim`); the cameras draw them
as boxes (:mod:`prodrive.world.camera_render`). Sizes and rates: docs/world.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry import LineString

from prodrive.geometry.boxes import box_corners
from prodrive.world.network import SIDEWALK_WIDTH, offset_polyline

#: kind -> (LiDAR intensity [0, 255], base RGB)
KINDS: dict[str, tuple[float, tuple[int, int, int]]] = {
    "kerb": (45.0, (182, 178, 170)),
    "building": (110.0, (170, 150, 130)),
    "wall": (95.0, (150, 120, 100)),
    "fence": (140.0, (120, 120, 115)),
    "hedge": (50.0, (45, 95, 40)),
    "trunk": (60.0, (90, 65, 45)),
    "crown": (40.0, (55, 110, 45)),
    "pole": (160.0, (110, 110, 115)),
    "sign": (200.0, (30, 90, 170)),
}
_BUILDING_COLORS = [(170, 150, 130), (190, 180, 160), (140, 120, 110), (200, 195, 185), (120, 110, 105), (175, 110, 90)]
STYLES = ("urban", "suburban", "open")


@dataclass(frozen=True)
class RoadsideStructure:
    """Static roadside boxes of one tile, global frame.

    Attributes:
        pose: (N, 3) box centre x, y [m] and heading [rad]. size: (N, 2) length, width [m].
        z: (N, 2) bottom and top height [m] above the ground. kind: (N,) names from :data:`KINDS`.
        color: (N, 3) uint8 RGB. styles: the frontage style of each kerb line (for the manifest).
    """

    pose: np.ndarray
    size: np.ndarray
    z: np.ndarray
    kind: np.ndarray
    color: np.ndarray
    styles: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.pose)

    @cached_property
    def intensity(self) -> np.ndarray:
        """(N,) LiDAR intensity per box (computed once; the sensors read it every frame)."""
        return np.array([KINDS[k][0] for k in self.kind], dtype=np.float32)

    @cached_property
    def footprints(self) -> np.ndarray:
        """(N, 4, 2) footprint corners (FL, RL, RR, FR), global (computed once)."""
        p = self.pose
        return box_corners(p[:, 0], p[:, 1], p[:, 2], self.size[:, 0], self.size[:, 1])

    def near(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """Indices of the boxes whose footprint may reach within ``radius`` [m] of the global point ``xy``."""
        if not len(self):
            return np.zeros(0, dtype=int)
        reach = radius + 0.5 * np.hypot(self.size[:, 0], self.size[:, 1])
        return np.nonzero(np.hypot(self.pose[:, 0] - xy[0], self.pose[:, 1] - xy[1]) <= reach)[0]

    def counts(self) -> dict[str, int]:
        kinds, n = np.unique(self.kind, return_counts=True)
        return {str(k): int(c) for k, c in zip(kinds, n)}

    @staticmethod
    def empty() -> "RoadsideStructure":
        return RoadsideStructure(
            np.zeros((0, 3)),
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            np.zeros(0, dtype="<U8"),
            np.zeros((0, 3), dtype=np.uint8),
        )


class _Collector:
    def __init__(self, drivable, walkways) -> None:
        self.rows: list[tuple] = []
        self._drivable = drivable
        self._walk = walkways
        shapely.prepare(drivable)
        if walkways is not None:
            shapely.prepare(walkways)

    def add(
        self,
        xy,
        heading: float,
        length: float,
        width: float,
        z0: float,
        z1: float,
        kind: str,
        color=None,
        on_walkway: bool = False,
    ) -> bool:
        """Add a box unless its footprint touches the drivable area (or, off the walkway, the walkways)."""
        c = box_corners(xy[0], xy[1], heading, length, width)
        poly = shapely.buffer(shapely.polygons(c), -0.03)  # touching an edge is not standing on it
        if self._drivable.intersects(poly):
            return False
        if not on_walkway and self._walk is not None and self._walk.intersects(poly):
            return False
        rgb = KINDS[kind][1] if color is None else color
        self.rows.append(
            (
                float(xy[0]),
                float(xy[1]),
                float(heading),
                float(length),
                float(width),
                float(z0),
                float(z1),
                kind,
                tuple(int(v) for v in rgb),
            )
        )
        return True


def _walk(
    line: np.ndarray,
    rng: np.random.Generator,
    min_len: float,
    max_len: float,
    min_gap: float,
    max_gap: float,
    start: float = 0.0,
):
    """Yield (s0, s1) spans along ``line`` with random lengths and gaps."""
    ls = LineString(line)
    s = start + float(rng.uniform(0.0, max_gap))
    while s < ls.length - min_len:
        s1 = min(s + float(rng.uniform(min_len, max_len)), ls.length)
        yield s, s1
        s = s1 + float(rng.uniform(min_gap, max_gap))


def _frame_at(line: LineString, s: float) -> tuple[np.ndarray, float]:
    """Point and direction of ``line`` at arc length ``s``."""
    a = np.asarray(line.interpolate(max(s - 0.5, 0.0)).coords[0])
    b = np.asarray(line.interpolate(min(s + 0.5, line.length)).coords[0])
    p = np.asarray(line.interpolate(s).coords[0])
    return p, float(np.arctan2(b[1] - a[1], b[0] - a[0]))


def _segmented(
    col: _Collector,
    line: LineString,
    s0: float,
    s1: float,
    lateral: float,
    width: float,
    z0: float,
    z1: float,
    kind: str,
    color=None,
    piece: float = 5.0,
) -> None:
    """A linear element (wall, fence, hedge) from s0 to s1, ``lateral`` m right of ``line``, as pieces of <=
    ``piece`` m.
    """
    n = max(1, int(np.ceil((s1 - s0) / piece)))
    step = (s1 - s0) / n
    for k in range(n):
        p, h = _frame_at(line, s0 + (k + 0.5) * step)
        q = p + lateral * np.array([np.sin(h), -np.cos(h)])
        col.add(q, h, step + 0.05, width, z0, z1, kind, color)


def build_roadside(rng: np.random.Generator, kerbs: list[np.ndarray], drivable, walkways) -> RoadsideStructure:
    """Roadside structure along ``kerbs`` (each kerb line with its walkway on its right).

    Args:
        rng: the tile's roadside generator. drivable: union of the drivable map polygons. walkways: union of the
        walkway polygons (or None).
    """
    col = _Collector(drivable, walkways)
    styles = []
    kerb_h = float(rng.uniform(0.12, 0.22))
    for kerb in kerbs:
        line = LineString(kerb)
        style = str(rng.choice(STYLES, p=[0.4, 0.35, 0.25]))
        styles.append(style)
        # the raised kerb: 0.2 m wide, just on the walkway side of the kerb line, in pieces of 2 m
        n = max(1, int(line.length // 2.0))
        for k in range(n):
            p, h = _frame_at(line, (k + 0.5) * line.length / n)
            col.add(
                p + 0.1 * np.array([np.sin(h), -np.cos(h)]),
                h,
                line.length / n,
                0.2,
                0.0,
                kerb_h,
                "kerb",
                on_walkway=True,
            )
        back = LineString(offset_polyline(kerb, -SIDEWALK_WIDTH))  # back edge of the walkway
        # frontage
        if style == "urban":
            for s0, s1 in _walk(back.coords, rng, 8.0, 28.0, 0.0, 5.0):
                p, h = _frame_at(back, 0.5 * (s0 + s1))
                depth = float(rng.uniform(8.0, 16.0))
                setback = float(rng.uniform(0.3, 3.0))
                q = p + (setback + depth / 2) * np.array([np.sin(h), -np.cos(h)])
                col.add(
                    q,
                    h,
                    s1 - s0,
                    depth,
                    0.0,
                    float(rng.uniform(5.0, 22.0)),
                    "building",
                    _BUILDING_COLORS[int(rng.integers(len(_BUILDING_COLORS)))],
                )
        elif style == "suburban":
            kind = str(rng.choice(["fence", "hedge", "wall"]))
            height = {"fence": rng.uniform(1.0, 1.8), "hedge": rng.uniform(0.9, 1.8), "wall": rng.uniform(0.8, 2.2)}[
                kind
            ]
            width = {"fence": 0.15, "hedge": float(rng.uniform(0.6, 1.1)), "wall": 0.3}[kind]
            for s0, s1 in _walk(back.coords, rng, 10.0, 30.0, 3.0, 5.0):  # driveways between plots
                _segmented(col, back, s0, s1, 0.25 + width / 2, width, 0.0, float(height), kind)
                if rng.random() < 0.8:  # a house behind the plot boundary
                    p, h = _frame_at(back, 0.5 * (s0 + s1))
                    depth = float(rng.uniform(7.0, 11.0))
                    q = p + (float(rng.uniform(5.0, 10.0)) + depth / 2) * np.array([np.sin(h), -np.cos(h)])
                    col.add(
                        q,
                        h,
                        min(s1 - s0, float(rng.uniform(8.0, 14.0))),
                        depth,
                        0.0,
                        float(rng.uniform(4.0, 8.0)),
                        "building",
                        _BUILDING_COLORS[int(rng.integers(len(_BUILDING_COLORS)))],
                    )
        else:
            for s0, s1 in _walk(back.coords, rng, 4.0, 14.0, 8.0, 30.0):
                kind = str(rng.choice(["fence", "hedge"]))
                width = 0.15 if kind == "fence" else float(rng.uniform(0.8, 1.6))
                _segmented(col, back, s0, s1, 0.5 + width / 2, width, 0.0, float(rng.uniform(0.8, 1.6)), kind)
        # street trees near the kerb, lamp posts, sign posts (on the walkway)
        tree_gap = {"urban": (9.0, 16.0), "suburban": (7.0, 14.0), "open": (6.0, 20.0)}[style]
        if rng.random() < 0.85:
            s = float(rng.uniform(2.0, tree_gap[1]))
            while s < line.length - 2.0:
                p, h = _frame_at(line, s)
                out = np.array([np.sin(h), -np.cos(h)])
                top = float(rng.uniform(5.0, 9.0))
                crown = float(rng.uniform(2.0, 3.4))
                q = p + 0.9 * out
                if col.add(
                    q + (crown / 2 - 0.6) * out,
                    h,
                    crown,
                    crown,
                    float(rng.uniform(2.3, 3.0)),
                    top,
                    "crown",
                    on_walkway=True,
                ):
                    col.add(q, h, 0.3, 0.3, 0.0, top - 0.3, "trunk", on_walkway=True)
                s += float(rng.uniform(*tree_gap))
        s = float(rng.uniform(5.0, 30.0))
        while s < line.length - 2.0:
            p, h = _frame_at(line, s)
            out = np.array([np.sin(h), -np.cos(h)])
            if rng.random() < 0.7:
                col.add(p + 0.45 * out, h, 0.2, 0.2, 0.0, float(rng.uniform(6.0, 8.0)), "pole", on_walkway=True)
            else:  # a sign post: post and plate facing the traffic
                q = p + 0.5 * out
                if col.add(q, h, 0.1, 0.1, 0.0, 2.6, "pole", on_walkway=True):
                    col.add(q, h, 0.06, 0.7, 2.0, 2.7, "sign", on_walkway=True)
            s += float(rng.uniform(22.0, 40.0))
    if not col.rows:
        return RoadsideStructure.empty()
    x, y, h, ln, w, z0, z1, kind, rgb = zip(*col.rows)
    return RoadsideStructure(
        pose=np.stack([x, y, h], -1),
        size=np.stack([ln, w], -1),
        z=np.stack([z0, z1], -1),
        kind=np.asarray(kind, dtype="<U8"),
        color=np.asarray(rgb, dtype=np.uint8),
        styles=tuple(styles),
    )
