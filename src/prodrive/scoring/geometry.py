"""Batch-polymorphic torch geometry with shapely/GEOS semantics where the PDM score depends on them.

Every function accepts leading batch dimensions. Conventions follow navsim/nuPlan: polygons are (..., 4, 2)
corner arrays FL, RL, RR, FR (closed implicitly); "intersects" includes touching. Point-in-polygon (shapely
``contains``: a point on the boundary is outside) lives in :mod:`prodrive.scoring.polygon_index`.
"""

from __future__ import annotations

import math

import torch

from prodrive.scoring.config import BBCoordsIndex, StateIndex, VehicleParameters
from prodrive.scoring.sparse import flat_nonzero, nonzero

HALF_PI = math.pi / 2.0


def atan2_rows(y: torch.Tensor, x: torch.Tensor, group: int) -> torch.Tensor:
    """``torch.atan2`` of (N,) tensors with the bits of separate calls on consecutive groups of ``group`` elements
    (``group`` <= 0: one call).

    torch's CPU kernel computes a contiguous tensor in SIMD blocks and its last few elements (N mod the block) with
    the scalar libm function, which differs from the SIMD one in the last bit for ~2 % of inputs: an element's bits
    depend on its position in the call. Copied into the rows of a padded (N / group, group + 1) buffer, each group is
    a separate inner loop of ``group`` elements, i.e. computed as a call on that group alone would compute it. The
    tracker's other operations are exact (+, -, *, /) or position-independent (sin, cos, tan, remainder); it calls
    this in its steps and, through :func:`normalize_angle`, in the reference fit's heading increments.
    """
    n = y.shape[0]
    if group <= 0 or n <= group:
        return torch.atan2(y, x)
    if n % group != 0:
        raise ValueError("atan2_rows: the number of elements is not a multiple of the group size")
    rows = n // group
    buf = torch.zeros((2, rows, group + 1), dtype=y.dtype, device=y.device)
    buf[0, :, :group] = y.view(rows, group)
    buf[1, :, :group] = x.view(rows, group)
    return torch.atan2(buf[0, :, :group], buf[1, :, :group]).reshape(n)


def normalize_angle(angle: torch.Tensor, group: int = 0) -> torch.Tensor:
    """navsim ``normalize_angle``: arctan2(sin, cos), in [-pi, pi].

    ``group`` > 0: ``angle`` (N, ...) is consecutive groups of ``group`` rows whose bits are those of one call per
    group (:func:`atan2_rows` on each group's flattened elements).
    """
    if group <= 0:
        return torch.atan2(torch.sin(angle), torch.cos(angle))
    per_group = group * math.prod(angle.shape[1:])
    flat = atan2_rows(torch.sin(angle).reshape(-1), torch.cos(angle).reshape(-1), per_group)
    return flat.view(angle.shape)


def principal_value(angle: torch.Tensor) -> torch.Tensor:
    """nuPlan ``principal_value``: (angle + pi) mod 2 pi - pi (Python modulo semantics)."""
    return torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def translate_lon_and_lat(
    centers: torch.Tensor, headings: torch.Tensor, lon: float, lat: float, trig: tuple | None = None
) -> torch.Tensor:
    """navsim ``translate_lon_and_lat`` (same operation order: lat * cos(h + pi/2) + lon * cos(h)).

    ``trig``: :func:`_lon_lat_trig` of ``headings`` if the caller has it (several offsets from the same headings).
    """
    cos_hp, sin_hp, cos_h, sin_h = _lon_lat_trig(headings) if trig is None else trig
    dx = (lat * cos_hp) + (lon * cos_h)
    dy = (lat * sin_hp) + (lon * sin_h)
    return centers + torch.stack([dx, dy], dim=-1)


def _lon_lat_trig(headings: torch.Tensor, cos_sin: tuple | None = None) -> tuple[torch.Tensor, ...]:
    """cos(h + pi/2), sin(h + pi/2), cos(h), sin(h) as :func:`translate_lon_and_lat` takes them (``cos_sin``: cos(h)
    and sin(h) of the same tensor, if the caller has them: the same inputs give the same bits)."""
    hp = headings + HALF_PI
    cos_h, sin_h = (torch.cos(headings), torch.sin(headings)) if cos_sin is None else cos_sin
    return torch.cos(hp), torch.sin(hp), cos_h, sin_h


def ego_coords(states: torch.Tensor, vehicle: VehicleParameters, heading_cos_sin: tuple | None = None) -> torch.Tensor:
    """Ego box corners and centre from rear-axle states (navsim ``state_array_to_coords_array``).

    Args:
        states: (..., 11) state arrays (``StateIndex``); global frame.
        heading_cos_sin: :func:`heading_cos_sin_of` of ``states`` if the caller has it.

    Returns:
        (..., 5, 2) FL, RL, RR, FR, centre [m].
    """
    h = states[..., StateIndex.HEADING]
    c, s = heading_cos_sin_of(states) if heading_cos_sin is None else heading_cos_sin
    r2c = vehicle.rear_axle_to_center
    centers = states[..., : StateIndex.HEADING] + torch.stack([r2c * c, r2c * s], dim=-1)
    hl, hw = vehicle.half_length, vehicle.half_width
    trig = _lon_lat_trig(h, (c, s))  # the four corners' translations share their sines and cosines
    out = torch.empty(states.shape[:-1] + (5, 2), dtype=states.dtype, device=states.device)
    out[..., BBCoordsIndex.CENTER, :] = centers
    out[..., BBCoordsIndex.FRONT_LEFT, :] = translate_lon_and_lat(centers, h, hl, hw, trig)
    out[..., BBCoordsIndex.FRONT_RIGHT, :] = translate_lon_and_lat(centers, h, hl, -hw, trig)
    out[..., BBCoordsIndex.REAR_LEFT, :] = translate_lon_and_lat(centers, h, -hl, hw, trig)
    out[..., BBCoordsIndex.REAR_RIGHT, :] = translate_lon_and_lat(centers, h, -hl, -hw, trig)
    return out


def heading_cos_sin_of(states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """cos and sin of the heading column of (..., 11) states, (...) each. The column is a strided view, which
    torch's transcendental kernels take element by element (their vectorised path may round the last bit
    differently), so every metric that needs them takes these (computed once per call) to keep one set of bits."""
    h = states[..., StateIndex.HEADING]
    return torch.cos(h), torch.sin(h)


def _axes(poly: torch.Tensor) -> torch.Tensor:
    """(..., V, 2) edge normals of a closed polygon (unnormalised)."""
    e = torch.roll(poly, shifts=-1, dims=-2) - poly
    return torch.stack([-e[..., 1], e[..., 0]], dim=-1)


def _project(poly: torch.Tensor, axes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Min / max of the projections of (..., V, 2) vertices on (..., X, 2) axes: (..., X) each."""
    p = poly[..., None, :, 0] * axes[..., :, None, 0] + poly[..., None, :, 1] * axes[..., :, None, 1]  # (..., X, V)
    return p.amin(-1), p.amax(-1)


def convex_intersects(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """:func:`convex_intersects_dense` with exact early-outs.

    Pairs whose axis-aligned boxes are disjoint, or that are separated along the normals of ``a``'s first two
    edges (a subset of the SAT axes, so this never changes the answer), are rejected before the full test.
    """
    batch = torch.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    amin, amax = a.amin(-2), a.amax(-2)  # (..., 2)
    bmin, bmax = b.amin(-2), b.amax(-2)
    overlap = ((amax >= bmin) & (bmax >= amin)).all(-1).expand(batch)
    out = torch.zeros(batch, dtype=torch.bool, device=a.device)
    idx = nonzero(overlap)
    if len(idx[0]) == 0:
        return out
    ae = a.expand(batch + a.shape[-2:])[idx]  # (P, Va, 2)
    be = b.expand(batch + b.shape[-2:])[idx]
    axes = _axes(ae[:, :3])[:, :2]  # normals of edges 0 and 1 of a
    lo_a, hi_a = _project(ae, axes)
    lo_b, hi_b = _project(be, axes)
    sep = ((hi_a < lo_b) | (hi_b < lo_a)) & ~(axes == 0).all(-1)
    keep = ~sep.any(-1)
    sel = flat_nonzero(keep)
    if len(sel):
        res = torch.zeros(len(ae), dtype=torch.bool, device=a.device)
        res[sel] = convex_intersects_dense(ae[sel], be[sel])
        out[idx] = res
    return out


def convex_intersects_dense(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Separating-axis test of two convex polygons (touching counts as intersecting).

    Args:
        a: (..., Va, 2), b: (..., Vb, 2) vertices in order (a 2-vertex "polygon" is a segment).

    Returns:
        (...,) bool.
    """
    batch = torch.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    a = a.expand(batch + a.shape[-2:])
    b = b.expand(batch + b.shape[-2:])
    axes = torch.cat([_axes(a), _axes(b)], dim=-2)
    amin, amax = _project(a, axes)
    bmin, bmax = _project(b, axes)
    separated = (amax < bmin) | (bmax < amin)
    # a zero axis (degenerate edge) never separates
    zero = (axes == 0).all(-1)
    return ~(separated & ~zero).any(-1)


def quad_centroid(poly: torch.Tensor) -> torch.Tensor:
    """Area centroid of (..., V, 2) simple polygons with GEOS's ``Centroid`` arithmetic (triangle fan from vertex 0).

    Returns:
        (..., 2).
    """
    ring = torch.cat([poly, poly[..., :1, :]], dim=-2)  # closed, as GEOS stores it
    base = ring[..., :1, :]
    p1, p2 = ring[..., :-1, :], ring[..., 1:, :]
    cx = base[..., 0] + p1[..., 0] + p2[..., 0]
    cy = base[..., 1] + p1[..., 1] + p2[..., 1]
    a2 = (p1[..., 0] - base[..., 0]) * (p2[..., 1] - base[..., 1]) - (p2[..., 0] - base[..., 0]) * (
        p1[..., 1] - base[..., 1]
    )
    # GEOS weighs by a sign from the ring orientation; it cancels in the ratio, so accumulate in ring order
    area2 = ring_signed_area2(poly)
    sign = torch.where(area2 > 0, -torch.ones_like(area2), torch.ones_like(area2))[..., None]  # CCW rings: negative
    cg_x = _seq_sum(sign * a2 * cx)
    cg_y = _seq_sum(sign * a2 * cy)
    asum = _seq_sum(sign * a2)
    return torch.stack([cg_x / 3.0 / asum, cg_y / 3.0 / asum], dim=-1)


def ring_signed_area2(poly: torch.Tensor) -> torch.Tensor:
    """Twice the signed (CCW positive) area of (..., V, 2) rings (shoelace)."""
    x, y = poly[..., 0], poly[..., 1]
    return (x * torch.roll(y, -1, -1) - torch.roll(x, -1, -1) * y).sum(-1)


def _seq_sum(v: torch.Tensor) -> torch.Tensor:
    """Left-to-right sum over the last dim (the accumulation order of GEOS loops)."""
    out = v[..., 0].clone()
    for i in range(1, v.shape[-1]):
        out = out + v[..., i]
    return out


def project_on_linestring(points: torch.Tensor, line: torch.Tensor) -> torch.Tensor:
    """Arc length of the nearest point of a polyline (GEOS ``LengthIndexedLine.project``: first minimum wins).

    Args:
        points: (..., 2) against one line (N, 2), or (B, Q, 2) against B lines (B, N, 2) (repeated vertices allowed).

    Returns:
        (...,) distance along the line [m].
    """
    if line.ndim == 3:  # one line per batch row: segments along a new axis after the query axis
        line = line[:, None]  # (B, 1, N, 2)
    A, B = line[..., :-1, :], line[..., 1:, :]  # (..., S, 2)
    d = B - A
    len2 = (d * d).sum(-1)
    seg_len = torch.sqrt(len2)
    start = torch.cat([torch.zeros_like(seg_len[..., :1]), torch.cumsum(seg_len, -1)[..., :-1]], dim=-1)
    p = points[..., None, :]  # (..., 1, 2)
    ax, ay, dx, dy = A[..., 0], A[..., 1], d[..., 0], d[..., 1]
    safe = torch.where(len2 == 0, torch.ones_like(len2), len2)
    r = ((p[..., 0] - ax) * dx + (p[..., 1] - ay) * dy) / safe  # (..., S)
    r = torch.where(len2 == 0, torch.zeros_like(r), r)
    dist_a = torch.hypot(p[..., 0] - ax, p[..., 1] - ay)
    dist_b = torch.hypot(p[..., 0] - B[..., 0], p[..., 1] - B[..., 1])
    s = ((ay - p[..., 1]) * dx - (ax - p[..., 0]) * dy) / safe
    dist_mid = torch.abs(s) * seg_len
    dist = torch.where(r <= 0, dist_a, torch.where(r >= 1, dist_b, dist_mid))
    measure = torch.where(r <= 0, start, torch.where(r <= 1, start + r * seg_len, start + seg_len))
    k = torch.argmin(dist, dim=-1)  # first minimum, as GEOS's strict '<'
    return torch.gather(measure.expand(dist.shape), -1, k[..., None])[..., 0]


def agent_relative_angle(ego_pose: torch.Tensor, agent_xy: torch.Tensor) -> torch.Tensor:
    """nuPlan ``get_agent_relative_angle``: arccos of the heading / direction dot product, unclamped (NaN possible).

    Args:
        ego_pose: (..., 3) rear axle x, y, heading. agent_xy: (..., 2).
    """
    dx = agent_xy[..., 0] - ego_pose[..., 0]
    dy = agent_xy[..., 1] - ego_pose[..., 1]
    n = torch.sqrt(dx * dx + dy * dy)
    dot = torch.cos(ego_pose[..., 2]) * (dx / n) + torch.sin(ego_pose[..., 2]) * (dy / n)
    return torch.arccos(dot)


def is_agent_ahead(ego_pose: torch.Tensor, agent_xy: torch.Tensor, angle_tolerance: float = 30.0) -> torch.Tensor:
    return agent_relative_angle(ego_pose, agent_xy) < math.radians(angle_tolerance)


def is_agent_behind(ego_pose: torch.Tensor, agent_xy: torch.Tensor, angle_tolerance: float = 150.0) -> torch.Tensor:
    return agent_relative_angle(ego_pose, agent_xy) > math.radians(angle_tolerance)


def corner_box(poly: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Axis-aligned bounds (..., 2) min and max of (..., 4, 2) quadrilaterals (elementwise: faster than
    ``amin(-2)``).
    """
    c = [poly[..., i, :] for i in range(4)]
    return (
        torch.minimum(torch.minimum(c[0], c[1]), torch.minimum(c[2], c[3])),
        torch.maximum(torch.maximum(c[0], c[1]), torch.maximum(c[2], c[3])),
    )


def _edge_normals(xs: torch.Tensor, ys: torch.Tensor, edges: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`_axes`' normals of edges ``edges`` of (V, P) vertex columns: (nx, ny), (E, P) each (the same
    subtractions: -(y[i + 1] - y[i]), x[i + 1] - x[i])."""
    v = xs.shape[0]
    i = torch.tensor(edges, device=xs.device)
    j = (i + 1) % v
    return -(ys.index_select(0, j) - ys.index_select(0, i)), xs.index_select(0, j) - xs.index_select(0, i)


def _extents(
    xs: torch.Tensor, ys: torch.Tensor, nx: torch.Tensor, ny: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`_project` of (V, P) vertex columns on (E, P) axes: min and max of ``x * nx + y * ny`` over the
    vertices, (E, P) each (every projection is the same product and sum; min and max are exact)."""
    p = xs[None] * nx[:, None] + ys[None] * ny[:, None]  # (E, V, P)
    return p.amin(1), p.amax(1)


def sat_intersects(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """:func:`convex_intersects_dense` of P pairs in four passes: the normals of the first two edges of ``a`` (the
    two directions of a box), of ``b``, then the remaining normals of each; a pair that a pass separates leaves
    before the next one.

    Each axis is projected with the same arithmetic as the dense test (``x * nx + y * ny``, exact min / max) and a
    pair is separated iff some axis of the full set separates it, so every answer is the dense test's bit for bit.
    The polygons are held as (V, P) coordinate columns and a pass is a handful of ops over its (axes, vertices, P)
    projections (reductions over tiny trailing dims cost several times more; one op per vertex and axis cost the
    kernel launches).

    Args:
        a: (P, Va, 2), b: (P, Vb, 2) convex polygons (vertices in order).

    Returns:
        (P,) bool, touching counts as intersecting.
    """
    out = torch.zeros(a.shape[0], dtype=torch.bool, device=a.device)
    if a.shape[0] == 0:
        return out
    cols = [c.t().contiguous() for c in (a[..., 0], a[..., 1], b[..., 0], b[..., 1])]  # (V, P) each
    alive = torch.arange(a.shape[0], device=a.device)  # pairs no axis has separated yet
    na, nb = a.shape[1], b.shape[1]
    for which, edges in ((0, [0, 1]), (1, [0, 1]), (0, list(range(2, na))), (1, list(range(2, nb)))):
        if not edges:
            continue
        ax, ay, bx, by = cols
        nx, ny = _edge_normals(*((ax, ay) if which == 0 else (bx, by)), edges)  # (E, P)
        a_lo, a_hi = _extents(ax, ay, nx, ny)
        b_lo, b_hi = _extents(bx, by, nx, ny)
        sep = (((a_hi < b_lo) | (b_hi < a_lo)) & ~((nx == 0) & (ny == 0))).any(0)  # a zero axis never separates
        keep = flat_nonzero(~sep)
        if len(keep) == 0:
            return out
        if len(keep) < len(alive):
            alive, cols = alive.index_select(0, keep), [c.index_select(1, keep) for c in cols]
    out[alive] = True
    return out


ROW_BLOCK = 2048  # (pair) rows per block of the box levels' gathers: ~1 MB per gathered block
_ALL_FOUR = 0x01010101  # four true bools (bytes 1, 1, 1, 1) read as one int32


def _packed_overlap(ego: torch.Tensor, obj: torch.Tensor) -> torch.Tensor:
    """Whether axis-aligned boxes overlap, from packed bounds (..., 4): ego boxes as [hi_x, hi_y, -lo_x, -lo_y],
    object boxes as [lo_x, lo_y, -hi_x, -hi_y] (broadcast against each other) -> (...) bool.

    Two boxes overlap iff hi_e >= lo_o and hi_o >= lo_e per axis, i.e. iff every ego component is >= the object's
    (negation is exact, so this is the same comparison). The four answers are read as one int32: a reduction over a
    trailing dim of 4 costs several times more than the comparison itself.
    """
    return (ego >= obj).view(torch.int32).squeeze(-1) == _ALL_FOUR


def _pack(lo: torch.Tensor, hi: torch.Tensor, ego: bool) -> torch.Tensor:
    """(..., 2) bounds -> (..., 4) packed bounds of :func:`_packed_overlap` (ego: [hi, -lo]; object: [lo, -hi])."""
    return torch.cat([hi, -lo], -1) if ego else torch.cat([lo, -hi], -1)


def _fill_where_not(packed: torch.Tensor, keep: torch.Tensor, fill: float) -> torch.Tensor:
    """(..., 4) packed bounds with the boxes where ``keep`` (...) is false set to ``fill`` (-inf for ego boxes, +inf
    for object boxes: such a box overlaps nothing). The mask is expanded to the bounds' shape first: ``where`` with a
    trailing broadcast dim is several times slower."""
    return torch.where(keep[..., None].expand(packed.shape).contiguous(), packed, fill)


def _pad_steps(packed: torch.Tensor, steps: int, fill: float) -> torch.Tensor:
    """(R, T, 4) packed bounds padded with empty boxes (``fill``) to ``steps`` >= T steps along axis 1, contiguous."""
    pad = steps - packed.shape[1]
    if pad == 0:
        return packed.contiguous()
    return torch.cat([packed, packed.new_full((packed.shape[0], pad, 4), fill)], 1)


def _row_overlap(a: torch.Tensor, ia: torch.Tensor, b: torch.Tensor, ib: torch.Tensor) -> torch.Tensor:
    """Whether boxes overlap, row against row: ``a`` (ego) / ``b`` (objects) are (R, W, 4) packed bounds; rows ``ia``
    of ``a`` against rows ``ib`` of ``b`` -> (P, W) bool.

    Whole rows are gathered (contiguous copies, faster than gathering single coordinates), ``ROW_BLOCK`` pairs at a
    time: the gathered blocks stay in cache and their memory is reused, where one gather of all pairs (tens of MB in
    a dense call) costs more in fresh pages than in copying (the TTC search 20 % slower on the dense scenes).
    """
    n = len(ia)
    if n <= ROW_BLOCK:
        return _packed_overlap(a.index_select(0, ia), b.index_select(0, ib))
    out = torch.empty((n, a.shape[1]), dtype=torch.bool, device=a.device)
    for s in range(0, n, ROW_BLOCK):
        e = s + ROW_BLOCK
        out[s:e] = _packed_overlap(a.index_select(0, ia[s:e]), b.index_select(0, ib[s:e]))
    return out


def _earliest(key: torch.Tensor, step: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per key in [0, size): whether any (key, step) hit names it, and its earliest step (size,) each."""
    big = torch.iinfo(torch.long).max
    win = torch.full((size,), big, dtype=torch.long, device=step.device).scatter_reduce_(0, key, step, reduce="amin")
    return win != big, win


SMALL_CONTACT_TABLE = 200_000  # (scene, proposal, object, step) boxes up to which one dense box test is cheapest


def first_contacts(
    ego,
    obj: torch.Tensor,
    valid: torch.Tensor,
    frames: torch.Tensor | None = None,
    ego_box: tuple | None = None,
    obj_box: tuple | None = None,
    step_mask: torch.Tensor | None = None,
    chunk: int = 16,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per (scene, proposal, object): whether the ego polygon ever intersects the object, and the first step it does.

    navsim's NC and TTC put an object on a permanent ignore list at its first contact, so only the first contact of
    each (proposal, object) pair matters. Candidates come from a three-level broad phase, without a (B, K, T, A)
    tensor: the boxes swept by every proposal and every object over the whole horizon ((B, K, A)), then over ``chunk``
    consecutive steps (for the surviving triples only), then the per-step boxes of the surviving (triple, chunk)
    pairs. The exact separating-axis test (:func:`sat_intersects`) then runs in rounds over each triple's candidate
    steps in time order (windows of 1, 2, 4, ... steps), and a triple leaves at the first window with a hit, its
    earliest hit there being its first contact. The box levels only drop pairs whose per-step axis-aligned boxes are
    disjoint, so the result is that of testing every pair at every step.

    Args:
        ego: (B, K, T, 4, 2) ego polygons of K proposals in each of B scenes, or a function (scene, proposal, step)
            index tensors -> (P, 4, 2) polygons that builds only the candidate pairs' polygons (then ``ego_box`` is
            required). obj: (B, F, A, 4, 2) object polygons per frame; valid: (B, F, A). frames: (T,) the object
            frame each ego step meets (default: step t, frame t).
        ego_box / obj_box: their :func:`corner_box` bounds, (B, K, T, 2) / (B, F, A, 2) each, if the caller has them.
        step_mask: (B, K, T) bool, steps that may count (default all).
        chunk: steps per swept box of the first level (a speed knob; the result does not depend on it).

    Returns:
        has (B, K, A) bool, first (B, K, A) long step index (0 where none).
    """
    emin, emax = corner_box(ego) if ego_box is None else ego_box  # (B, K, T, 2)
    b, k, t = emin.shape[:3]
    a_n = obj.shape[2]
    first = torch.zeros((b, k, a_n), dtype=torch.long, device=emin.device)
    has = torch.zeros((b, k, a_n), dtype=torch.bool, device=emin.device)
    if a_n == 0 or k == 0:
        return has, first
    omin, omax = corner_box(obj) if obj_box is None else obj_box  # (B, F, A, 2)
    # packed bounds (:func:`_packed_overlap`); an absent object (and a masked ego step) is an empty box, so no box
    # test below can pass for it. Objects object-major (B, A, F, 4), then the frames each step meets: (B, A, T, 4)
    # (only the bounds are gathered per step; the polygons of the few candidate pairs below)
    o_pk = _fill_where_not(_pack(omin, omax, ego=False), valid, torch.inf).transpose(1, 2)
    o_pk = o_pk[:, :, :t] if frames is None else o_pk.index_select(2, frames)
    e_pk = _pack(emin, emax, ego=True)  # (B, K, T, 4)
    if step_mask is not None:
        e_pk = _fill_where_not(e_pk, step_mask, -torch.inf)
    n_frames = obj.shape[1]
    obj_flat = obj.reshape(-1, 8)  # (B * F * A, 8) object corners
    ego_flat = None if callable(ego) else ego.reshape(-1, 8)  # (B * K * T, 8) ego corners

    def object_rows(bi, ti, ai):  # rows of obj_flat of candidate (scene, step, object) pairs
        return (bi * n_frames + (ti if frames is None else frames.index_select(0, ti))) * a_n + ai

    def exact(bi, ki, ti, ai):  # the separating-axis test of candidate (scene, proposal, step, object) pairs
        polys = ego(bi, ki, ti) if callable(ego) else ego_flat.index_select(0, (bi * k + ki) * t + ti).view(-1, 4, 2)
        return sat_intersects(polys, obj_flat.index_select(0, object_rows(bi, ti, ai)).view(-1, 4, 2))

    if b * k * a_n * t <= SMALL_CONTACT_TABLE:
        # few boxes (PDM-Closed's 15 proposals): the per-step box test as one dense table and every candidate exact;
        # the levels and rounds below only skip work, so both give the same first contacts
        overlap = _packed_overlap(e_pk[:, :, None], o_pk[:, None])  # (B, K, A, T)
        bc, kc, ac, tc = nonzero(overlap)
        if len(bc):
            hit = exact(bc, kc, tc, ac)
            has_flat, win = _earliest(((bc * k + kc) * a_n + ac)[hit], tc[hit], b * k * a_n)
            has = has_flat.view(b, k, a_n)
            first = torch.where(has, win.view(b, k, a_n), first)
        return has, first
    # the step axis padded to whole chunks with empty boxes and made contiguous per ego proposal and per object, so a
    # chunk of steps is one row: ego (B * K * C, chunk, 4), objects (B * A * C, chunk, 4)
    n_chunks = -(-t // chunk)
    e_steps = _pad_steps(e_pk.reshape(b * k, t, 4), n_chunks * chunk, -torch.inf).view(-1, chunk, 4)
    o_steps = _pad_steps(o_pk.reshape(b * a_n, t, 4), n_chunks * chunk, torch.inf).view(-1, chunk, 4)
    # the boxes swept per chunk of steps (B * K, C, 4) / (B * A, C, 4), and over the whole horizon, from those: every
    # ego component is an upper bound (max), every object component a lower bound (min)
    e_chunks, o_chunks = e_steps.amax(1).view(b * k, n_chunks, 4), o_steps.amin(1).view(b * a_n, n_chunks, 4)
    e_whole, o_whole = e_chunks.amax(1).view(b, k, 4), o_chunks.amin(1).view(b, a_n, 4)
    # level 0: the whole horizon, (B, K, A); in dense scenes ~15 % of the triples survive
    bi, ki, ai = nonzero(_packed_overlap(e_whole[:, :, None], o_whole[:, None]))  # (P0,) each
    if len(bi) == 0:
        return has, first
    # level 1: the chunks, for the surviving triples only; (P0, C)
    e_row, o_row = bi * k + ki, bi * a_n + ai  # (P0,)
    pi, ci = nonzero(_row_overlap(e_chunks, e_row, o_chunks, o_row))  # chunks ascend within a triple
    if len(pi) == 0:
        return has, first
    bi, ki, ai = (x.index_select(0, pi) for x in (bi, ki, ai))
    e_row, o_row = (x.index_select(0, pi) * n_chunks + ci for x in (e_row, o_row))  # (P1,) rows of the chunks
    # level 2: the per-step boxes of those chunks, (P1, chunk); padded steps never overlap
    pi, si = nonzero(_row_overlap(e_steps, e_row, o_steps, o_row))
    bc, kc, ac = (x.index_select(0, pi) for x in (bi, ki, ai))
    tc = ci.index_select(0, pi) * chunk + si  # candidate pairs (P,)
    if len(bc) == 0:
        return has, first
    # the candidates are in (triple, step) order already: triples come out of level 0 in (b, k, a) order, chunks
    # ascend within a triple and steps within a chunk, so each triple's candidates are one run in time order
    triple = (bc * k + kc) * a_n + ac
    _, counts = torch.unique_consecutive(triple, return_counts=True)  # (R,) candidates per run (triple)
    run_start = torch.cumsum(counts, 0) - counts
    run_triple = triple.index_select(0, run_start)  # (R,)
    o_rows = object_rows(bc, tc, ac)  # (P,), once for the rounds
    e_rows = None if callable(ego) else (bc * k + kc) * t + tc  # (P,) rows of ego_flat
    alive = torch.arange(len(counts), device=triple.device)  # runs whose triple has no contact yet
    run_done = torch.zeros(len(counts), dtype=torch.bool, device=triple.device)
    done = torch.zeros(b * k * a_n, dtype=torch.bool, device=emin.device)
    flat_first = first.view(-1)
    lo, width, longest = 0, 1, int(counts.max())
    while lo < longest and len(alive):
        n_alive = counts.index_select(0, alive)
        alive = alive.index_select(0, flat_nonzero(n_alive > lo))
        take = torch.clamp(counts.index_select(0, alive), max=lo + width) - lo  # (R',) each run's candidates here
        run_of = torch.repeat_interleave(alive, take)
        within = torch.arange(len(run_of), device=triple.device) - torch.repeat_interleave(
            torch.cumsum(take, 0) - take, take
        )
        sel = run_start.index_select(0, run_of) + lo + within  # candidates ranked lo .. lo + width - 1 in their run
        if e_rows is None:
            polys = ego(bc.index_select(0, sel), kc.index_select(0, sel), tc.index_select(0, sel))  # (P', 4, 2)
        else:
            polys = ego_flat.index_select(0, e_rows.index_select(0, sel)).view(-1, 4, 2)
        hit = flat_nonzero(sat_intersects(polys, obj_flat.index_select(0, o_rows.index_select(0, sel)).view(-1, 4, 2)))
        if len(hit):
            # a run's first hit in this window is its first contact (the window's candidates ascend in time and the
            # windows before had none): where the run id of the hits changes
            hit_run = run_of.index_select(0, hit)
            head = torch.ones(len(hit), dtype=torch.bool, device=hit.device)
            head[1:] = hit_run[1:] != hit_run[:-1]
            head = flat_nonzero(head)
            runs = hit_run.index_select(0, head)
            won = run_triple.index_select(0, runs)
            flat_first[won] = tc.index_select(0, sel.index_select(0, hit.index_select(0, head)))
            done[won] = True
            run_done[runs] = True
            alive = alive.index_select(0, flat_nonzero(~run_done.index_select(0, alive)))
        lo, width = lo + width, width * 2
    has = done.view(b, k, a_n)
    return has, first
