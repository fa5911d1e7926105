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
        global_y: (U,) sorted union of every polygon's vertex y. global_slab: (M, U) int32, the local slab of
            polygon m that contains global slab u (``global_y[u] <= y < global_y[u + 1]``), -1 below the polygon.
            One ``searchsorted`` of a query in ``global_y`` then finds its slab in every polygon at once, exactly
            (the local vertex y are a subset of the global ones).
    """

    bbox: torch.Tensor
    slab_y: torch.Tensor
    slab_edges: torch.Tensor
    horiz_edges: torch.Tensor
    horiz_y: torch.Tensor
    edges: torch.Tensor
    num_slabs: list[int]
    slab_width: list[int]
    global_y: torch.Tensor
    global_slab: torch.Tensor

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
        gy = np.unique(np.concatenate([sl for sl in slabs] + [np.zeros(0)]))
        gslab = np.full((m, max(1, len(gy))), -1, dtype=np.int32)
        for j in range(m):
            if len(slabs[j]):
                gslab[j, : len(gy)] = np.searchsorted(slabs[j], gy, side="right") - 1
        t = lambda a: torch.as_tensor(a, dtype=dtype, device=device)  # noqa: E731
        return cls(bbox=t(np.asarray(bboxes).reshape(m, 4)), slab_y=t(slab_y), slab_edges=torch.as_tensor(slab_e, device=device),
                   horiz_edges=torch.as_tensor(horiz_e, device=device), horiz_y=t(horiz_y), edges=t(edges),
                   num_slabs=[len(sl) for sl in slabs], slab_width=[max(1, max((len(x) for x in sets), default=1)) for sets in slab_sets],
                   global_y=t(gy if len(gy) else np.array([np.inf])), global_slab=torch.as_tensor(gslab, device=device))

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
        # the slab of every candidate pair: one search in the global y table, one gather of the local slab
        u = torch.searchsorted(self.global_y, py.contiguous(), right=True) - 1  # (Q,) global slab, -1 below all vertices
        uq = u[qi]
        sj = torch.where(uq >= 0, self.global_slab[mi, uq.clamp(min=0)].long(), torch.full_like(uq, -1))  # (P,)
        valid = sj >= 0
        sc = sj.clamp(min=0)
        cur = self.slab_edges[mi, sc]  # (P, S) edge ids, -1 padded
        cur = torch.where(valid[:, None], cur, torch.full_like(cur, -1))
        crossings, on = self._crossings_and_on(cur, x, y)
        inside = crossings % 2 == 1
        # a point at one of its polygon's vertex y: edges ending there belong to the slab below, and horizontal
        # edges at that y are in no slab; both are tested for incidence on this (rare) subset only
        pv = torch.nonzero(valid & (self.slab_y[mi, sc] == y), as_tuple=True)[0]
        if len(pv):
            below = self.slab_edges[mi[pv], (sj[pv] - 1).clamp(min=0)]
            below = torch.where((sj[pv] >= 1)[:, None], below, torch.full_like(below, -1))
            extra = self._on_edges(below, x[pv], y[pv]) | self._on_edges(self.horiz_edges[mi[pv]], x[pv], y[pv])
            on[pv] = on[pv] | extra
        out[qi, mi] = inside & ~on
        return out

    def _endpoints(self) -> tuple[torch.Tensor, ...]:
        """Edge endpoint coordinates as four contiguous (G + 1,) columns; the last row is a dummy for id -1."""
        cols = self.__dict__.get("_cols")
        if cols is None:
            e = torch.cat([self.edges.reshape(-1, 4), torch.zeros((1, 4), dtype=self.edges.dtype, device=self.edges.device)])
            cols = tuple(e[:, i].contiguous() for i in range(4))
            self.__dict__["_cols"] = cols
        return cols

    def _gather(self, ids: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """ax, ay, bx, by of edge ids (any shape, -1 = none) and their validity."""
        valid = ids >= 0
        flat = torch.where(valid, ids, torch.full_like(ids, self.edges.shape[0])).reshape(-1)
        ax, ay, bx, by = (torch.index_select(c, 0, flat).reshape(ids.shape) for c in self._endpoints())
        return ax, ay, bx, by, valid

    def _crossings_and_on(self, ids: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per point: the number of ray crossings to +x among ``ids`` (P, S) and whether it lies on one of them.

        Works on the (S, P) transpose: with the long axis innermost the elementwise kernels vectorise (an inner axis
        of a few edges made them ~4x slower).
        """
        ax, ay, bx, by, valid = self._gather(ids.t().contiguous())
        xx, yy = x[None], y[None]
        dx, dy = bx - ax, by - ay
        straddle = (ay > yy) != (by > yy)
        safe = torch.where(dy == 0, torch.ones_like(dy), dy)
        x_cross = dx * (yy - ay) / safe + ax
        crossings = (straddle & (xx < x_cross) & valid).sum(0)
        return crossings, self._incident(ax, ay, bx, by, valid, xx, yy, dx, dy)

    @staticmethod
    def _incident(ax, ay, bx, by, valid, xx, yy, dx=None, dy=None) -> torch.Tensor:
        dx = bx - ax if dx is None else dx
        dy = by - ay if dy is None else dy
        cross = dx * (yy - ay) - dy * (xx - ax)
        box = ((xx >= torch.minimum(ax, bx)) & (xx <= torch.maximum(ax, bx))
               & (yy >= torch.minimum(ay, by)) & (yy <= torch.maximum(ay, by)))
        return ((cross == 0) & box & valid).any(0)

    def _on_edges(self, ids: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Whether each point lies on one of its edges ``ids`` (P, S)."""
        ax, ay, bx, by, valid = self._gather(ids.t().contiguous())
        return self._incident(ax, ay, bx, by, valid, x[None], y[None])
