"""The scorer's geometry kernels agree with shapely/GEOS, including boundary cases."""

import numpy as np
import shapely
import torch

from prodrive.scoring.geometry import convex_intersects, project_on_linestring, quad_centroid
from prodrive.scoring.polygon_index import PolygonIndex


def _rings(p):
    return [np.asarray(p.exterior.coords)[:-1]] + [np.asarray(r.coords)[:-1] for r in p.interiors]


def test_polygon_index_matches_shapely_contains_including_boundaries_and_holes():
    rng = np.random.default_rng(0)
    polys = [shapely.Point(rng.uniform(-20, 20, 2)).buffer(rng.uniform(3, 12), 16) for _ in range(8)]
    polys += [shapely.box(-10, -5.25, 30, 5.25), shapely.Polygon([(0, 0), (10, 0), (10, 10), (5, 3), (0, 10)]),
              shapely.box(-30, -30, 30, 30).difference(shapely.box(-5, -5, 5, 5))]
    edges = [np.concatenate([np.stack([r, np.roll(r, -1, 0)], 1) for r in _rings(p)]) for p in polys]
    idx = PolygonIndex.build(edges)
    special = [[0, 0], [5, 3], [10, 5], [-10, 0], [30, 5.25], [0, 5.25], [5, -5], [5, 0], [2.5, 0], [0, 10], [10, 10], [-5, -5], [0, -5],
               [7.5, 6.5], [2.5, 6.5], [6.0, 4.4]]  # the last three on slanted edges (exact zero cross product)
    pts = np.concatenate([rng.uniform(-35, 35, (5000, 2)), np.array(special, dtype=float)])
    got = idx.contains(torch.tensor(pts)).numpy()
    ref = np.stack([shapely.contains_xy(p, pts[:, 0], pts[:, 1]) for p in polys], 1)
    assert (got == ref).all()


def test_convex_intersects_matches_shapely_touching_included():
    rng = np.random.default_rng(1)
    a = shapely.box(0, 0, 4, 2)
    boxes = [shapely.affinity.rotate(shapely.box(x, y, x + 3, y + 1.5), ang, origin="center")
             for x, y, ang in zip(rng.uniform(-5, 6, 400), rng.uniform(-4, 5, 400), rng.uniform(0, 180, 400))]
    boxes += [shapely.box(4, 0, 6, 2), shapely.box(4, 2, 5, 3)]  # edge and corner contact
    A = torch.tensor(np.asarray(a.exterior.coords)[:4][None].repeat(len(boxes), 0))
    B = torch.tensor(np.stack([np.asarray(b.exterior.coords)[:4] for b in boxes]))
    assert (convex_intersects(A, B).numpy() == np.array([a.intersects(b) for b in boxes])).all()


def test_centroid_and_line_projection_match_geos():
    rng = np.random.default_rng(2)
    quads = [shapely.affinity.rotate(shapely.box(x, y, x + 4.5, y + 2.0), ang, origin="center")
             for x, y, ang in zip(rng.uniform(-1e5, 1e5, 50), rng.uniform(-1e5, 1e5, 50), rng.uniform(0, 360, 50))]
    c = quad_centroid(torch.tensor(np.stack([np.asarray(q.exterior.coords)[:4] for q in quads]))).numpy()
    ref = np.array([[q.centroid.x, q.centroid.y] for q in quads])
    np.testing.assert_allclose(c, ref, rtol=0, atol=1e-9)
    line = np.array([[0, 0], [10, 0], [10, 0], [20, 5], [20, 5], [10, 12.0]])
    pts = rng.uniform(-5, 25, (300, 2))
    got = project_on_linestring(torch.tensor(pts), torch.tensor(line)).numpy()
    ls = shapely.LineString(line)
    np.testing.assert_allclose(got, [ls.project(shapely.Point(p)) for p in pts], atol=1e-9)
