"""The scorer's geometry kernels agree with shapely/GEOS, including boundary cases."""

import numpy as np
import pytest
import shapely
import torch

from prodrive.scoring.geometry import (
    convex_intersects,
    convex_intersects_dense,
    corner_box,
    first_contacts,
    project_on_linestring,
    quad_centroid,
    sat_intersects,
)
from prodrive.scoring.polygon_index import PolygonIndex


def _rings(p):
    return [np.asarray(p.exterior.coords)[:-1]] + [np.asarray(r.coords)[:-1] for r in p.interiors]


def test_polygon_index_matches_shapely_contains_including_boundaries_and_holes():
    rng = np.random.default_rng(0)
    polys = [shapely.Point(rng.uniform(-20, 20, 2)).buffer(rng.uniform(3, 12), 16) for _ in range(8)]
    polys += [
        shapely.box(-10, -5.25, 30, 5.25),
        shapely.Polygon([(0, 0), (10, 0), (10, 10), (5, 3), (0, 10)]),
        shapely.box(-30, -30, 30, 30).difference(shapely.box(-5, -5, 5, 5)),
    ]
    edges = [np.concatenate([np.stack([r, np.roll(r, -1, 0)], 1) for r in _rings(p)]) for p in polys]
    idx = PolygonIndex.build(edges)
    special = [
        [0, 0],
        [5, 3],
        [10, 5],
        [-10, 0],
        [30, 5.25],
        [0, 5.25],
        [5, -5],
        [5, 0],
        [2.5, 0],
        [0, 10],
        [10, 10],
        [-5, -5],
        [0, -5],
        [7.5, 6.5],
        [2.5, 6.5],
        [6.0, 4.4],
    ]  # the last three on slanted edges (exact zero cross product)
    pts = np.concatenate([rng.uniform(-35, 35, (5000, 2)), np.array(special, dtype=float)])
    got = idx.contains(torch.tensor(pts)).numpy()
    ref = np.stack([shapely.contains_xy(p, pts[:, 0], pts[:, 1]) for p in polys], 1)
    assert (got == ref).all()


def test_each_slab_lists_exactly_the_edges_that_straddle_it_in_edge_order():
    """The definition the index is built from: edge j belongs to slab i iff min y_j <= ys[i] and max y_j >= ys[i+1]."""
    rng = np.random.default_rng(4)
    polys = [shapely.Point(rng.uniform(-20, 20, 2)).buffer(rng.uniform(3, 12), 8) for _ in range(5)]
    polys += [shapely.box(-30, -30, 30, 30).difference(shapely.box(-5, -5, 5, 5)), shapely.box(0, 0, 4, 4)]
    edges = [np.concatenate([np.stack([r, np.roll(r, -1, 0)], 1) for r in _rings(p)]) for p in polys]
    idx = PolygonIndex.build(edges)
    offset = 0
    for m, e in enumerate(edges):
        lo, hi = np.minimum(e[:, 0, 1], e[:, 1, 1]), np.maximum(e[:, 0, 1], e[:, 1, 1])
        ys = np.unique(e[:, :, 1])
        for i in range(len(ys)):
            want = [offset + j for j in range(len(e)) if i + 1 < len(ys) and lo[j] <= ys[i] and hi[j] >= ys[i + 1]]
            got = [int(v) for v in idx.slab_edges[m, i] if v >= 0]
            assert got == want, (m, i)
        offset += len(e)


def test_an_index_of_memoised_polygons_equals_a_fresh_build_whatever_their_order_and_offsets():
    """Polygons seen before (in another scene, at another edge offset) give the index a fresh build gives."""
    from dataclasses import fields

    import prodrive.scoring.polygon_index as pi

    rng = np.random.default_rng(5)
    polys = [shapely.Point(rng.uniform(-20, 20, 2)).buffer(rng.uniform(3, 12), 8) for _ in range(6)]
    polys.append(shapely.box(-30, -30, 30, 30).difference(shapely.box(-5, -5, 5, 5)))
    edges = [np.concatenate([np.stack([r, np.roll(r, -1, 0)], 1) for r in _rings(p)]) for p in polys]
    scenes = [edges, edges[::-1], edges[2:5] + [np.zeros((0, 2, 2))] + edges[:2]]
    pi._SLAB_CACHE.clear()
    fresh = []
    for scene in scenes:
        fresh.append(PolygonIndex.build(scene))
        pi._SLAB_CACHE.clear()
    for scene in scenes:
        PolygonIndex.build(scene)  # fills the memo with every polygon
    assert len(pi._SLAB_CACHE) == len(edges) + 1
    for scene, want in zip(scenes, fresh):
        got = PolygonIndex.build(scene)
        for f in fields(want):
            if getattr(want, f.name) is None:  # polygon_scene: only a stack of scenes has one
                assert getattr(got, f.name) is None, f.name
            else:
                assert torch.equal(getattr(got, f.name), getattr(want, f.name)), f.name
    ys = next(iter(pi._SLAB_CACHE.values()))[1]
    assert not ys.flags.writeable  # shared between scenes: read-only


def test_cell_grid_answers_exactly_as_the_slab_test_on_cells_quadrants_edges_and_vertices():
    rng = np.random.default_rng(1)
    polys = [
        shapely.box(-10, -5.25, 30, 5.25),
        shapely.Polygon([(0, 0), (10, 0), (10, 10), (5, 3), (0, 10)]),
        shapely.box(-30, -30, 30, 30).difference(shapely.box(-5, -5, 5, 5)),
        shapely.Point(3.3, -2.1).buffer(7.7, 16),
        shapely.box(100, 100, 140, 103),
    ]  # the last one outside the window
    edges = [np.concatenate([np.stack([r, np.roll(r, -1, 0)], 1) for r in _rings(p)]) for p in polys]
    verts = np.concatenate([e[:, 0] for e in edges])
    on_edges = np.concatenate([e[:, 0] + rng.uniform(0, 1, (len(e), 1)) * (e[:, 1] - e[:, 0]) for e in edges])
    cells = np.round(rng.uniform(-35, 35, (3000, 2)) * 4) / 4  # cell and quadrant lines (cell side 0.5 m)
    pts = np.concatenate(
        [
            rng.uniform(-35, 35, (20000, 2)),
            verts,
            on_edges,
            cells,
            rng.uniform(95, 145, (500, 2)),
            verts + rng.normal(0, 1e-7, verts.shape),
        ]
    )
    slab = PolygonIndex.build(edges)
    grid = PolygonIndex.build(edges)
    mask = torch.tensor(rng.random((3, len(polys))) < 0.8)
    pts_t = torch.tensor(pts[: len(pts) // 3 * 3])
    a = slab.contains(pts_t, group_mask=mask, use_grid=False)
    b = grid.contains(pts_t, group_mask=mask, use_grid=True, grid_center=(0.0, 0.0))
    assert (a == b).all() and grid.__dict__.get("_grid") is not None
    # away from the edges (points within float round-off of an edge are the slab test's own business) both are shapely's
    far = slice(0, 20000)
    ref = np.stack([shapely.contains_xy(p, pts[far, 0], pts[far, 1]) for p in polys], 1)
    assert (b[far].numpy() == (ref & mask.numpy()[np.arange(20000) % 3])).all()
    # the grid without groups, and with a per-point polygon mask
    pmask = torch.tensor(rng.random((len(pts_t), len(polys))) < 0.7)
    assert (grid.contains(pts_t, use_grid=True, grid_center=(0.0, 0.0)) == slab.contains(pts_t, use_grid=False)).all()
    assert (
        grid.contains(pts_t, pmask, use_grid=True, grid_center=(0.0, 0.0))
        == slab.contains(pts_t, pmask, use_grid=False)
    ).all()
    # "any polygon of a set", and several queries on rows of one point set (quadrants held by three polygons at once
    # included: the box, the ring and the disc overlap), through the per-quadrant tables
    dense = slab.contains(pts_t, use_grid=False)
    for keep in (torch.tensor([True, False, True, True, False]), torch.tensor([False, True, False, False, True])):
        assert (grid.contains_any(pts_t, keep, use_grid=True, grid_center=(0.0, 0.0)) == dense[:, keep].any(1)).all()
    assert (dense[:, [0, 2, 3]].sum(1) == 3).any()
    rows = torch.tensor(rng.permutation(len(pts_t))[: len(pts_t) // 2])
    keep_any, keep_pairs = torch.tensor([True, True, False, True, True]), torch.tensor([True, False, True, True, True])
    got_any, (qi, mi) = grid.contains_many(pts_t, [(rows, keep_any, True), (None, keep_pairs, False)], (0.0, 0.0))
    assert (got_any == dense[rows][:, keep_any].any(1)).all()
    pairs = torch.zeros_like(dense)
    pairs[qi, mi] = True
    assert len(qi) == int(pairs.sum()) and (pairs == dense & keep_pairs).all()  # each hit once


def _random_boxes(rng, n, spread):
    c = rng.uniform(-spread, spread, (n, 2))
    h = rng.uniform(-np.pi, np.pi, n)
    half = rng.uniform(0.3, 3.0, (n, 2))
    u = np.stack([np.cos(h), np.sin(h)], -1)
    v = np.stack([-np.sin(h), np.cos(h)], -1)
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]])  # FL, RL, RR, FR
    return (
        c[:, None]
        + signs[None, :, :1] * half[:, None, :1] * u[:, None]
        + signs[None, :, 1:] * half[:, None, 1:] * v[:, None]
    )


def test_staged_separating_axis_test_equals_the_dense_one():
    rng = np.random.default_rng(2)
    a, b = (torch.tensor(_random_boxes(rng, 20000, 6.0)) for _ in range(2))
    b[:50] = a[:50] + torch.tensor([[1.0, 0.0]]) * (
        a[:50, :, :1].amax(1, keepdim=True) - a[:50, :, :1].amin(1, keepdim=True)
    )
    assert (sat_intersects(a, b) == convex_intersects_dense(a, b)).all()


def test_packed_box_overlap_is_the_two_sided_bounds_test_touching_included_empty_boxes_never():
    from prodrive.scoring.geometry import _pack, _packed_overlap

    rng = np.random.default_rng(4)
    lo_a, lo_b = (torch.tensor(rng.integers(0, 6, (500, 2)).astype(float)) for _ in range(2))
    hi_a, hi_b = lo_a + torch.tensor(rng.integers(0, 3, (500, 2))), lo_b + torch.tensor(rng.integers(0, 3, (500, 2)))
    lo_a[:20], hi_a[:20] = torch.inf, -torch.inf  # empty boxes (absent objects, masked steps)
    plain = ((hi_a >= lo_b) & (hi_b >= lo_a)).all(-1)
    packed = _packed_overlap(_pack(lo_a, hi_a, ego=True), _pack(lo_b, hi_b, ego=False))
    assert torch.equal(packed, plain) and plain.any() and (~plain).any() and not packed[:20].any()
    touching = ((hi_a == lo_b) | (hi_b == lo_a)).any(-1) & plain
    assert touching.any()


@pytest.mark.parametrize(
    "table, row_block",
    [(0, 10**9), (0, 5), (10**9, 10**9)],
    ids=["levels_and_rounds", "levels_in_row_blocks", "one_dense_table"],
)
def test_first_contacts_equal_the_brute_force_first_intersection_step(table, row_block, monkeypatch):
    import prodrive.scoring.geometry as geometry

    monkeypatch.setattr(geometry, "SMALL_CONTACT_TABLE", table)
    monkeypatch.setattr(geometry, "ROW_BLOCK", row_block)
    rng = np.random.default_rng(3)
    bsz, k, t, f, n_obj = 2, 7, 21, 21, 9
    ego = torch.tensor(_random_boxes(rng, bsz * k * t, 15.0)).reshape(bsz, k, t, 4, 2)
    obj = torch.tensor(_random_boxes(rng, bsz * f * n_obj, 15.0)).reshape(bsz, f, n_obj, 4, 2)
    valid = torch.tensor(rng.random((bsz, f, n_obj)) < 0.8)
    mask = torch.tensor(rng.random((bsz, k, t)) < 0.7)
    dense = convex_intersects_dense(ego[:, :, :, None], obj[:, None]) & valid[:, None] & mask[..., None]  # (B, K, T, A)
    has, first = first_contacts(ego, obj, valid, step_mask=mask, chunk=4)
    assert dense.any() and (has == dense.any(2)).all()
    t_idx = torch.where(dense, torch.arange(t)[None, None, :, None], torch.full_like(dense, t, dtype=torch.long)).amin(
        2
    )
    assert (first[has] == t_idx[has]).all() and (first[~has] == 0).all()
    frames = torch.arange(t).flip(0)  # step i meets object frame t - 1 - i
    dense_f = convex_intersects_dense(ego[:, :, :, None], obj[:, frames][:, None]) & valid[:, frames][:, None]
    has_f, first_f = first_contacts(ego, obj, valid, frames, ego_box=corner_box(ego), chunk=8)
    t_f = torch.where(
        dense_f, torch.arange(t)[None, None, :, None], torch.full_like(dense_f, t, dtype=torch.long)
    ).amin(2)
    assert (has_f == dense_f.any(2)).all() and (first_f[has_f] == t_f[has_f]).all()


def test_convex_intersects_matches_shapely_touching_included():
    rng = np.random.default_rng(1)
    a = shapely.box(0, 0, 4, 2)
    boxes = [
        shapely.affinity.rotate(shapely.box(x, y, x + 3, y + 1.5), ang, origin="center")
        for x, y, ang in zip(rng.uniform(-5, 6, 400), rng.uniform(-4, 5, 400), rng.uniform(0, 180, 400))
    ]
    boxes += [shapely.box(4, 0, 6, 2), shapely.box(4, 2, 5, 3)]  # edge and corner contact
    A = torch.tensor(np.asarray(a.exterior.coords)[:4][None].repeat(len(boxes), 0))
    B = torch.tensor(np.stack([np.asarray(b.exterior.coords)[:4] for b in boxes]))
    assert (convex_intersects(A, B).numpy() == np.array([a.intersects(b) for b in boxes])).all()


def test_centroid_and_line_projection_match_geos():
    rng = np.random.default_rng(2)
    quads = [
        shapely.affinity.rotate(shapely.box(x, y, x + 4.5, y + 2.0), ang, origin="center")
        for x, y, ang in zip(rng.uniform(-1e5, 1e5, 50), rng.uniform(-1e5, 1e5, 50), rng.uniform(0, 360, 50))
    ]
    c = quad_centroid(torch.tensor(np.stack([np.asarray(q.exterior.coords)[:4] for q in quads]))).numpy()
    ref = np.array([[q.centroid.x, q.centroid.y] for q in quads])
    np.testing.assert_allclose(c, ref, rtol=0, atol=1e-9)
    line = np.array([[0, 0], [10, 0], [10, 0], [20, 5], [20, 5], [10, 12.0]])
    pts = rng.uniform(-5, 25, (300, 2))
    got = project_on_linestring(torch.tensor(pts), torch.tensor(line)).numpy()
    ls = shapely.LineString(line)
    np.testing.assert_allclose(got, [ls.project(shapely.Point(p)) for p in pts], atol=1e-9)


def test_a_grid_batch_of_several_scenes_answers_each_scene_as_its_own_slab_test():
    """Scenes of different sizes and places, stacked: every set's answer equals the scene's own exact test."""
    from prodrive.scoring.polygon_index import GridBatch

    rng = np.random.default_rng(7)
    scenes, pts = [], []
    for s, shift in enumerate(((0.0, 0.0), (15.0, -10.0), (-40.0, 1e3))):  # the first two overlap
        polys = [shapely.Point(rng.uniform(-20, 20, 2)).buffer(rng.uniform(3, 12), 8) for _ in range(3 + 2 * s)]
        polys.append(shapely.box(-30, -6, 30, 6).difference(shapely.box(-2, -2, 2, 2)))
        if s == 2:  # more than 127 polygons: that scene's tables are int16, the others' int8
            polys += [shapely.box(x, y, x + 1.5, y + 1.5) for x in range(-24, 24, 4) for y in range(-24, 24, 4)]
        polys = [shapely.affinity.translate(p, *shift) for p in polys]
        edges = [np.concatenate([np.stack([r, np.roll(r, -1, 0)], 1) for r in _rings(p)]) for p in polys]
        scenes.append(PolygonIndex.build(edges))
        verts = np.concatenate([e[:, 0] for e in edges])[:100]
        p = np.concatenate([rng.uniform(-80, 80, (2900, 2)) + shift, verts])  # some beyond the 64 m window
        pts.append(torch.tensor(p))
    m = max(i.num_polygons for i in scenes)
    assert m > 127
    masks = torch.tensor(rng.random((3, 3, m)) < 0.7)
    grids = GridBatch(scenes, [(0.0, 0.0), (15.0, -10.0), (-40.0, 1e3)], masks, (True, False, True))
    rows = [torch.arange(0, 3000, 2), torch.arange(1000), None]
    got = grids.answer(torch.stack(pts), rows)
    for s, (idx, p) in enumerate(zip(scenes, pts)):
        dense = idx.contains(p, use_grid=False)  # (Q, M_s)
        mk = masks[s, :, : idx.num_polygons]
        assert (got[0][s] == (dense[rows[0]] & mk[0]).any(1)).all()
        assert (got[2][s] == (dense & mk[2]).any(1)).all()
        scene, point, poly = got[1]
        pairs = torch.zeros((1000, idx.num_polygons), dtype=torch.bool)
        pairs[point[scene == s], poly[scene == s]] = True
        assert int((scene == s).sum()) == int(pairs.sum()) and (pairs == dense[rows[1]] & mk[1]).all()
    stacked = PolygonIndex.stack(scenes)
    q = torch.cat(pts)
    owner = torch.repeat_interleave(torch.arange(3), torch.tensor([len(p) for p in pts]))
    base = torch.tensor([0, scenes[0].num_polygons, scenes[0].num_polygons + scenes[1].num_polygons])
    local = torch.tensor(rng.integers(0, 3, len(q)))  # polygon 0..2 of the point's scene
    want = torch.cat([scenes[s]._exact_pairs(p[:, 0], p[:, 1], local[owner == s]) for s, p in enumerate(pts)])
    assert torch.equal(stacked._exact_pairs(q[:, 0], q[:, 1], base[owner] + local), want)


def test_a_map_without_polygons_holds_no_point_on_either_path():
    """A scene whose map lists no drivable polygon: every point is outside (navsim: nothing is drivable)."""
    from prodrive.scoring.polygon_index import GridBatch

    empty = PolygonIndex.build([])
    square = np.array([[[0, 0], [4, 0]], [[4, 0], [4, 4]], [[4, 4], [0, 4]], [[0, 4], [0, 0]]], dtype=float)
    box = PolygonIndex.build([square])
    pts = torch.tensor([[1.0, 1.0], [2.0, 3.0], [9.0, 9.0]], dtype=torch.float64)
    assert empty.contains(pts, use_grid=False).shape == (3, 0)
    grids = GridBatch([empty, box], [(0.0, 0.0), (0.0, 0.0)], torch.ones((2, 2, 1), dtype=torch.bool), (True, False))
    inside, (scene, point, poly) = grids.answer(torch.stack([pts, pts]), [None, None])
    assert inside.tolist() == [[False, False, False], [True, True, False]]
    assert scene.tolist() == [1, 1] and sorted(point.tolist()) == [0, 1] and poly.tolist() == [0, 0]
