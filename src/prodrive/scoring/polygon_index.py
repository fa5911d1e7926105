"""Exact, fast point-in-polygon for many points against a scene's drivable-area polygons.

The crossing-number test only needs the edges whose y-range straddles the query's y. Sorting each polygon's vertex
y-values into slabs, the set of straddling edges is constant inside a slab, so a query needs one ``searchsorted``
and a handful of edges instead of all of them. Points outside a polygon's bounding box are rejected first.
Boundary points are outside (shapely ``contains``): edges of the slabs above and below and horizontal edges at the
query's y are tested for incidence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class PolygonIndex:
    """Slab decomposition of M polygons (global edge array shared by all).

    Attributes:
        bbox: (M, 4) xmin, ymin, xmax, ymax. slab_y: (M, L) sorted vertex y per polygon, +inf padded.
        slab_edges: (M, L, S) edge ids straddling slab i (between slab_y[i] and slab_y[i+1]), -1 padded.
        horiz_edges: (M, H) ids of horizontal edges sorted by their y, -1 padded; horiz_y: (M, H) those y, +inf padded.
        edges: (G, 2, 2) all edges.
    """

    bbox: torch.Tensor
    slab_y: torch.Tensor
    slab_edges: torch.Tensor
    horiz_edges: torch.Tensor
    horiz_y: torch.Tensor
    edges: torch.Tensor
    num_slabs: list[int]
    slab_width: list[int]

    @property
    def num_polygons(self) -> int:
        return self.bbox.shape[0]

    @classmethod
    def build(cls, polygon_edges: list[np.ndarray], dtype=torch.float64, device="cpu") -> "PolygonIndex":
        """From per-polygon (E, 2, 2) edge arrays (all rings of a polygon together)."""
        m = len(polygon_edges)
        all_edges, slabs, slab_sets, horiz, bboxes = [], [], [], [], []
        offset = 0
        for e in polygon_edges:
            e = np.asarray(e, dtype=np.float64).reshape(-1, 2, 2)
            ids = np.arange(offset, offset + len(e))
            offset += len(e)
            all_edges.append(e)
            if len(e) == 0:
                bboxes.append([np.inf, np.inf, -np.inf, -np.inf])
                slabs.append(np.zeros(0))
                slab_sets.append([])
                horiz.append((np.zeros(0, dtype=np.int64), np.zeros(0)))
                continue
            pts = e.reshape(-1, 2)
            bboxes.append([pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max()])
            lo = np.minimum(e[:, 0, 1], e[:, 1, 1])
            hi = np.maximum(e[:, 0, 1], e[:, 1, 1])
            ys = np.unique(pts[:, 1])
            slabs.append(ys)
            # edge j straddles slab i iff lo_j <= ys[i] and hi_j >= ys[i+1]
            sets = []
            order = np.argsort(lo, kind="stable")
            for i in range(len(ys) - 1):
                cand = order[: np.searchsorted(lo[order], ys[i], side="right")]
                sets.append(ids[cand[hi[cand] >= ys[i + 1]]])
            sets.append(np.zeros(0, dtype=np.int64))
            slab_sets.append(sets)
            h = np.nonzero(lo == hi)[0]
            h = h[np.argsort(lo[h], kind="stable")]
            horiz.append((ids[h], lo[h]))
        L = max(1, max(len(s) for s in slabs))
        S = max(1, max((len(x) for sets in slab_sets for x in sets), default=1))
        H = max(1, max(len(h[0]) for h in horiz))
        slab_y = np.full((m, L), np.inf)
        slab_e = np.full((m, L, S), -1, dtype=np.int64)
        horiz_e = np.full((m, H), -1, dtype=np.int64)
        horiz_y = np.full((m, H), np.inf)
        for j in range(m):
            slab_y[j, : len(slabs[j])] = slabs[j]
            for i, x in enumerate(slab_sets[j]):
                slab_e[j, i, : len(x)] = x
            horiz_e[j, : len(horiz[j][0])] = horiz[j][0]
            horiz_y[j, : len(horiz[j][0])] = horiz[j][1]
        edges = np.concatenate(all_edges) if offset else np.zeros((1, 2, 2))
        t = lambda a: torch.as_tensor(a, dtype=dtype, device=device)  # noqa: E731
        return cls(bbox=t(np.asarray(bboxes).reshape(m, 4)), slab_y=t(slab_y), slab_edges=torch.as_tensor(slab_e, device=device),
                   horiz_edges=torch.as_tensor(horiz_e, device=device), horiz_y=t(horiz_y), edges=t(edges),
                   num_slabs=[len(sl) for sl in slabs], slab_width=[max(1, max((len(x) for x in sets), default=1)) for sets in slab_sets])

    def contains(self, points: torch.Tensor, polygon_mask: torch.Tensor | None = None) -> torch.Tensor:
        """(Q, 2) points -> (Q, M) bool, strict interior (boundary points are outside).

        ``polygon_mask`` (M,) or (Q, M) restricts the test to some (point, polygon) pairs (the others come back False).
        """
        q, m = points.shape[0], self.num_polygons
        out = torch.zeros((q, m), dtype=torch.bool, device=points.device)
        if q == 0 or m == 0:
            return out
        px, py = points[:, 0], points[:, 1]
        bb = self.bbox
        inb = (px[:, None] >= bb[:, 0]) & (px[:, None] <= bb[:, 2]) & (py[:, None] >= bb[:, 1]) & (py[:, None] <= bb[:, 3])
        if polygon_mask is not None:
            inb &= polygon_mask[..., :m] if polygon_mask.ndim == 2 else polygon_mask[None, :m]
        qi, mi = torch.nonzero(inb, as_tuple=True)  # candidate pairs
        if len(qi) == 0:
            return out
        x, y = px[qi], py[qi]
        order = torch.argsort(mi, stable=True)
        counts = torch.bincount(mi, minlength=m).tolist()
        start = 0
        for j, c in enumerate(counts):  # per polygon: one binary search, then only its own slab width of edges
            if c == 0:
                continue
            sel = order[start : start + c]
            start += c
            xj, yj = x[sel], y[sel]
            L, S = self.num_slabs[j], self.slab_width[j]
            rows = self.slab_y[j, :L]
            sj = torch.searchsorted(rows, yj, right=True) - 1
            valid = (sj >= 0) & (sj < L)
            sc = sj.clamp(0, max(L - 1, 0))
            cur = self.slab_edges[j, sc, :S]
            cur = torch.where(valid[:, None], cur, torch.full_like(cur, -1))
            inside = self._crossings(cur, xj, yj) % 2 == 1
            on = self._on_edges(cur, xj, yj)
            # edges ending exactly at the point's y belong to the slab below: only for points at a vertex y
            pv = torch.nonzero(valid & (sj >= 1) & (rows[sc] == yj), as_tuple=True)[0]
            if len(pv):
                on[pv] = on[pv] | self._on_edges(self.slab_edges[j, sj[pv] - 1, :S], xj[pv], yj[pv])
            hy = self.horiz_y[j]
            lo = torch.searchsorted(hy, yj, right=False)
            hi = torch.searchsorted(hy, yj, right=True)
            ph = torch.nonzero(hi > lo, as_tuple=True)[0]
            if len(ph):
                on[ph] = on[ph] | self._on_edges(self.horiz_edges[j][None].expand(len(ph), -1), xj[ph], yj[ph])
            out[qi[sel], j] = inside & ~on
        return out

    def _gather(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        valid = ids >= 0
        e = self.edges[ids.clamp(min=0)]  # (P, S, 2, 2)
        return e[..., 0, :], e[..., 1, :], valid

    def _crossings(self, ids: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        a, b, valid = self._gather(ids)
        ay, by = a[..., 1], b[..., 1]
        yy, xx = y[:, None], x[:, None]
        straddle = (ay > yy) != (by > yy)
        dy = by - ay
        safe = torch.where(dy == 0, torch.ones_like(dy), dy)
        x_cross = (b[..., 0] - a[..., 0]) * (yy - ay) / safe + a[..., 0]
        return (straddle & (xx < x_cross) & valid).sum(-1)

    def _on_edges(self, ids: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        a, b, valid = self._gather(ids)
        xx, yy = x[:, None], y[:, None]
        cross = (b[..., 0] - a[..., 0]) * (yy - a[..., 1]) - (b[..., 1] - a[..., 1]) * (xx - a[..., 0])
        box = ((xx >= torch.minimum(a[..., 0], b[..., 0])) & (xx <= torch.maximum(a[..., 0], b[..., 0]))
               & (yy >= torch.minimum(a[..., 1], b[..., 1])) & (yy <= torch.maximum(a[..., 1], b[..., 1])))
        return ((cross == 0) & box & valid).any(-1)
