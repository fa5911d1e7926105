"""Exact, fast point-in-polygon for many points against a scene's drivable-area polygons.

The crossing-number test only needs the edges whose y-range straddles the query's y. Sorting each polygon's vertex
y-values into slabs, the set of straddling edges is constant inside a slab, so a query needs one ``searchsorted``
and a handful of edges instead of all of them. Points outside a polygon's bounding box are rejected first.
Boundary points are outside (shapely ``contains``): edges of the slabs above and below and horizontal edges at the
query's y are tested for incidence.

For many queries (a batch of proposals) a :class:`CellGrid` answers most of them without the slab test: a uniform
grid over the polygons is classified once per scene, per (cell, polygon), as inside, outside or boundary (an edge
passes within ``GRID_MARGIN`` of the cell). Every point of an inside / outside cell is at least that far from every
edge, where the float crossing-number test is provably right, so it gets its cell's answer. A boundary (cell,
polygon) pair is classified once more on its 2 x 2 quadrants the same way; only points in boundary quadrants go
through the slab test (about half as many as boundary cells held). Both paths give the same bits. Per polygon set,
the grid also keeps what each quadrant decides alone (some polygon holds all of it; the at most two that do), and a
:class:`GridBatch` answers the points of many scenes and sets in one pass, with one exact test for all of them.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
import torch

from prodrive.scoring.sparse import flat_nonzero, nonzero

GRID_MARGIN = (
    1e-6  # [m] a cell is "pure" only if every edge stays this far from it (float error is ~1e-9 m at UTM scale)
)
GRID_CELL = 0.5  # [m] cell side
GRID_RADIUS = 64.0  # [m] half-side of the grid's window around the ego (points outside it take the slab test)
GRID_BUILD_QUERIES = 60_000  # queries an index must have answered (all calls) before its grid is built (~45 ms dense)


@dataclass
class CellGrid:
    """A uniform grid of (cell, polygon) classes over a square window of the map.

    Attributes:
        origin: (2,) lower-left corner [m]. cell: side [m]. nx, ny: cells along x and y (cell id ix * ny + iy).
        start: (nx * ny + 1,) int32 offsets into ``polys`` / ``quadrant_state`` (compressed rows: cells list only the
            polygons they are inside of or on the boundary of). polys: (E,) int16 polygon ids. quadrant_state: (E, 4)
            int8, the class of each quadrant of the entry's cell (index 2 * qx + qy, qx / qy = 0 for the lower half):
            0 outside, 1 inside, 2 boundary (the exact test decides); all 1 for an inside entry.
    """

    origin: torch.Tensor
    cell: float
    nx: int
    ny: int
    start: torch.Tensor
    polys: torch.Tensor
    quadrant_state: torch.Tensor
    _subsets: dict = field(default_factory=dict, repr=False, compare=False)

    def subset(self, keep: torch.Tensor) -> "CellGrid":
        """The grid restricted to the polygons ``keep`` (M,) bool (cached per mask): the entries of the others are
        dropped once, not filtered on every lookup."""
        key = keep.cpu().numpy().tobytes()
        sub = self._subsets.get(key)
        if sub is None:
            take = keep[self.polys.long()]  # (E,)
            owner = torch.repeat_interleave(
                torch.arange(len(self.start) - 1, device=take.device), (self.start[1:] - self.start[:-1]).long()
            )
            start = torch.zeros_like(self.start)
            start[1:] = torch.cumsum(torch.bincount(owner[take], minlength=len(self.start) - 1), 0)
            sub = self._subsets[key] = CellGrid(
                self.origin, self.cell, self.nx, self.ny, start, self.polys[take], self.quadrant_state[take]
            )
        return sub

    def _quadrant_entries(self, keep: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The entries of the polygons ``keep`` per quadrant: quadrant id, polygon id and state, (4 E,) each."""
        sub = self.subset(keep)
        owner = torch.repeat_interleave(
            torch.arange(len(sub.start) - 1, device=keep.device), (sub.start[1:] - sub.start[:-1]).long()
        )  # (E,) cell of each entry
        ix, iy = torch.div(owner, self.ny, rounding_mode="floor"), owner % self.ny
        qx, qy = torch.tensor([0, 0, 1, 1], device=keep.device), torch.tensor([0, 1, 0, 1], device=keep.device)
        key = (2 * ix[:, None] + qx) * (2 * self.ny) + 2 * iy[:, None] + qy  # (E, 4), state index 2 * qx + qy
        poly = sub.polys.long()[:, None].expand(-1, 4)
        return key.reshape(-1), poly.reshape(-1), sub.quadrant_state.reshape(-1)

    def any_table(self, keep: torch.Tensor) -> torch.Tensor:
        """(4 nx ny + 1,) int8 per quadrant, for the polygons ``keep`` (M,) bool (cached per mask): 1 where one of
        them holds the whole quadrant, 0 where none comes near it, 2 otherwise (the exact test decides); the last
        entry, 3, is outside the window."""
        key = b"any" + keep.cpu().numpy().tobytes()
        table = self._subsets.get(key)
        if table is None:
            qk, _, state = self._quadrant_entries(keep)
            table = torch.zeros(4 * self.nx * self.ny + 1, dtype=torch.int8, device=keep.device)
            table[qk[state == 2]] = 2
            table[qk[state == 1]] = 1  # a polygon holding the quadrant decides "any", whatever the others' edges
            table[-1] = 3
            self._subsets[key] = table
        return table

    def sole_table(self, keep: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Two (4 nx ny + 1,) int8 per quadrant (int16 for more than 127 polygons), for the polygons ``keep`` (M,)
        bool (cached per mask): the polygons that hold the whole quadrant (-1 padded) where they are at most two and
        no other polygon's edge comes near it; the first is -2 elsewhere (the entries and the exact test decide) and
        -3 at the last entry, outside the window."""
        key = b"sole" + keep.cpu().numpy().tobytes()
        table = self._subsets.get(key)
        if table is None:
            n_q = 4 * self.nx * self.ny
            qk, poly, state = self._quadrant_entries(keep)
            ins = state == 1
            count = torch.bincount(qk[ins], minlength=n_q)
            lo = torch.full((n_q,), 1 << 15, dtype=torch.long, device=keep.device)
            lo = lo.scatter_reduce(0, qk[ins], poly[ins], reduce="amin")
            hi = torch.full((n_q,), -1, dtype=torch.long, device=keep.device)
            hi = hi.scatter_reduce(0, qk[ins], poly[ins], reduce="amax")
            undecided = torch.zeros(n_q, dtype=torch.bool, device=keep.device)
            undecided[qk[state == 2]] = True
            undecided |= count > 2
            first = torch.where(undecided, -2, torch.where(count >= 1, lo, -1))
            second = torch.where(~undecided & (count == 2), hi, -1)
            outside = torch.tensor([-3], device=keep.device)
            dtype = torch.int8 if len(keep) <= 127 else torch.int16  # polygon ids and the codes -1 .. -3
            table = self._subsets[key] = (
                torch.cat([first, outside]).to(dtype),
                torch.cat([second, outside * 0 - 1]).to(dtype),
            )
        return table


def _gather_rows(tables: list[torch.Tensor], keys: torch.Tensor) -> torch.Tensor:
    """Scene b's ``keys[b]`` looked up in ``tables[b]``, flattened to (B * Q,) (int8 and int16 tables: int16)."""
    dtype = torch.int16 if len({t.dtype for t in tables}) > 1 else tables[0].dtype
    if len(tables) == 1:
        return tables[0].index_select(0, keys[0])
    return torch.stack([t.index_select(0, k).to(dtype) for t, k in zip(tables, keys)]).view(-1)


def _cat(tensors: list[torch.Tensor]) -> torch.Tensor:
    """``torch.cat`` that hands a single tensor back as it is (no copy)."""
    return tensors[0] if len(tensors) == 1 else torch.cat(tensors)


class GridBatch:
    """The cell grids of B scenes' polygon indices side by side, with the per-quadrant tables of J polygon sets per
    scene (:meth:`CellGrid.any_table` for an "any" set, :meth:`CellGrid.sole_table` otherwise; gathered from each
    scene's grid, not copied), so that one pass of tensor ops answers the points of every scene, and the exact slab
    test of the undecided quadrants' entries and of the points outside a window is one call through
    :meth:`PolygonIndex.stack` of the scenes' indices.

    Args:
        indices: B :class:`PolygonIndex`. centers: their grid windows (:meth:`PolygonIndex.grid`).
        masks: (B, J, M) bool, the polygons of each set in each scene (M >= every scene's polygon count).
        any_sets: J flags, whether set j answers "some polygon holds the point" or lists the polygons that do.
    """

    def __init__(self, indices: list, centers: list, masks: torch.Tensor, any_sets: tuple[bool, ...]):
        grids = [idx.grid(c) for idx, c in zip(indices, centers)]
        dev = masks.device
        self.indices, self.any_sets = indices, any_sets
        self.masks = masks
        col = lambda v: torch.tensor(v, dtype=torch.long, device=dev)[:, None]  # noqa: E731  (B, 1)
        self.origin = torch.stack([g.origin for g in grids])  # (B, 2)
        self.half = 0.5 * grids[0].cell
        self.nx2, self.ny2 = col([2 * g.nx for g in grids]), col([2 * g.ny for g in grids])
        self.sentinel = col([4 * g.nx * g.ny for g in grids])  # each scene's tables end in "outside the window"
        # per set, every scene's table (kept where the grid keeps it: gathered per scene, not copied per batch)
        self.tables = [
            [
                g.any_table(masks[i, j, : idx.num_polygons]) if any_ else g.sole_table(masks[i, j, : idx.num_polygons])
                for i, (g, idx) in enumerate(zip(grids, indices))
            ]
            for j, any_ in enumerate(any_sets)
        ]
        # the cells' entries of every scene, one table: cell id = cell_base[scene] + ix * ny + iy
        counts = [int(g.start[-1]) for g in grids]
        e_base = np.cumsum([0] + counts)
        self.start = _cat(
            [g.start[:-1] + int(e) for g, e in zip(grids, e_base[:-1])]
            + [torch.tensor([e_base[-1]], dtype=torch.int32, device=dev)]
        )  # int32 offsets
        self.cell_base = col(np.cumsum([0] + [g.nx * g.ny for g in grids])[:-1])[:, 0]
        self.nx, self.ny = col([g.nx for g in grids])[:, 0], col([g.ny for g in grids])[:, 0]
        self.polys = _cat([g.polys for g in grids])  # int16, scene-local ids
        self.quadrant_state = _cat([g.quadrant_state for g in grids]).view(-1)
        # every scene's polygons in one index for the exact test: scene b's polygon m is poly_base[b] + m
        self.stacked = PolygonIndex.stack(indices)
        self.poly_base = torch.tensor(np.cumsum([0] + [i.num_polygons for i in indices])[:-1], device=dev)
        self.stacked_masks = torch.cat([masks[i, :, : idx.num_polygons] for i, idx in enumerate(indices)], 1)

    def answer(self, points: torch.Tensor, rows: list) -> list:
        """Every set's answer for the points of B scenes.

        Args:
            points: (B, Q, 2), scene b's against scene b's polygons. rows: J (Q_j,) long column indices of the points
                set j asks about (or None for all).

        Returns:
            per set, "any": (B, Q_j) bool; otherwise the hits as (scene, point, polygon) (H,) long each, the point
            indexing the set's rows and the polygon the scene's own ids; in no particular order.
        """
        b, q = points.shape[:2]
        # quadrant indices (B, Q); a point's cell is their half (dividing by a power of two is exact, so the grid's
        # build and this lookup place every point alike)
        sx = torch.floor((points[..., 0] - self.origin[:, :1]) / self.half).long()
        sy = torch.floor((points[..., 1] - self.origin[:, 1:]) / self.half).long()
        ok = (sx >= 0) & (sx < self.nx2) & (sy >= 0) & (sy < self.ny2)
        key = torch.where(ok, sx * self.ny2 + sy, self.sentinel)  # (B, Q) into each scene's tables
        out, open_sets = [], []  # per set: its open (undecided or outside) points as flat (scene * Q_j + row) indices
        for j, (cols, any_) in enumerate(zip(rows, self.any_sets)):
            kj = key if cols is None else key.index_select(1, cols)  # (B, Q_j)
            qj = q if cols is None else len(cols)
            if any_:
                state = _gather_rows(self.tables[j], kj)  # (B * Q_j,)
                out.append((state == 1).view(b, qj))
                open_ = flat_nonzero(state >= 2)
                outside = state.index_select(0, open_) == 3
            else:
                first, second = (_gather_rows([t[c] for t in self.tables[j]], kj) for c in (0, 1))
                q1, q2 = flat_nonzero(first >= 0), flat_nonzero(second >= 0)
                hits = [(q1, first.index_select(0, q1).long()), (q2, second.index_select(0, q2).long())]
                out.append(hits)
                open_ = flat_nonzero(first <= -2)
                outside = first.index_select(0, open_) == -3
            open_sets.append((open_, outside, qj, cols))
        # the undecided points: their cells' entries of their own set's polygons; the points outside their window:
        # every polygon of their scene and set whose box holds the point; then one exact test for all
        cand = []  # (set, flat point, scene, scene's polygon id, (x, y)) of the exact test
        for j, (open_, outside, qj, cols) in enumerate(open_sets):
            und = open_[~outside]
            scene = torch.div(und, qj, rounding_mode="floor")
            col_ = und - scene * qj if cols is None else cols.index_select(0, und - scene * qj)
            px, py = sx[scene, col_], sy[scene, col_]
            ix, iy = torch.div(px, 2, rounding_mode="floor"), torch.div(py, 2, rounding_mode="floor")
            cell = self.cell_base[scene] + ix * self.ny[scene] + iy
            lo = self.start.index_select(0, cell).long()
            n = self.start.index_select(0, cell + 1).long() - lo
            pi = torch.repeat_interleave(torch.arange(len(und), device=und.device), n)
            e = lo[pi] + torch.arange(len(pi), device=und.device) - (torch.cumsum(n, 0) - n)[pi]
            quad = ((px - 2 * ix) * 2 + (py - 2 * iy)).index_select(0, pi)
            state = self.quadrant_state.index_select(0, e * 4 + quad)
            poly = self.polys.index_select(0, e).long()
            keep = flat_nonzero(self.masks[scene[pi], j, poly] & (state != 0))
            pi, poly, state = pi[keep], poly[keep], state[keep]
            if not self.any_sets[j]:  # whole-quadrant entries are hits (an "any" set has none: its table said 1)
                inside = state == 1
                out[j].append((und[pi[inside]], poly[inside]))
                pi, poly = pi[~inside], poly[~inside]
            cand.append((torch.full_like(pi, j), und[pi], scene[pi], poly, points[scene[pi], col_[pi]]))
            rest = open_[outside]
            if len(rest):
                scene = torch.div(rest, qj, rounding_mode="floor")
                col_ = rest - scene * qj if cols is None else cols.index_select(0, rest - scene * qj)
                xy = points[scene, col_]  # (R, 2)
                bb = self.stacked.bbox
                inb = (
                    (xy[:, :1] >= bb[:, 0])
                    & (xy[:, :1] <= bb[:, 2])
                    & (xy[:, 1:] >= bb[:, 1])
                    & (xy[:, 1:] <= bb[:, 3])
                )
                inb &= self.stacked_masks[j][None]
                if self.stacked.polygon_scene is not None:  # only the point's own scene's polygons
                    inb &= self.stacked.polygon_scene[None] == scene[:, None]
                rq, rm = nonzero(inb)
                cand.append((torch.full_like(rq, j), rest[rq], scene[rq], rm - self.poly_base[scene[rq]], xy[rq]))
        cj, cp, cs, cm, cxy = (torch.cat(c) for c in zip(*cand))
        hit = self.stacked._exact_pairs(cxy[:, 0].contiguous(), cxy[:, 1].contiguous(), self.poly_base[cs] + cm)
        cj, cp, cm = cj[hit], cp[hit], cm[hit]
        results = []
        for j, any_ in enumerate(self.any_sets):
            mine = flat_nonzero(cj == j)
            qj = open_sets[j][2]
            if any_:
                res = out[j].view(-1)
                res[cp.index_select(0, mine)] = True
                results.append(out[j])
            else:
                flat = torch.cat([p for p, _ in out[j]] + [cp.index_select(0, mine)])
                poly = torch.cat([pl for _, pl in out[j]] + [cm.index_select(0, mine)])
                scene = torch.div(flat, qj, rounding_mode="floor")
                results.append((scene, flat - scene * qj, poly))
        return results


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
        edge_owner: (G,) the polygon of each edge.
        polygon_scene: (M,) long, the scene of each polygon in a :meth:`stack` of B scenes' indices (whose
            ``global_y`` is then (B, U), one +inf-padded row per scene); None for one scene's index.
    """

    bbox: torch.Tensor
    slab_y: torch.Tensor
    slab_edges: torch.Tensor
    horiz_edges: torch.Tensor
    horiz_y: torch.Tensor
    edges: torch.Tensor
    global_y: torch.Tensor
    global_slab: torch.Tensor
    edge_owner: torch.Tensor
    polygon_scene: torch.Tensor | None = None

    @property
    def num_polygons(self) -> int:
        return self.bbox.shape[0]

    @classmethod
    def stack(cls, indices: list["PolygonIndex"]) -> "PolygonIndex":
        """The indices of B scenes as one index of all their polygons (scene b's polygon m is ``base[b] + m``, base
        the cumulative polygon counts), for exact tests of many scenes' points in one pass; the slab search stays
        per scene (:attr:`polygon_scene`). A single index is returned as it is."""
        if len(indices) == 1:
            return indices[0]
        dev = indices[0].bbox.device
        n_l = max(i.slab_y.shape[1] for i in indices)
        n_s = max(i.slab_edges.shape[2] for i in indices)
        n_h = max(i.horiz_edges.shape[1] for i in indices)
        n_u = max(i.global_y.shape[0] for i in indices)
        counts = [len(i.edge_owner) for i in indices]
        e_base = np.cumsum([0] + counts)[:-1]
        m_base = np.cumsum([0] + [i.num_polygons for i in indices])[:-1]

        def pad(t: torch.Tensor, shape: tuple, fill) -> torch.Tensor:
            out = torch.full(shape, fill, dtype=t.dtype, device=dev)
            out[tuple(slice(0, d) for d in t.shape)] = t
            return out

        def ids(t: torch.Tensor, base: int) -> torch.Tensor:  # edge ids into the stacked edges, -1 kept
            return torch.where(t >= 0, t + base, t)

        return cls(
            bbox=torch.cat([i.bbox for i in indices]),
            slab_y=torch.cat([pad(i.slab_y, (i.num_polygons, n_l), torch.inf) for i in indices]),
            slab_edges=torch.cat(
                [pad(ids(i.slab_edges, int(e)), (i.num_polygons, n_l, n_s), -1) for i, e in zip(indices, e_base)]
            ),
            horiz_edges=torch.cat(
                [pad(ids(i.horiz_edges, int(e)), (i.num_polygons, n_h), -1) for i, e in zip(indices, e_base)]
            ),
            horiz_y=torch.cat([pad(i.horiz_y, (i.num_polygons, n_h), torch.inf) for i in indices]),
            edges=torch.cat([i.edges[:c] for i, c in zip(indices, counts)]),
            global_y=torch.stack([pad(i.global_y, (n_u,), torch.inf) for i in indices]),
            global_slab=torch.cat([pad(i.global_slab, (i.num_polygons, n_u), -1) for i in indices]),
            edge_owner=torch.cat([i.edge_owner + int(m) for i, m in zip(indices, m_base)]),
            polygon_scene=torch.repeat_interleave(
                torch.arange(len(indices), device=dev), torch.tensor([i.num_polygons for i in indices], device=dev)
            ),
        )

    @classmethod
    def build(cls, polygon_edges: list[np.ndarray], dtype=torch.float64, device="cpu") -> "PolygonIndex":
        """From per-polygon (E, 2, 2) edge arrays (all rings of a polygon together)."""
        m = len(polygon_edges)
        all_edges, slabs, slab_sets, horiz, bboxes = [], [], [], [], []
        offset = 0
        for e in polygon_edges:
            e = np.asarray(e, dtype=np.float64).reshape(-1, 2, 2)
            all_edges.append(e)
            bbox, ys, (rows, pos, cols, counts), (h, h_y) = _polygon_slabs(e)
            bboxes.append(bbox)
            slabs.append(ys)
            slab_sets.append((rows, pos, offset + cols, counts))
            horiz.append((offset + h, h_y))
            offset += len(e)
        L = max(1, max((len(s) for s in slabs), default=1))  # a map with no polygon gives an empty index
        S = max(1, max((int(c.max()) if len(c) else 0 for *_, c in slab_sets), default=1))
        H = max(1, max((len(h[0]) for h in horiz), default=1))
        slab_y = np.full((m, L), np.inf)
        slab_e = np.full((m, L, S), -1, dtype=np.int64)
        horiz_e = np.full((m, H), -1, dtype=np.int64)
        horiz_y = np.full((m, H), np.inf)
        for j in range(m):
            slab_y[j, : len(slabs[j])] = slabs[j]
            rows, pos, eids, _ = slab_sets[j]
            slab_e[j, rows, pos] = eids
            horiz_e[j, : len(horiz[j][0])] = horiz[j][0]
            horiz_y[j, : len(horiz[j][0])] = horiz[j][1]
        edges = np.concatenate(all_edges) if offset else np.zeros((1, 2, 2))
        gy = np.unique(np.concatenate([sl for sl in slabs] + [np.zeros(0)]))
        gslab = np.full((m, max(1, len(gy))), -1, dtype=np.int32)
        if len(gy):
            # the local vertex y are a subset of the global ones, so polygon j's slab of global slab u is the count of
            # its vertex y <= global_y[u], minus one: a cumulative sum of where its y sit in the global table
            mark = np.zeros((m, len(gy)), dtype=np.int32)
            finite = np.isfinite(slab_y)
            mark[np.nonzero(finite)[0], np.searchsorted(gy, slab_y[finite])] = 1
            gslab = np.cumsum(mark, axis=1, dtype=np.int32) - 1
        t = lambda a: torch.as_tensor(a, dtype=dtype, device=device)  # noqa: E731
        return cls(
            bbox=t(np.asarray(bboxes).reshape(m, 4)),
            slab_y=t(slab_y),
            slab_edges=torch.as_tensor(slab_e, device=device),
            horiz_edges=torch.as_tensor(horiz_e, device=device),
            horiz_y=t(horiz_y),
            edges=t(edges),
            global_y=t(gy if len(gy) else np.array([np.inf])),
            global_slab=torch.as_tensor(gslab, device=device),
            edge_owner=torch.as_tensor(
                np.repeat(np.arange(m), [len(np.asarray(e).reshape(-1, 2, 2)) for e in polygon_edges]),
                dtype=torch.long,
                device=device,
            ),
        )

    def grid(self, center: tuple[float, float]) -> CellGrid:
        """The (cached) :class:`CellGrid` of the window of half-side ``GRID_RADIUS`` around ``center`` (first call)."""
        grid = self.__dict__.get("_grid")
        if grid is None:
            grid = self.__dict__["_grid"] = self._build_grid(np.asarray(center, dtype=np.float64))
        return grid

    def _build_grid(self, center: np.ndarray) -> CellGrid:
        dev, dtype = self.bbox.device, self.bbox.dtype
        m = self.num_polygons
        bbox = self.bbox.cpu().numpy()
        finite = np.isfinite(bbox).all(1)
        side = GRID_CELL
        lo = np.maximum(bbox[finite, :2].min(0), center - GRID_RADIUS) if finite.any() else center
        hi = np.minimum(bbox[finite, 2:].max(0), center + GRID_RADIUS) if finite.any() else center
        hi = np.maximum(hi, lo)
        origin = lo - side
        nx, ny = (int(v) for v in np.floor((hi - origin) / side).astype(int) + 2)
        # boundary (cell, polygon) pairs
        e, own = self.edges.cpu().numpy()[: len(self.edge_owner)], self.edge_owner.cpu().numpy()
        boundary = _touched_cells(e, own, origin, side, nx, ny, m)
        quadrant_state = self._quadrant_states(boundary, origin, side, nx, ny, m, e, own)
        # every other cell inside a polygon's box: runs of such cells along a column hold no edge, so one centre test
        # (exact slab test) classifies a whole run
        cand = []
        for j in np.nonzero(finite)[0]:
            i0 = np.clip(np.floor((bbox[j, :2] - origin) / side).astype(int), 0, [nx - 1, ny - 1])
            i1 = np.clip(np.floor((bbox[j, 2:] - origin) / side).astype(int), 0, [nx - 1, ny - 1])
            if (i1 < i0).any():
                continue
            gx, gy = np.meshgrid(np.arange(i0[0], i1[0] + 1), np.arange(i0[1], i1[1] + 1), indexing="ij")
            cand.append(((gx * ny + gy).ravel() * m + j))
        cand = np.concatenate(cand) if cand else np.zeros(0, dtype=np.int64)
        cand = cand[~np.isin(cand, boundary)]  # (cell, polygon) keys
        cell, poly = cand // m, cand % m
        order = np.lexsort((cell, poly))  # by polygon, then cell: a polygon's column is consecutive cell ids
        cell, poly = cell[order], poly[order]
        run_start = np.ones(len(cell), dtype=bool)
        run_start[1:] = (cell[1:] != cell[:-1] + 1) | (poly[1:] != poly[:-1]) | (cell[1:] % ny == 0)
        run = np.cumsum(run_start) - 1
        heads = np.nonzero(run_start)[0]
        centre = origin + (np.stack([cell[heads] // ny, cell[heads] % ny], 1) + 0.5) * side
        t = lambda v: torch.as_tensor(v, dtype=dtype, device=dev)  # noqa: E731
        head_in = (
            self._exact_pairs(t(centre[:, 0]), t(centre[:, 1]), torch.as_tensor(poly[heads], device=dev)).cpu().numpy()
        )
        inside = head_in[run]
        near = (quadrant_state != 0).any(1)  # a boundary entry whose quadrants are all outside is no entry
        boundary, quadrant_state = boundary[near], quadrant_state[near]
        cells = np.concatenate([boundary // m, cell[inside]])
        polys = np.concatenate([boundary % m, poly[inside]])
        quadrant_state = np.concatenate([quadrant_state, np.ones((int(inside.sum()), 4), dtype=np.int8)])
        order = np.argsort(cells, kind="stable")
        count = np.bincount(cells, minlength=nx * ny)
        start = np.zeros(nx * ny + 1, dtype=np.int32)
        start[1:] = np.cumsum(count)
        return CellGrid(
            origin=t(origin),
            cell=side,
            nx=nx,
            ny=ny,
            start=torch.as_tensor(start, device=dev),
            polys=torch.as_tensor(polys[order].astype(np.int16), device=dev),
            quadrant_state=torch.as_tensor(quadrant_state[order], device=dev),
        )

    def _quadrant_states(
        self,
        boundary: np.ndarray,
        origin: np.ndarray,
        side: float,
        nx: int,
        ny: int,
        m: int,
        e: np.ndarray,
        own: np.ndarray,
    ) -> np.ndarray:
        """(NB, 4) int8 class of every quadrant of the NB boundary (cell, polygon) keys ``cell * m + polygon``: 2 where
        an edge of the polygon passes within ``GRID_MARGIN`` (edges cut into pieces no longer than a quadrant), else
        the exact test of the quadrant's centre (1 inside, 0 outside), which holds for its every point."""
        dev, dtype = self.bbox.device, self.bbox.dtype
        half, qy = 0.5 * side, 2 * ny  # quadrant side, quadrants per grid column
        cell, poly = boundary // m, boundary % m
        # the quadrants' keys (quadrant id * m + polygon), quadrant id = (2 ix + dx) * 2 ny + 2 iy + dy
        dx, dy = np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])
        qx, qyy = 2 * (cell // ny)[:, None] + dx, 2 * (cell % ny)[:, None] + dy  # (NB, 4)
        keys = (qx * qy + qyy) * m + poly[:, None]
        # quadrants an edge piece touches, only for the polygons and cells at hand
        sel = np.isin(own, np.unique(poly))
        touched = _touched_cells(e[sel], own[sel], origin, half, 2 * nx, qy, m)
        state = np.where(np.isin(keys, touched), 2, 0).astype(np.int8)
        pure = np.nonzero(state.reshape(-1) == 0)[0]
        if len(pure):
            centre = origin + (np.stack([qx.reshape(-1)[pure], qyy.reshape(-1)[pure]], 1) + 0.5) * half
            t = lambda v: torch.as_tensor(v, dtype=dtype, device=dev)  # noqa: E731
            mi = torch.as_tensor(np.repeat(poly, 4)[pure], device=dev)
            state.reshape(-1)[pure] = self._exact_pairs(t(centre[:, 0]), t(centre[:, 1]), mi).cpu().numpy()
        return state

    def contains(
        self,
        points: torch.Tensor,
        polygon_mask: torch.Tensor | None = None,
        group_mask: torch.Tensor | None = None,
        use_grid: bool | None = None,
        grid_center: tuple[float, float] | None = None,
    ) -> torch.Tensor:
        """(Q, 2) points -> (Q, M) bool, strict interior (boundary points are outside); :meth:`contains_pairs`
        densified.
        """
        out = torch.zeros((points.shape[0], self.num_polygons), dtype=torch.bool, device=points.device)
        qi, mi = self.contains_pairs(points, polygon_mask, group_mask, use_grid, grid_center)
        out[qi, mi] = True
        return out

    def uses_grid(self, queries: int, use_grid: bool | None = None) -> bool:
        """Count ``queries`` more points asked of the index and say whether its :class:`CellGrid` answers them: once
        it exists, or once the index has been asked ``GRID_BUILD_QUERIES`` points in all (one big call or several, so
        one-off calls never pay for the build); ``use_grid`` forces the answer (and is not counted). Results never
        depend on it."""
        if use_grid is None:
            self.__dict__["_queries"] = self.__dict__.get("_queries", 0) + queries
            use_grid = "_grid" in self.__dict__ or self.__dict__["_queries"] >= GRID_BUILD_QUERIES
        return use_grid

    def contains_pairs(
        self,
        points: torch.Tensor,
        polygon_mask: torch.Tensor | None = None,
        group_mask: torch.Tensor | None = None,
        use_grid: bool | None = None,
        grid_center: tuple[float, float] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The (point, polygon) pairs with the point strictly inside (boundary points are outside), as (P,) indices.

        ``polygon_mask`` (M,) or (Q, M) restricts the test to some (point, polygon) pairs (the others are never hits);
        ``group_mask`` (G, M) does so for points that come in groups of G (point q uses row q % G). With ``grid_center``
        (where the queries concentrate, e.g. the ego), the :class:`CellGrid` of that window answers when
        :meth:`uses_grid` says so (not for a per-point (Q, M) mask); the answer is the same. The pairs come in no
        particular order.
        """
        q, m = points.shape[0], self.num_polygons
        none = torch.zeros(0, dtype=torch.long, device=points.device)
        if q == 0 or m == 0:
            return none, none
        grid = self.uses_grid(q, use_grid) and grid_center is not None
        if not grid or (polygon_mask is not None and polygon_mask.ndim == 2):
            qi, mi = self._box_candidates(points, polygon_mask, group_mask)
            hit = self._exact_pairs(points[qi, 0], points[qi, 1], mi)
            return qi[hit], mi[hit]
        keep = torch.ones(m, dtype=torch.bool, device=points.device) if polygon_mask is None else polygon_mask[:m]
        if group_mask is None:
            return self.contains_many(points, [(None, keep, False)], grid_center=grid_center)[0]
        # one query per distinct row of the group mask (its points, its polygons)
        g = group_mask.shape[0]
        rows: dict[bytes, list[int]] = {}
        for r in range(g):
            rows.setdefault((group_mask[r, :m] & keep).cpu().numpy().tobytes(), []).append(r)
        dev = points.device
        ids = [
            (torch.arange(0, q, g, device=dev)[:, None] + torch.tensor(slots, device=dev)).reshape(-1)
            for slots in rows.values()
        ]  # the points of each row set
        found = self.contains_many(
            points, [(i, group_mask[slots[0], :m] & keep, False) for i, slots in zip(ids, rows.values())], grid_center
        )
        return torch.cat([i[qi] for i, (qi, _) in zip(ids, found)]), torch.cat([mi for _, mi in found])

    def _box_candidates(
        self, points: torch.Tensor, polygon_mask: torch.Tensor | None = None, group_mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The (point, polygon) pairs of the masks whose polygon's bounding box holds the point, (P,) each."""
        q, m = points.shape[0], self.num_polygons
        px, py, bb = points[:, 0], points[:, 1], self.bbox
        inb = (
            (px[:, None] >= bb[:, 0])
            & (px[:, None] <= bb[:, 2])
            & (py[:, None] >= bb[:, 1])
            & (py[:, None] <= bb[:, 3])
        )
        if polygon_mask is not None:
            inb &= polygon_mask[..., :m] if polygon_mask.ndim == 2 else polygon_mask[None, :m]
        if group_mask is not None:
            inb &= group_mask[:, :m].repeat(q // group_mask.shape[0], 1)
        return nonzero(inb)

    def contains_any(
        self,
        points: torch.Tensor,
        polygon_mask: torch.Tensor,
        use_grid: bool | None = None,
        grid_center: tuple[float, float] | None = None,
    ) -> torch.Tensor:
        """(Q, 2) points -> (Q,) bool: whether any of the polygons ``polygon_mask`` (M,) holds the point strictly
        inside (:meth:`contains_pairs` reduced; through the grid a quadrant one polygon holds whole decides alone)."""
        if points.shape[0] and self.num_polygons and self.uses_grid(points.shape[0], use_grid) and grid_center:
            return self.contains_many(points, [(None, polygon_mask, True)], grid_center=grid_center)[0]
        out = torch.zeros(points.shape[0], dtype=torch.bool, device=points.device)
        out[self.contains_pairs(points, polygon_mask, use_grid=False)[0]] = True
        return out

    def contains_many(self, points: torch.Tensor, queries: list, grid_center: tuple[float, float]) -> list:
        """Several sets of points against several sets of polygons through the grid (:class:`GridBatch` of this one
        index, kept per polygon sets), with one exact test for all.

        Args:
            points: (Q, 2); their quadrants are found once for all queries.
            queries: (rows, polygon mask (M,) bool, any) triples: the query's points are ``points[rows]`` ((Q_j,)
                long indices, or None for all).
            grid_center: the window of the :class:`CellGrid` (built if it is not).

        Returns:
            per query, ``any``: (Q_j,) bool, whether one of its polygons holds the point strictly inside; otherwise the
            (point, polygon) hits as in :meth:`contains_pairs` (point indices into the query's rows), in no order.
        """
        m = self.num_polygons
        masks = torch.stack([mask[:m] for _, mask, _ in queries])  # (J, M)
        kinds = tuple(bool(any_) for _, _, any_ in queries)
        cache = self.__dict__.setdefault("_grid_batches", {})
        key = (masks.cpu().numpy().tobytes(), kinds)
        if key not in cache:
            cache[key] = GridBatch([self], [grid_center], masks[None], kinds)
        found = cache[key].answer(points[None], [rows for rows, _, _ in queries])
        return [f[0] if any_ else (f[1], f[2]) for f, any_ in zip(found, kinds)]

    def _exact_pairs(self, x: torch.Tensor, y: torch.Tensor, mi: torch.Tensor) -> torch.Tensor:
        """Strict interior of point (x[p], y[p]) in polygon mi[p], for P (point, polygon) pairs: (P,) bool."""
        if len(mi) == 0:
            return torch.zeros(0, dtype=torch.bool, device=x.device)
        bb = self.bbox[mi]
        inb = (x >= bb[:, 0]) & (x <= bb[:, 2]) & (y >= bb[:, 1]) & (y <= bb[:, 3])
        # the slab of every pair: one search in the global y table, one gather of the local slab
        uq = self._global_slab_of(y.contiguous(), mi)  # (P,) global slab, -1 below all vertices
        sj = torch.where(uq >= 0, self.global_slab[mi, uq.clamp(min=0)].long(), torch.full_like(uq, -1))  # (P,)
        valid = (sj >= 0) & inb
        sc = sj.clamp(min=0)
        cur = self.slab_edges[mi, sc]  # (P, S) edge ids, -1 padded
        cur = torch.where(valid[:, None], cur, torch.full_like(cur, -1))
        crossings, on = self._crossings_and_on(cur, x, y)
        inside = crossings % 2 == 1
        # a point at one of its polygon's vertex y: edges ending there belong to the slab below, and horizontal
        # edges at that y are in no slab; both are tested for incidence on this (rare) subset only
        pv = flat_nonzero(valid & (self.slab_y[mi, sc] == y))
        if len(pv):
            below = self.slab_edges[mi[pv], (sj[pv] - 1).clamp(min=0)]
            below = torch.where((sj[pv] >= 1)[:, None], below, torch.full_like(below, -1))
            extra = self._on_edges(below, x[pv], y[pv]) | self._on_edges(self.horiz_edges[mi[pv]], x[pv], y[pv])
            on[pv] = on[pv] | extra
        return inside & ~on & inb

    def _global_slab_of(self, y: torch.Tensor, mi: torch.Tensor) -> torch.Tensor:
        """(P,) the global slab of each query y (the row of its polygon's scene in a stack), -1 below them all."""
        if self.polygon_scene is None:
            return torch.searchsorted(self.global_y, y, right=True) - 1
        # one row of queries per scene, +inf padded, for the batched search; then back to the pairs' order
        scene = self.polygon_scene.index_select(0, mi)
        order = torch.argsort(scene, stable=True)
        sorted_scene = scene.index_select(0, order)
        counts = torch.bincount(sorted_scene, minlength=self.global_y.shape[0])
        pos = torch.arange(len(y), device=y.device) - (torch.cumsum(counts, 0) - counts).index_select(0, sorted_scene)
        width = int(counts.max()) if len(y) else 0
        rows = torch.full((self.global_y.shape[0], width), torch.inf, dtype=y.dtype, device=y.device)
        rows[sorted_scene, pos] = y.index_select(0, order)
        found = torch.searchsorted(self.global_y, rows, right=True)[sorted_scene, pos]
        out = torch.empty_like(found)
        out[order] = found
        return out - 1

    def _endpoints(self) -> tuple[torch.Tensor, ...]:
        """Edge endpoint coordinates as four contiguous (G + 1,) columns; the last row is a dummy for id -1."""
        cols = self.__dict__.get("_cols")
        if cols is None:
            e = torch.cat(
                [self.edges.reshape(-1, 4), torch.zeros((1, 4), dtype=self.edges.dtype, device=self.edges.device)]
            )
            cols = tuple(e[:, i].contiguous() for i in range(4))
            self.__dict__["_cols"] = cols
        return cols

    def _gather(self, ids: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """ax, ay, bx, by of edge ids (any shape, -1 = none) and their validity."""
        valid = ids >= 0
        flat = torch.where(valid, ids, torch.full_like(ids, self.edges.shape[0])).reshape(-1)
        ax, ay, bx, by = (torch.index_select(c, 0, flat).reshape(ids.shape) for c in self._endpoints())
        return ax, ay, bx, by, valid

    def _crossings_and_on(
        self, ids: torch.Tensor, x: torch.Tensor, y: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per point: the number of ray crossings to +x among ``ids`` (P, S) and whether it lies on one of them.

        Works on the (S, P) transpose: with the long axis innermost the elementwise kernels vectorise (an inner axis
        of a few edges made them ~4x slower). Ids are left-packed, so pairs whose slab holds at most two edges (most
        of them: a lane's slab has its left and right edge) are done on the first two columns only.
        """
        if ids.shape[1] > 2 and len(ids):
            narrow = ids[:, 2] < 0
            n_narrow = int(narrow.sum())
            if 0 < n_narrow < len(ids):
                crossings = torch.empty(len(ids), dtype=torch.long, device=ids.device)
                on = torch.empty(len(ids), dtype=torch.bool, device=ids.device)
                for sel, cols in (
                    (flat_nonzero(narrow), 2),
                    (flat_nonzero(~narrow), ids.shape[1]),
                ):
                    crossings[sel], on[sel] = self._crossings_and_on(ids[sel, :cols], x[sel], y[sel])
                return crossings, on
            if n_narrow == len(ids):
                ids = ids[:, :2]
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
        box = (
            (xx >= torch.minimum(ax, bx))
            & (xx <= torch.maximum(ax, bx))
            & (yy >= torch.minimum(ay, by))
            & (yy <= torch.maximum(ay, by))
        )
        return ((cross == 0) & box & valid).any(0)

    def _on_edges(self, ids: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Whether each point lies on one of its edges ``ids`` (P, S)."""
        ax, ay, bx, by, valid = self._gather(ids.t().contiguous())
        return self._incident(ax, ay, bx, by, valid, x[None], y[None])


_SLAB_CACHE: OrderedDict[bytes, tuple] = OrderedDict()
_SLAB_CACHE_BYTES = 64 << 20  # a map region's lanes, roadblocks and junctions recur from scene to scene
_slab_cache_used = [0]  # bytes held (keys and arrays)


def _polygon_slabs(e: np.ndarray) -> tuple:
    """One polygon's part of :meth:`PolygonIndex.build` from its (E, 2, 2) edges: bounding box, sorted vertex y (the
    slab bounds), the (slab, position, edge, count) listing of the edges straddling each slab and the horizontal
    edges with their y; edge ids local to the polygon. Memoised on the edges' bytes (a process's scenes share most of
    their polygons), so the same edges always give the same arrays (read-only)."""
    key = e.tobytes()
    hit = _SLAB_CACHE.get(key)
    if hit is not None:
        _SLAB_CACHE.move_to_end(key)
        return hit
    if len(e) == 0:
        empty = np.zeros(0, dtype=np.int64)
        out = (
            [np.inf, np.inf, -np.inf, -np.inf],
            np.zeros(0),
            (empty, empty, empty, np.zeros(1, dtype=np.int64)),
            (empty, np.zeros(0)),
        )
    else:
        pts = e.reshape(-1, 2)
        bbox = [pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max()]
        lo = np.minimum(e[:, 0, 1], e[:, 1, 1])
        hi = np.maximum(e[:, 0, 1], e[:, 1, 1])
        ys = np.unique(pts[:, 1])
        # edge j straddles slab i iff lo_j <= ys[i] and hi_j >= ys[i+1], i.e. i in [first, last]: found by two
        # searchsorted per edge, not an (L, E) comparison; listed by slab, then edge (np.nonzero's order of that
        # comparison; the order inside a slab does not matter to the test, which counts crossings and looks for
        # any incident edge)
        first = np.searchsorted(ys, lo, side="left")
        n_in = np.maximum(np.searchsorted(ys, hi, side="right") - 1 - first, 0)  # slabs i with ys[i+1] <= hi
        cols = np.repeat(np.arange(len(e)), n_in)
        rows = np.repeat(first, n_in) + (np.arange(len(cols)) - np.repeat(np.cumsum(n_in) - n_in, n_in))
        order = np.argsort(rows, kind="stable")
        rows, cols = rows[order], cols[order]
        counts = np.bincount(rows, minlength=len(ys))
        pos = np.arange(len(rows)) - np.repeat(np.cumsum(counts) - counts, counts)
        h = np.nonzero(lo == hi)[0]
        h = h[np.argsort(lo[h], kind="stable")]
        out = (bbox, ys, (rows, pos, cols, counts), (h, lo[h]))
    arrays = (out[1], *out[2], *out[3])
    for a in arrays:
        a.flags.writeable = False
    _SLAB_CACHE[key] = out
    _slab_cache_used[0] += len(key) + sum(a.nbytes for a in arrays)
    while _slab_cache_used[0] > _SLAB_CACHE_BYTES and len(_SLAB_CACHE) > 1:
        old_key, old = _SLAB_CACHE.popitem(last=False)
        _slab_cache_used[0] -= len(old_key) + sum(a.nbytes for a in (old[1], *old[2], *old[3]))
    return out


def _touched_cells(
    e: np.ndarray, own: np.ndarray, origin: np.ndarray, side: float, nx: int, ny: int, m: int
) -> np.ndarray:
    """Sorted unique keys ``cell * m + polygon`` of the cells (side ``side``, ``nx`` x ``ny`` from ``origin``, id
    ix * ny + iy) that an edge of the polygon comes within ``GRID_MARGIN`` of: every edge (E, 2, 2) of owner ``own``
    (E,) is cut into pieces no longer than a cell, and each piece's box grown by the margin marks the cells it
    touches."""
    length = np.hypot(*(e[:, 1] - e[:, 0]).T)
    pieces = np.maximum(1, np.ceil(length / side)).astype(np.int64)
    pe = np.repeat(np.arange(len(e)), pieces)
    step = np.arange(len(pe)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    s0, s1 = step / pieces[pe], (step + 1) / pieces[pe]
    a, d = e[pe, 0], e[pe, 1] - e[pe, 0]
    p0, p1 = a + d * s0[:, None], a + d * s1[:, None]
    c0 = np.floor((np.minimum(p0, p1) - GRID_MARGIN - origin) / side).astype(np.int64)
    c1 = np.floor((np.maximum(p0, p1) + GRID_MARGIN - origin) / side).astype(np.int64)
    span = int((c1 - c0).max()) + 1 if len(pe) else 1
    off = np.stack(np.meshgrid(np.arange(span), np.arange(span), indexing="ij"), -1).reshape(-1, 2)
    cx, cy = c0[:, None, 0] + off[None, :, 0], c0[:, None, 1] + off[None, :, 1]  # (pieces, span^2)
    ok = (cx <= c1[:, None, 0]) & (cy <= c1[:, None, 1]) & (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
    return np.unique((cx * ny + cy)[ok] * m + np.broadcast_to(own[pe][:, None], cx.shape)[ok])
