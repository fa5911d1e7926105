"""Route correction, starting lane, Dijkstra centreline and the drivable-area map of navsim's PDM-Closed.

Mirrors navsim …/pdm_planner/utils/route_utils.py, graph_search/{bfs_roadblock,dijkstra}.py and
abstract_pdm_planner.py (@v1.1), including their tie-breaking by order.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import shapely
from shapely.geometry import Point

from prodrive.scoring.road_graph import GraphBlock, GraphLane, RoadGraph


def _normalize(a):
    return np.arctan2(np.sin(a), np.cos(a))


def roadblock_candidates(
    pose: np.ndarray,
    graph: RoadGraph,
    route_ids: list[str],
    heading_thresh: float = np.pi / 4,
    displacement_thresh: float = 3.0,
) -> tuple[GraphBlock, list[GraphBlock]]:
    """navsim ``get_current_roadblock_candidates``: the most promising roadblock at the rear axle and its candidates."""
    rb, rbc = graph.proximal_blocks((pose[0], pose[1]), 1.0)
    cands = rb + rbc
    if not cands:
        for conn in (False, True):
            b = graph.nearest_block((pose[0], pose[1]), conn)
            if b is not None:
                cands.append(b)
    on_route, on_err, other, other_err, disp_all = [], [], [], [], []
    for block in cands:
        lane_disp = np.inf
        for lid in block.lane_ids:
            lane = graph.lanes[lid]
            dist = ((lane.xy - pose[None, :2]) ** 2.0).sum(axis=-1) ** 0.5
            i = int(np.argmin(dist))
            herr = np.abs(_normalize(lane.headings[i] - pose[2]))
            derr = dist[i]
            if derr < lane_disp:
                lane_disp = derr
            if herr < heading_thresh and derr < displacement_thresh:
                if block.id in route_ids:
                    on_route.append(block)
                    on_err.append(derr)
                else:
                    other.append(block)
                    other_err.append(derr)
        disp_all.append(lane_disp)
    if on_route:
        return on_route[int(np.argmin(on_err))], on_route
    if other:
        return other[int(np.argmin(other_err))], other
    return cands[int(np.argmin(disp_all))], cands


def bfs_roadblocks(
    graph: RoadGraph, start_id: str, targets: list[str], max_depth: int, forward: bool
) -> tuple[list[str], bool]:
    """navsim ``BreadthFirstSearchRoadBlock.search``: (path ids, found)."""
    start = graph.blocks[start_id]
    queue = deque([start, None])
    parent: dict[str, GraphBlock | None] = {f"{start.id}_1": None}
    end, end_depth, depth, found = start, 1, 1, False
    while queue:
        cur = queue.popleft()
        if depth > max_depth:
            break
        if cur is None:
            depth += 1
            queue.append(None)
            if queue[0] is None:
                break
            continue
        if cur.id in targets and depth <= max_depth:
            end, end_depth, found = cur, depth, True
            break
        for nid in cur.outgoing if forward else cur.incoming:
            nxt = graph.blocks.get(nid)
            if nxt is None:
                continue
            queue.append(nxt)
            parent[f"{nxt.id}_{depth + 1}"] = cur
            end, end_depth = nxt, depth + 1
    path = [end.id]
    d = end_depth
    while parent.get(f"{end.id}_{d}") is not None:
        end = parent[f"{end.id}_{d}"]
        path.append(end.id)
        d -= 1
    if forward:
        path.reverse()
    return path, found


def _remove_loops(graph: RoadGraph, ids: list[str]) -> list[str]:
    seen: list = []
    loop_idx = None
    for idx, rid in enumerate(ids):
        block = graph.blocks[rid]
        if not block.is_connector:
            continue
        if not seen:
            seen.append(block.polygon)
            continue
        for g in seen:
            if g.intersects(block.polygon) and g.intersection(block.polygon).area > 1:
                loop_idx = idx
                break
        if loop_idx:
            break
        seen.append(block.polygon)
    return ids[:loop_idx] if loop_idx else ids


def correct_route(pose: np.ndarray, graph: RoadGraph, route_ids: list[str]) -> list[str]:
    """navsim ``route_roadblock_correction`` (backward/forward BFS, missing links, loops)."""
    route_ids = [r for r in dict.fromkeys(route_ids) if r in graph.blocks]
    start, cands = roadblock_candidates(pose, graph, route_ids)
    cand_ids = [b.id for b in cands]
    ids = list(route_ids)
    if start.id not in ids and ids:
        path, ok = bfs_roadblocks(graph, ids[0], cand_ids, 15, forward=False)
        if ok:
            ids[:0] = path[:-1]
        else:
            path, ok = bfs_roadblocks(graph, start.id, ids[:3], 30, forward=True)
            if ok:
                end_idx = int(np.argmax(np.array(ids) == path[-1]))
                ids = ids[end_idx + 1 :]
                ids[:0] = path
    to_insert = {}
    for i in range(len(ids) - 1):
        if ids[i] in graph.blocks[ids[i + 1]].incoming:
            continue
        path, ok = bfs_roadblocks(graph, ids[i], [ids[i + 1]], 30, forward=True)
        if ok and path and len(path) >= 3:
            to_insert[i] = path[1:-1]
    offset = 1
    for i, path in to_insert.items():
        ids[i + offset : i + offset] = path
        offset += len(path)
    return _remove_loops(graph, ids)


def route_lane_dict(graph: RoadGraph, route_ids: list[str]) -> dict[str, GraphLane]:
    out = {}
    for rid in dict.fromkeys(route_ids):
        for lid in graph.blocks[rid].lane_ids:
            out[lid] = graph.lanes[lid]
    return out


def starting_lane(
    rear: np.ndarray,
    center: np.ndarray,
    footprint,
    route_lanes: dict[str, GraphLane],
    drivable_tokens_at_rear: list[str],
) -> GraphLane:
    """navsim ``_get_starting_lane``: lowest heading error among on-route lanes at the rear axle, else fallbacks."""
    lanes, errs = [], []
    for tok in drivable_tokens_at_rear:
        if tok in route_lanes:
            lane = route_lanes[tok]
            d = ((rear[None, :2] - lane.xy) ** 2).sum(axis=-1) ** 0.5
            errs.append(np.abs(_normalize(lane.headings[int(np.argmin(d))] - rear[2])))
            lanes.append(lane)
    if lanes:
        return lanes[int(np.argmin(np.abs(errs)))]
    best, best_d = None, np.inf
    pt = Point(center[0], center[1])
    for lane in route_lanes.values():
        if lane.polygon.contains(pt):
            return lane
        d = lane.polygon.distance(footprint)
        if d < best_d:
            best, best_d = lane, d
    return best


def dijkstra_lanes(
    start: GraphLane, graph: RoadGraph, candidate_ids: list[str], target_block: str
) -> tuple[list[GraphLane], bool]:
    """navsim ``Dijkstra.search`` on the lane graph restricted to route lanes (edge cost = baseline length)."""
    queue, frontier, dist, depth = [start], [start.id], [1], [1]
    parent: dict[str, GraphLane | None] = {start.id: None}
    expanded, expanded_id, expanded_dist, expanded_depth = [], [], [], []
    end, found = start, False
    cand = set(candidate_ids)
    while queue:
        d, idx = min((v, i) for i, v in enumerate(dist))
        cur, cur_depth = queue[idx], depth[idx]
        del dist[idx], queue[idx], frontier[idx], depth[idx]
        if cur.roadblock_id == target_block:
            end, found = cur, True
            break
        expanded.append(cur)
        expanded_id.append(cur.id)
        expanded_dist.append(d)
        expanded_depth.append(cur_depth)
        for nid in cur.outgoing:
            if nid not in cand or nid not in graph.lanes:
                continue
            nxt = graph.lanes[nid]
            alt = d + nxt.length
            if nid not in expanded_id and nid not in frontier:
                parent[nid] = cur
                queue.append(nxt)
                frontier.append(nid)
                dist.append(alt)
                depth.append(cur_depth + 1)
                end = nxt
            elif nid in frontier:
                j = frontier.index(nid)
                if alt < dist[j]:
                    parent[nid] = cur
                    dist[j] = alt
                    depth[j] = cur_depth + 1
    if not found:
        md = max(expanded_depth)
        at = [i for i, v in enumerate(expanded_depth) if v == md]
        _, k = min((expanded_dist[i], n) for n, i in enumerate(at))
        end = expanded[at[k]]
    path = [end]
    while parent[end.id] is not None:
        end = parent[end.id]
        path.append(end)
    path.reverse()
    return path, found


def centerline_points(
    lane: GraphLane, graph: RoadGraph, route_ids: list[str], route_lanes: dict[str, GraphLane], search_depth: int = 30
) -> np.ndarray:
    """(N, 3) x, y, heading of the concatenated baselines of the Dijkstra lane sequence (joints kept)."""
    start_idx = int(np.argmax(np.array(route_ids) == lane.roadblock_id))
    window = route_ids[start_idx : start_idx + search_depth]
    plan, _ = dijkstra_lanes(lane, graph, list(route_lanes), window[-1])
    return np.concatenate([np.concatenate([ln.xy, ln.headings[:, None]], axis=1) for ln in plan])


def drivable_area(graph: RoadGraph, center: np.ndarray, radius: float = 100.0) -> list[tuple[str, str, object]]:
    """navsim ``PDMDrivableMap.from_simulation``: (token, type, polygon) in navsim's order."""
    rb, rbc = graph.proximal_blocks((center[0], center[1]), radius)
    inter, car = graph.proximal_areas((center[0], center[1]), radius)
    out = [(b.id, "ROADBLOCK", b.polygon) for b in rb]
    for b in rb:
        out += [(lid, "LANE", graph.lanes[lid].polygon) for lid in b.lane_ids]
    for b in rbc:
        out += [(lid, "LANE_CONNECTOR", graph.lanes[lid].polygon) for lid in b.lane_ids]
    out += [(i, "INTERSECTION", p) for i, p in inter]
    out += [(i, "CARPARK_AREA", p) for i, p in car]
    return out


def tokens_intersecting(items: list[tuple[str, str, object]], point: np.ndarray) -> list[str]:
    """Tokens whose polygon intersects a point, in STRtree order (as navsim's occupancy-map ``intersects``)."""
    tree = shapely.STRtree([p for _, _, p in items], node_capacity=10)
    idx = tree.query(shapely.Point(point[0], point[1]), predicate="intersects")
    return [items[int(i)][0] for i in idx]
