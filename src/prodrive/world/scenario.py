"""One log of the synthetic world: a tile, background traffic, scripted events, pedestrians and the expert ego."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from prodrive.datatypes.vehicle import PACIFICA
from prodrive.geometry.polyline import PolylinePath
from prodrive.maps.api import MapAPI
from prodrive.world.agents import IND_HAZARD, IND_LEFT, IND_RIGHT, LaneChange, PathFollower, TrackRecord
from prodrive.world.network import Direction
from prodrive.world.simulation import (
    DT,
    EXPERT_ANTICIPATION,
    DriverStyle,
    EgoExpert,
    advance,
    curve_inside_cap,
    path_speed_caps,
    simulate,
    turn_speed_caps,
)
from prodrive.world.tiles import Tile

#: How traffic ahead brakes: "once" (the leader of a ``lead_brake`` event brakes hard once, to a stop or a crawl, then
#: drives on; background cars keep their desired speed; every world before the option) or "stop_and_go" (that leader
#: brakes again and again through the log, :func:`_stop_and_go_leader`, and every background car's desired speed
#: dips again and again, :func:`draw_slowdowns`: the ego's acceleration reverses within the 4 s a scene plans).
LEADER_BRAKING = ("once", "stop_and_go")

#: Which events each family can host.
FAMILY_EVENTS: dict[str, tuple[str, ...]] = {
    "straight": ("lead_brake", "cut_in", "stopped_vehicle", "jaywalk", "static_objects"),
    "curve": ("lead_brake", "cut_in", "jaywalk", "static_objects"),
    "t_junction": ("crossing_traffic", "ped_crosswalk"),
    "cross_junction": ("crossing_traffic", "ped_crosswalk"),
    "carpark": ("pull_out", "lead_brake"),
}
_PALETTE = [
    (200, 30, 30),
    (30, 60, 160),
    (230, 230, 230),
    (40, 40, 40),
    (150, 150, 160),
    (20, 110, 60),
    (220, 180, 40),
    (120, 70, 30),
    (90, 20, 90),
    (60, 140, 200),
]


def hex_token(rng: np.random.Generator) -> str:
    return "".join(f"{int(b):02x}" for b in rng.integers(0, 256, size=8))


@dataclass
class LogWorld:
    """Everything simulated for one log (10 Hz)."""

    tile: Tile
    events: list[str]
    ego_states: np.ndarray  # (S, 5) x, y, heading, v, a of the rear axle, global
    tracks: list[TrackRecord]
    route_path: PolylinePath
    num_steps: int
    info: dict = field(default_factory=dict)


def lane_sequence_path(api: MapAPI, lane_ids: list[int]) -> tuple[PolylinePath, list[tuple[float, float, str]]]:
    """Concatenated baselines of a lane/connector sequence, and each element's (s_start, s_end, id)."""
    pts: list[np.ndarray] = []
    spans = []
    s = 0.0
    for lid in lane_ids:
        obj = api.lane_or_connector(str(lid))
        bl = obj.baseline if not pts else obj.baseline[1:]
        seg = np.concatenate([pts[-1][-1:], bl]) if pts else bl
        length = float(np.hypot(*np.diff(seg, axis=0).T).sum())
        spans.append((s, s + length, str(lid)))
        s += length
        pts.append(bl)
    return PolylinePath.from_points(np.concatenate(pts)), spans


def speed_limits_and_stop_lines(api: MapAPI, tile: Tile, spans: list[tuple[float, float, str]]):
    """Lane speed limits as (s_start, s_end, v_max) and signalised stop lines as (s, connector id) along a lane path.

    The stop line sits 0.5 m before the connector (the junction mouth), where the tile draws it.
    """
    caps, stops = [], []
    for s0, s1, lid in spans:
        obj = api.lane_or_connector(lid)
        if np.isfinite(obj.speed_limit_mps):
            caps.append((s0, s1, obj.speed_limit_mps))
        if obj.is_connector and int(lid) in tile.lights:
            stops.append((s0 - 0.5, int(lid)))
    return caps, stops


# [s] when the ego's signal group turns green, relative to the ego's arrival at its stop line at the start speed
EGO_GREEN_WINDOW = (-4.0, 6.0)


def phase_ego_green(
    rng: np.random.Generator, tile: Tile, stops: list[tuple[float, int]], s_ego: float, v_ego: float
) -> Tile:
    """The tile with its fixed-time plan shifted so that the ego's group turns green within
    :data:`EGO_GREEN_WINDOW` of the ego's front bumper (at ``s_ego`` on its route) reaching its stop line at ``v_ego``
    (docs/world.md, "Signals and junction turns").

    Real junction logs are mostly driven through: the ego arrives at a green or waits a few seconds, then crosses or
    turns. Before 2026-12-21 the offset was random and each arm's green 7-10 s of a 24-44 s cycle, so the ego of
    most junction logs queued out the 30 s log at a red light and its turn came after the log ended: the curated
    test split of the ``small`` world held no junction turn at all.
    """
    if not stops:
        return tile
    s_stop, conn = stops[0]
    t_green = max(0.0, s_stop - s_ego) / max(v_ego, 1.0) + float(rng.uniform(*EGO_GREEN_WINDOW))
    slot = tile.green_time + tile.all_red_time
    cycle = slot * tile.num_signal_groups
    # is_red: green while ((t + offset) mod cycle) / slot lies in [g, g + green / slot) for the ego's group g
    return replace(tile, signal_offset=float((tile.lights[conn] * slot - t_green) % cycle))


def _new_record(
    rng: np.random.Generator, category: str, steps: int, size: tuple[float, float, float], scripted: bool
) -> TrackRecord:
    color = (
        _PALETTE[int(rng.integers(len(_PALETTE)))]
        if category == "vehicle"
        else (
            (int(rng.integers(40, 200)), int(rng.integers(40, 200)), int(rng.integers(40, 200)))
            if category == "pedestrian"
            else (255, 120, 0)
        )
    )
    return TrackRecord(
        hex_token(rng),
        category,
        *size,
        xyhv=np.zeros((steps, 4)),
        valid=np.zeros(steps, dtype=bool),
        accel=np.zeros(steps),
        indicator=np.zeros(steps, dtype=np.int8),
        color=color,
        scripted=scripted,
    )


def _vehicle_size(rng: np.random.Generator) -> tuple[float, float, float]:
    if rng.random() < 0.08:
        return float(rng.uniform(8.0, 11.0)), 2.5, float(rng.uniform(2.8, 3.3))
    return float(rng.uniform(4.3, 5.1)), float(rng.uniform(1.8, 2.05)), float(rng.uniform(1.45, 1.85))


def _drive(
    record: TrackRecord,
    pf: PathFollower,
    s: float,
    v: float,
    n_range: range,
    control,
    jerk_down: float,
    jerk_up: float,
    record_if,
    end_of_path: str = "skip",
) -> None:
    """The one integrator of scripted actors: from step ``n_range[0]``, at (s, v) along ``pf.path``.

    Each step records the pose where ``record_if(n, s)`` holds, asks ``control(n, t, v)`` for the commanded
    acceleration (None: hold still, acceleration 0), limits its rate to ``jerk_down`` / ``jerk_up`` [m/s^3] and advances
    with :func:`~prodrive.world.simulation.advance` (the commanded value is kept at rest). ``end_of_path``: ``stop``
    ends the record (invalid from there on) once the actor is within 1 m of the path's end; ``skip`` lets
    ``record_if`` decide.
    """
    a = 0.0
    for n in n_range:
        t = n * DT
        pf.s, pf.v = s, v
        if end_of_path == "stop" and s >= pf.path.length - 1.0:
            record.valid[n:] = False
            return
        if record_if(n, s):
            p = pf.pose(t)
            record.xyhv[n] = (p[0], p[1], p[2], v)
            record.valid[n] = True
            record.accel[n] = a
        a_cmd = control(n, t, v)
        a = 0.0 if a_cmd is None else float(np.clip(a_cmd, a - jerk_down * DT, a + jerk_up * DT))
        s, v, a = advance(s, v, a, release_at_rest=False)


def _script(
    record: TrackRecord,
    path: PolylinePath,
    s0: float,
    v0: float,
    v_des: float,
    steps: int,
    accel_fn=None,
    lane_change: LaneChange | None = None,
    start_step: int = 0,
    end_s: float | None = None,
) -> TrackRecord:
    """Fill ``record`` by driving ``path`` open-loop: accel_fn(t, v) -> a (None: cruise to v_des); still before
    ``start_step``; recorded while short of ``end_s`` (default: 1 m before the path's end)."""
    pf = PathFollower(record, path, s0, v0, v_des, lane_change=lane_change)
    stop_s = end_s if end_s is not None else path.length - 1.0

    def control(n, t, v):
        a_cmd = accel_fn(t, v) if accel_fn is not None else None
        if a_cmd is None:
            a_cmd = float(np.clip(0.8 * (v_des - v), -2.0, 1.2))
        return a_cmd if n >= start_step else None

    _drive(record, pf, s0, v0, range(steps), control, 5.0, 3.0, lambda n, s: n >= start_step and s < stop_s)
    return record


def _static(rng, category, steps, size, pose, color=None) -> TrackRecord:
    r = _new_record(rng, category, steps, size, scripted=True)
    r.xyhv[:] = (pose[0], pose[1], pose[2], 0.0)
    r.valid[:] = True
    if color is not None:
        r.color = color
    return r


def _walker(
    rng, steps: int, waypoints: np.ndarray, speed: float, t_start: float, wait_heading: float | None = None
) -> TrackRecord:
    """A pedestrian standing at ``waypoints[0]`` (facing ``wait_heading``) until ``t_start``, then walking the
    polyline.
    """
    r = _new_record(
        rng,
        "pedestrian",
        steps,
        (float(rng.uniform(0.55, 0.8)), float(rng.uniform(0.55, 0.8)), float(rng.uniform(1.55, 1.9))),
        True,
    )
    path = PolylinePath.from_points(waypoints)
    for n in range(steps):
        t = n * DT
        s = max(0.0, (t - t_start) * speed)
        if s > path.length:
            continue
        p = path.interpolate(s)
        h = p[2] if (t >= t_start or wait_heading is None) else wait_heading
        r.xyhv[n] = (p[0], p[1], h, speed if t >= t_start else 0.0)
        r.valid[n] = True
    return r


@dataclass
class EventContext:
    """What an event builder reads (the tile, the ego's route and start) and writes (scripted actors, info, whether
    background traffic must keep the ego's lane ahead clear)."""

    rng: np.random.Generator
    tile: Tile
    api: MapAPI
    events: list[str]
    steps: int
    route_path: PolylinePath
    ego_dir: Direction | None  # the ego's travel direction on straight families
    ego_k: int  # the ego's lane index in it
    adjacent: dict[int, PolylinePath]  # lane index -> lane baseline (straight families)
    v_ego: float
    ego_center_s: float  # ego box centre along route_path at t = 0
    leader_braking: str = "once"  # how a lead_brake leader brakes: LEADER_BRAKING
    scripted: list[TrackRecord] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    clear_ahead: bool = False

    @property
    def duration(self) -> float:
        return self.steps * DT

    @property
    def junction(self) -> bool:
        return self.tile.junction is not None

    def ego_s_at(self, t: float) -> float:
        """Rough forecast of the ego's progress, for placing actors."""
        return self.ego_center_s + self.v_ego * t


def _lead_brake(c: EventContext) -> None:
    """A leader ahead in the ego's lane brakes hard (to a stop or a crawl), holds, then drives on; with
    ``c.leader_braking == "stop_and_go"`` it does so again and again (:func:`_stop_and_go_leader`)."""
    if c.leader_braking == "stop_and_go":
        _stop_and_go_leader(c)
        return
    rng = c.rng
    c.clear_ahead = True
    t_b = float(rng.uniform(2.5, min(12.0, c.duration - 4.0)))
    gap0 = c.v_ego * float(rng.uniform(1.8, 2.6)) + 6.0
    decel = float(rng.uniform(3.0, 4.5))
    v_end = float(rng.choice([0.0, 0.0, c.v_ego * 0.3]))
    hold = float(rng.uniform(1.5, 4.0))
    state = {"phase": 0, "t_stop": None}

    def brake(t, v, t_b=t_b, decel=decel, v_end=v_end, hold=hold, st=state, vd=c.v_ego):
        if t < t_b:
            return None
        if st["t_stop"] is None and v > v_end + 0.05:
            return -decel
        if st["t_stop"] is None:
            st["t_stop"] = t
        if t < st["t_stop"] + hold:
            return float(np.clip(-2.0 * v + 0.0, -decel, 0.0)) if v_end == 0.0 else 0.0
        return float(np.clip(0.6 * (vd - v), -1.0, 1.0))

    rec = _new_record(rng, "vehicle", c.steps, _vehicle_size(rng), True)
    c.scripted.append(_script(rec, c.route_path, c.ego_center_s + gap0, c.v_ego, c.v_ego, c.steps, brake))
    c.info["lead_brake_time"] = t_b


#: [s] first brake onset of a stop-and-go leader after the log's start, and the cruise between one pull-away and the
#: next brake onset
STOP_AND_GO_FIRST = (1.5, 6.0)
STOP_AND_GO_GAP = (1.0, 5.0)


def _stop_and_go_leader(c: EventContext) -> None:
    """A leader in the ego's lane that brakes, holds and pulls away again and again through the log, as in a queue:
    each time it brakes at 2-4.5 m/s^2 to a stop (half the time), a crawl or 40-70 % of the ego's speed, holds there
    1-4 s (none after a slow-down), then accelerates at 0.8-1.8 m/s^2 to 40-90 % of the ego's start speed and
    cruises 1-5 s (:data:`STOP_AND_GO_GAP`) before the next onset (docs/world.md, "Stop-and-go traffic").

    Every onset is drawn from the leader's state, not the clock, so the ego's acceleration reverses several times a log
    at moments the ego status does not show in advance; brake lights (:meth:`TrackRecord.braking`) show each onset to
    the cameras.
    """
    rng = c.rng
    c.clear_ahead = True
    gap0 = c.v_ego * float(rng.uniform(1.8, 2.6)) + 6.0
    cycles = []
    for _ in range(8):  # more than a 30 s log can hold
        kind = rng.random()
        v_end = 0.0 if kind < 0.5 else float(rng.uniform(0.1, 0.25) if kind < 0.7 else rng.uniform(0.4, 0.7)) * c.v_ego
        cycles.append(
            {
                "decel": float(rng.uniform(2.0, 4.5)),
                "v_end": v_end,
                "hold": float(rng.uniform(1.0, 4.0)) if v_end < 0.3 * c.v_ego else 0.0,
                "accel": float(rng.uniform(0.8, 1.8)),
                "v_go": float(rng.uniform(0.4, 0.9)) * c.v_ego,
                "cruise": float(rng.uniform(*STOP_AND_GO_GAP)),
            }
        )
    t_first = float(rng.uniform(*STOP_AND_GO_FIRST))
    st = {"i": 0, "phase": "cruise", "t_next": t_first, "t_phase": 0.0, "v_des": c.v_ego}
    onsets: list[float] = []

    def control(t, v, cycles=cycles, st=st, onsets=onsets):
        cy = cycles[min(st["i"], len(cycles) - 1)]
        if st["phase"] == "cruise" and t >= st["t_next"] and st["i"] < len(cycles):
            # a slow-down always sheds at least 40 % of the speed it starts from
            st["phase"], st["t_phase"], st["v_end"] = "brake", t, min(cy["v_end"], 0.6 * v)
            onsets.append(round(t, 1))
        if st["phase"] == "brake":
            if v > st["v_end"] + 0.05:
                return -cy["decel"]
            st["phase"], st["t_phase"] = "hold", t
        if st["phase"] == "hold":
            if t < st["t_phase"] + cy["hold"]:
                return float(np.clip(-2.0 * v, -cy["decel"], 0.0)) if cy["v_end"] == 0.0 else 0.0
            st["phase"], st["v_des"] = "go", cy["v_go"]
        if st["phase"] == "go":
            if v < st["v_des"] - 0.3:
                return cy["accel"]
            st["phase"], st["t_next"] = "cruise", t + cy["cruise"]
            st["i"] += 1
        return float(np.clip(0.6 * (st["v_des"] - v), -1.0, 1.0))

    rec = _new_record(rng, "vehicle", c.steps, _vehicle_size(rng), True)
    c.scripted.append(_script(rec, c.route_path, c.ego_center_s + gap0, c.v_ego, c.v_ego, c.steps, control))
    c.info["lead_brake_time"] = t_first
    c.info["lead_brake_onsets"] = onsets


def _cut_in(c: EventContext) -> None:
    """A car on a neighbouring lane indicates and cuts in ahead of the ego, then drives on slower."""
    rng, ego_k = c.rng, c.ego_k
    side = ego_k + (1 if ego_k == 0 else int(rng.choice([-1, 1]))) if ego_k < c.ego_dir.num_lanes - 1 else ego_k - 1
    src = c.adjacent[side]
    t_ci = float(rng.uniform(3.0, min(10.0, c.duration - 5.0)))
    ahead = float(rng.uniform(8.0, 16.0)) + c.v_ego * 0.5
    s_src = c.ego_s_at(t_ci) + ahead - c.v_ego * 0.9 * t_ci
    rec = _new_record(rng, "vehicle", c.steps, _vehicle_size(rng), True)
    # drive on the source lane, then switch to the ego lane with a smooth lateral transition
    n_ci = int(t_ci / DT)
    _script(rec, src, s_src, c.v_ego * 0.9, c.v_ego * 0.9, n_ci)
    rec.indicator[max(0, n_ci - 20) : n_ci + 30] = IND_LEFT if side < ego_k else IND_RIGHT
    dst = c.adjacent[ego_k]
    p_ci = rec.xyhv[n_ci - 1]
    s_dst = float(dst.project(p_ci[None, :2])[0][0])
    lc = LaneChange(t0=t_ci, duration=3.0, offset0=c.tile.lane_width * (1 if side < ego_k else -1))
    slow = c.v_ego * float(rng.uniform(0.55, 0.8))
    # from t_ci the actor follows the ego lane, starting laterally on its source lane
    pf = PathFollower(rec, dst, s_dst, c.v_ego * 0.9, slow, lane_change=lc)
    _drive(
        rec,
        pf,
        s_dst,
        c.v_ego * 0.9,
        range(n_ci, c.steps),
        lambda n, t, v: float(np.clip(0.8 * (slow - v), -2.5, 1.0)),
        4.0,
        3.0,
        lambda n, s: True,
        end_of_path="stop",
    )
    c.scripted.append(rec)
    c.info["cut_in_time"] = t_ci


def _pull_out(c: EventContext) -> None:
    """A car leaves a car-park spot ahead of the ego (indicating) and merges into the ego's lane."""
    from prodrive.world.network import bezier

    rng, tile, steps = c.rng, c.tile, c.steps
    t_po = float(rng.uniform(3.0, min(9.0, c.duration - 5.0)))
    lane = PolylinePath.from_points(c.api.lanes[str(tile.ego_lane_ids[0])].baseline)
    target_s = c.ego_s_at(t_po) + float(rng.uniform(18.0, 28.0))
    # pick the spot closest behind the merge point
    spots = np.array(tile.parking_spots)
    s_spots = lane.project(spots[:, :2])[0]
    ok = np.nonzero(s_spots < target_s - 8.0)[0]
    k = int(ok[np.argmax(s_spots[ok])]) if len(ok) else int(np.argmin(s_spots))
    sp = spots[k]
    merge = lane.interpolate(max(target_s, s_spots[k] + 10.0))
    curve = bezier(sp[:2], float(sp[2]) + np.pi, merge[:2], float(merge[2]), num=20)
    cont = lane.interpolate(np.linspace(lane.project(merge[None, :2])[0][0], lane.length, 60))[:, :2]
    path = PolylinePath.from_points(
        np.concatenate([sp[:2][None] - 0.01 * np.array([np.cos(sp[2]), np.sin(sp[2])]), curve[1:], cont[1:]])
    )
    rec = _new_record(rng, "vehicle", steps, _vehicle_size(rng)[:2] + (1.6,), True)
    n_po = int(t_po / DT)
    _script(
        rec,
        path,
        0.0,
        0.0,
        c.v_ego * 0.6,
        steps,
        start_step=0,
        accel_fn=lambda t, v, t_po=t_po: None if t >= t_po else 0.0,
    )
    rec.indicator[max(0, n_po - 25) : n_po + 30] = IND_LEFT
    c.scripted.append(rec)
    for j, spot in enumerate(tile.parking_spots):
        if j != k and rng.random() < 0.6:
            c.scripted.append(_static(rng, "vehicle", steps, _vehicle_size(rng)[:2] + (1.6,), spot))
    c.info["pull_out_time"] = t_po


def _stopped_vehicle(c: EventContext) -> None:
    """A broken-down car with hazard lights in the ego's lane, 80-130 m ahead: the ego changes lane."""
    c.clear_ahead = True
    s_stop = c.ego_center_s + float(c.rng.uniform(80.0, 130.0))
    p = c.route_path.interpolate(s_stop)
    r = _static(c.rng, "vehicle", c.steps, _vehicle_size(c.rng), p)
    r.indicator[:] = IND_HAZARD
    c.scripted.append(r)


def _static_objects(c: EventContext) -> None:
    """Roadwork: six cones and a barrier, closing the ego's lane when it is the log's main event and another lane
    exists; as a secondary event (next to a cut-in or a braking lead, which are non-reactive) on the kerb."""
    rng, ego_dir = c.rng, c.ego_dir
    s0 = c.ego_center_s + float(rng.uniform(80.0, 130.0))
    blocking = ego_dir is not None and ego_dir.num_lanes > 1 and c.events.index("static_objects") == 0
    base = (
        c.route_path
        if blocking
        else PolylinePath.from_points(ego_dir.boundaries[-1])
        if ego_dir is not None
        else c.route_path
    )
    lat = 0.0 if blocking else 0.6
    for i in range(6):
        p = base.interpolate(s0 + 3.0 * i)
        q = p[:2] + lat * np.array([np.sin(p[2]), -np.cos(p[2])])
        c.scripted.append(_static(rng, "traffic_cone", c.steps, (0.4, 0.4, 0.7), (q[0], q[1], p[2])))
    pb = base.interpolate(s0 - 2.0)
    c.scripted.append(_static(rng, "barrier", c.steps, (0.5, 2.2, 1.0), (pb[0], pb[1], pb[2]), color=(230, 40, 40)))
    c.clear_ahead = c.clear_ahead or blocking


def _jaywalk(c: EventContext) -> None:
    """A walker crosses the whole road (both directions) from kerb to kerb ahead of the ego."""
    rng, tile = c.rng, c.tile
    t_j = float(rng.uniform(2.0, min(10.0, c.duration - 6.0)))
    s_cross = c.ego_s_at(t_j) + c.v_ego * float(rng.uniform(2.2, 3.5)) + 10.0
    p = c.route_path.interpolate(s_cross)
    normal = np.array([-np.sin(p[2]), np.cos(p[2])])
    right = rng.random() < 0.5  # start from the right kerb (ego side) or the far one
    lw = tile.lane_width
    road_w = sum(d.num_lanes for d in (tile.roads[0].forward, tile.roads[0].backward) if d is not None) * lw
    fwd_w = (tile.roads[0].forward.num_lanes if tile.roads[0].forward is not None else 0) * lw
    kerb_r = p[:2] - normal * (fwd_w - lw * (c.ego_k + 0.5) + 0.8)
    kerb_l = kerb_r + normal * (road_w + 1.6)
    a_pt, b_pt = (kerb_r, kerb_l) if right else (kerb_l, kerb_r)
    heading = float(np.arctan2(*(b_pt - a_pt)[::-1]))
    c.scripted.append(
        _walker(rng, c.steps, np.stack([a_pt, b_pt]), float(rng.uniform(1.2, 1.6)), t_j, wait_heading=heading)
    )
    c.info["jaywalk_time"] = t_j


def _ped_crosswalk(c: EventContext) -> None:
    """Two to five walkers use the junction's crosswalks at random times."""
    rng = c.rng
    for _ in range(int(rng.integers(2, 6))):
        a_pt, b_pt = c.tile.junction.crosswalk_axes[int(rng.integers(len(c.tile.junction.crosswalk_axes)))]
        if rng.random() < 0.5:
            a_pt, b_pt = b_pt, a_pt
        a_out = a_pt + (a_pt - b_pt) / np.linalg.norm(a_pt - b_pt) * 1.2
        b_out = b_pt + (b_pt - a_pt) / np.linalg.norm(a_pt - b_pt) * 1.2
        heading = float(np.arctan2(*(b_out - a_out)[::-1]))
        c.scripted.append(
            _walker(
                rng,
                c.steps,
                np.stack([a_out, b_out]),
                float(rng.uniform(1.1, 1.6)),
                float(rng.uniform(0.5, c.duration - 6.0)),
                wait_heading=heading,
            )
        )


def _crossing_traffic(c: EventContext) -> None:
    """Nothing scripted: the junction's signalised background traffic crosses the ego's path."""


@dataclass(frozen=True)
class Event:
    """One scripted event: when a log's tile can host it, and the builder that adds its actors."""

    applies: Callable[[EventContext], bool]
    build: Callable[[EventContext], None]


def _multi_lane(c: EventContext) -> bool:
    return c.ego_dir is not None and c.ego_dir.num_lanes > 1


#: Every event by name (the planner's families pick from :data:`FAMILY_EVENTS`); an event whose ``applies`` fails
#: on a tile adds nothing (e.g. a cut-in on a one-lane road).
EVENT_REGISTRY: dict[str, Event] = {
    "lead_brake": Event(lambda c: True, _lead_brake),
    "cut_in": Event(lambda c: _multi_lane(c) and not c.junction, _cut_in),
    "pull_out": Event(lambda c: bool(c.tile.parking_spots), _pull_out),
    "stopped_vehicle": Event(_multi_lane, _stopped_vehicle),
    "crossing_traffic": Event(lambda c: True, _crossing_traffic),
    "ped_crosswalk": Event(
        lambda c: c.tile.junction is not None and bool(c.tile.junction.crosswalk_axes), _ped_crosswalk
    ),
    "jaywalk": Event(lambda c: bool(c.tile.kerbs), _jaywalk),
    "static_objects": Event(lambda c: True, _static_objects),
}


EVENTS: tuple[str, ...] = tuple(EVENT_REGISTRY)


def build_log_world(
    rng: np.random.Generator,
    tile: Tile,
    api: MapAPI,
    num_frames: int,
    events: list[str],
    curve_inside: bool = False,
    empty_bays: frozenset[str] = frozenset(),
    anticipation: float = EXPERT_ANTICIPATION,
    style: DriverStyle = DriverStyle(),
    leader_braking: str = "once",
) -> LogWorld:
    """Simulate one log of ``num_frames`` 2 Hz frames on ``tile`` with the given events (:data:`EVENT_REGISTRY`).

    ``curve_inside``: the expert keeps to the inside of its lane in bends (road tiles only; in junctions it follows
    the connectors' centre lines). ``empty_bays``: track tokens of parked cars to leave out (drawn as usual, so the
    scripted actors and the other parked cars stay those of the same ``rng`` without it; background traffic may then
    spawn near the empty bay). ``anticipation`` [s]: how far into the scripted actors' futures the expert sees
    (:func:`~prodrive.world.simulation.simulate`). ``style``: the log's driver (the defaults: the one driver of
    "uniform" worlds); its speed factor scales the start speed, the desired speed and the lanes' limit caps.
    ``leader_braking``: how traffic ahead brakes (:data:`LEADER_BRAKING`).
    """
    unknown = [e for e in events if e not in EVENT_REGISTRY]
    if unknown:
        raise ValueError(f"unknown event(s) {unknown}; known: {sorted(EVENT_REGISTRY)}")
    steps = num_frames * 5
    route_path, spans = lane_sequence_path(api, tile.ego_lane_ids)
    lane_caps, ego_stop_lines = speed_limits_and_stop_lines(api, tile, spans)
    lane_caps = [(a, b, v * style.speed_factor) for a, b, v in lane_caps]
    first = api.lane_or_connector(str(tile.ego_lane_ids[0]))
    v_limit = first.speed_limit_mps * style.speed_factor
    junction = tile.junction is not None
    if junction:
        s_ego = max(5.0, spans[0][1] - float(rng.uniform(25.0, 110.0)))
    else:
        s_ego = 30.0
    v_ego = v_limit * float(rng.uniform(0.85, 1.0))
    if junction:
        tile = phase_ego_green(rng, tile, ego_stop_lines, s_ego + PACIFICA.front_length, v_ego)
    # Lanes of the ego's direction (straight families), for lane changes and neighbouring traffic.
    adjacent: dict[int, PolylinePath] = {}
    ego_dir = None
    for road in tile.roads:
        for d in (road.forward, road.backward):
            if d is not None and tile.ego_lane_ids[0] in d.lane_ids:
                ego_dir = d
    if ego_dir is not None and not junction:
        for k, lid in enumerate(ego_dir.lane_ids):
            adjacent[k] = PolylinePath.from_points(api.lanes[str(lid)].baseline)
    ego_k = ego_dir.lane_ids.index(tile.ego_lane_ids[0]) if ego_dir is not None else 0
    ego = EgoExpert(
        path=route_path,
        s=s_ego,
        v=v_ego,
        v0=v_limit,
        adjacent_paths=adjacent if not junction else {},
        lane_index=ego_k,
        stop_lines=ego_stop_lines,
        speed_caps=path_speed_caps(route_path, lane_caps, a_lat=style.curve_lateral_accel)
        + (turn_speed_caps(route_path, spans[1][:2], a_lat=style.turn_lateral_accel) if junction else []),
        curve_inside=curve_inside_cap(tile.lane_width) if curve_inside and not junction else 0.0,
        T=style.headway,
        a_max=style.accel,
        b=style.decel,
        curve_brake=style.curve_brake,
    )
    ctx = EventContext(
        rng,
        tile,
        api,
        list(events),
        steps,
        route_path,
        ego_dir,
        ego_k,
        adjacent,
        v_ego,
        s_ego + PACIFICA.rear_axle_to_center,
        leader_braking,
    )
    for ev in events:
        if EVENT_REGISTRY[ev].applies(ctx):
            EVENT_REGISTRY[ev].build(ctx)
    scripted = ctx.scripted
    # Pedestrians strolling on walkways.
    for kerb in tile.kerbs:
        path = PolylinePath.from_points(kerb)
        for _ in range(int(rng.integers(0, 3))):
            s0 = float(rng.uniform(0, path.length))
            walk_dir = rng.choice([-1, 1])
            pts = path.interpolate(np.clip(s0 + walk_dir * np.linspace(0, 60, 13), 0, path.length))[:, :2]
            h = path.interpolate(s0)[2]
            pts = pts + 1.6 * np.array([np.sin(h), -np.cos(h)])
            if np.hypot(*(pts[-1] - pts[0])) > 5:
                scripted.append(_walker(rng, steps, pts, float(rng.uniform(1.0, 1.5)), 0.0))
    scripted += [r for r in _parked_cars(rng, tile, steps, scripted) if r.token not in empty_bays]
    # Background traffic: every lane of every road, plus entries over time.
    # stop-and-go traffic draws its slow-downs from a child stream, so the traffic's placement stays that of "once"
    slowdowns = (
        np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0]) if leader_braking == "stop_and_go" else None
    )
    followers = _background_traffic(rng, tile, api, steps, ego, ctx.clear_ahead, scripted, slowdowns)
    simulate(tile, ego, followers, scripted, steps, anticipation)
    tracks = scripted + [f.record for f in followers]
    ego_states = np.asarray(ego.states)
    info = ctx.info
    info["focus_time"] = _focus_time(events, info, ego_states, tile, scripted)
    return LogWorld(tile, list(events), ego_states, tracks, route_path, steps, info)


def _parked_cars(rng: np.random.Generator, tile: Tile, steps: int, scripted: list[TrackRecord]) -> list[TrackRecord]:
    """Cars parked in the tile's kerbside bays (annotated as vehicles, as navsim annotates parked cars), with the
    slots near any scripted actor's path left free (a walker steps out between two parked cars)."""
    out: list[TrackRecord] = []
    if not tile.bays:
        return out
    busy = [r.xyhv[r.valid, :2][::5] for r in scripted if r.valid.any()]
    busy_xy = np.concatenate(busy) if busy else np.zeros((0, 2))
    for bay in tile.bays:
        path = PolylinePath.from_points(bay)
        occupancy = float(rng.uniform(0.35, 0.85))
        s = float(rng.uniform(1.0, 8.0))
        while s < path.length - 6.0:
            length, width, height = _vehicle_size(rng)
            if length > 6.0:  # no trucks in a 2.5 m bay
                length, width, height = 4.7, 1.9, 1.6
            p = path.interpolate(s + length / 2)
            free = not len(busy_xy) or np.hypot(*(busy_xy - p[:2]).T).min() > 4.0
            if free and rng.random() < occupancy:
                car = _static(
                    rng,
                    "vehicle",
                    steps,
                    (length, width, height),
                    (p[0], p[1], p[2] + (np.pi if rng.random() < 0.1 else 0.0)),
                )
                car.parked = True
                out.append(car)
            s += length + float(rng.uniform(0.8, 3.0))
    return out


def _focus_time(events, info, ego_states, tile, scripted) -> float:
    """When the log's primary event is best seen (for pictures): its onset, or the approach to it."""
    ev = events[0] if events else ""
    for key in ("lead_brake_time", "cut_in_time", "pull_out_time", "jaywalk_time"):
        if key.startswith(ev) and key in info:
            return float(info[key])
    xy = ego_states[:, :2]
    if tile.junction is not None:
        d = np.hypot(*(xy - tile.junction.center).T)
        return float(max(0.0, np.argmin(np.abs(d - 25.0)) * DT))
    statics = [r for r in scripted if r.valid.all() and (r.xyhv[:, 3] == 0).all()]
    if statics:
        d = np.min([np.hypot(*(xy - r.xyhv[0, :2]).T) for r in statics], axis=0)
        return float(np.argmax(d < 35.0) * DT) if (d < 35.0).any() else 0.0
    return 0.5 * len(ego_states) * DT


#: [s] the interval between the starts of one background car's slow-downs in stop-and-go traffic, and the range of
#: the factor its desired speed falls to
SLOWDOWN_INTERVAL = (5.0, 12.0)
SLOWDOWN_FACTOR = (0.15, 0.6)


def draw_slowdowns(rng: np.random.Generator, duration: float) -> tuple[tuple[float, float], ...]:
    """(t0, factor) slow-downs of one background car over a log of ``duration`` [s] in stop-and-go traffic
    (:func:`~prodrive.world.agents.slowdown_factor`): the first 0-8 s in, then every :data:`SLOWDOWN_INTERVAL`."""
    out, t = [], float(rng.uniform(0.0, 8.0))
    while t < duration:
        out.append((round(t, 1), float(rng.uniform(*SLOWDOWN_FACTOR))))
        t += float(rng.uniform(*SLOWDOWN_INTERVAL))
    return tuple(out)


def _background_traffic(
    rng,
    tile: Tile,
    api: MapAPI,
    steps: int,
    ego: EgoExpert,
    clear_ahead: bool,
    scripted: list[TrackRecord],
    slowdown_rng: np.random.Generator | None = None,
) -> list[PathFollower]:
    """Background cars on every route of the tile, placed at t = 0 and arriving over time (IDM followers). With
    ``slowdown_rng`` every car's desired speed dips again and again (:func:`draw_slowdowns`): stop-and-go traffic."""
    routes: list[list[int]] = []
    if tile.junction is None:
        for road in tile.roads:
            for d in (road.forward, road.backward):
                if d is not None:
                    routes.extend([[lid] for lid in d.lane_ids])
    else:
        for (i, j), rbc in tile.junction.movements.items():
            for c in api.roadblock_connectors[str(rbc)].interior_ids:
                conn = api.lane_connectors[c]
                routes.append([int(conn.incoming_ids[0]), int(c), int(conn.outgoing_ids[0])])
    ego_lane = tile.ego_lane_ids[0]
    ego_xy = ego.rear_pose(0.0)[:2]
    followers: list[PathFollower] = []
    placed: list[np.ndarray] = [ego_xy] + [r.xyhv[0, :2] for r in scripted if r.valid[0]]
    rng_routes = rng.permutation(len(routes))
    density = float(rng.uniform(0.5, 1.0))
    for ri in rng_routes:
        lanes = routes[ri]
        path, spans = lane_sequence_path(api, lanes)
        caps, stops = speed_limits_and_stop_lines(api, tile, spans)
        caps = path_speed_caps(path, caps)
        v_lim = api.lane_or_connector(str(lanes[0])).speed_limit_mps
        on_ego_lane = lanes[0] == ego_lane
        s = float(rng.uniform(5.0, 30.0))
        first_lane_len = spans[0][1]
        limit = first_lane_len if tile.junction is not None else path.length - 20.0
        leaders = 0  # background cars placed ahead of the ego in its lane
        while s < limit:
            xy = path.interpolate(s)[:2]
            s_rel = float(ego.path.project(xy[None])[0][0]) - ego.s if on_ego_lane else 0.0
            skip = on_ego_lane and ((clear_ahead and s_rel > -8.0) or (-14.0 < s_rel < 18.0))
            # at a junction at most one car queues ahead of the ego, so that the ego's green (phase_ego_green) lets it
            # through within the log instead of behind a queue that one green does not clear
            skip = skip or (tile.junction is not None and on_ego_lane and s_rel > 0.0 and leaders >= 1)
            if not skip and min(np.hypot(*(xy - p)) for p in placed) > 9.0 and rng.random() < density:
                rec = _new_record(rng, "vehicle", steps, _vehicle_size(rng), False)
                f = PathFollower(
                    rec,
                    path,
                    s,
                    v_lim * float(rng.uniform(0.6, 0.9)),
                    v_lim * float(rng.uniform(0.8, 1.05)),
                    stop_lines=stops,
                    speed_caps=caps,
                    idm_T=float(rng.uniform(1.2, 1.8)),
                )
                followers.append(f)
                placed.append(xy)
                leaders += int(on_ego_lane and s_rel > 0.0)
            s += float(rng.uniform(18.0, 45.0))
        # later arrivals at the start of the route
        t = float(rng.uniform(2.0, 8.0))
        while t < steps * DT - 2.0 and not (on_ego_lane and clear_ahead):
            rec = _new_record(rng, "vehicle", steps, _vehicle_size(rng), False)
            f = PathFollower(
                rec,
                path,
                0.0,
                v_lim * 0.8,
                v_lim * float(rng.uniform(0.8, 1.05)),
                stop_lines=stops,
                speed_caps=caps,
                start_time=t,
                active=False,
            )
            followers.append(f)
            t += float(rng.uniform(4.0, 10.0)) / density
    if slowdown_rng is not None:
        for f in followers:
            f.slowdowns = draw_slowdowns(slowdown_rng, steps * DT)
    return followers
