"""The 10 Hz traffic simulation: reactive IDM path followers, scripted actors, and the privileged expert ego."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from prodrive.datatypes.vehicle import PACIFICA
from prodrive.geometry.polyline import PolylinePath
from prodrive.world.agents import (
    IND_LEFT,
    IND_OFF,
    IND_RIGHT,
    LaneChange,
    PathFollower,
    TrackRecord,
    idm_accel,
    smoothstep5,
    smoothstep5_slope,
)
from prodrive.world.tiles import Tile, drivable_union

DT = 0.1  # [s] simulation step
EGO_LENGTH, EGO_WIDTH, EGO_REAR_TO_CENTER = PACIFICA.length, PACIFICA.width, PACIFICA.rear_axle_to_center  # [m]
LOOKAHEAD = 70.0  # [m]
STOP_LINE_MARGIN = 0.7  # [m] front bumper to stop line when waiting at a red light
# Clearance the expert keeps from pedestrians: the tracked (LQR) replay of a human trajectory deviates ~0.5-1 m from it
# in curves and overshoots stops, so a driver that passes a walker at 1 m is scored as an at-fault collision.
# The lateral clearance holds for walkers on the carriageway (or within PED_ROAD_BUFFER of it: at the kerb, about to
# step out), not for people strolling along the walkway beside the kerb lane, whom a driver passes at its speed.
PED_LATERAL_MARGIN = 1.5  # [m] extra lateral clearance
PED_EXTRA_GAP = 2.0  # [m] extra longitudinal gap
PED_ROAD_BUFFER = 0.5  # [m] how far off the drivable area a walker still counts as on the road
# Nudging: a driver passes a static object that juts into its lane (kerb-side cones, a barrier, a badly parked car) by
# shifting within the road, as PDM-Closed's lateral-offset proposals do (their +-1 m), instead of stopping behind it.
NUDGE_MAX = 1.4  # [m] largest lateral shift
NUDGE_CLEARANCE = 0.55  # [m] lateral clearance kept to the object (the expert's leader margin 0.5 plus 5 cm)
NUDGE_CLUSTER = 40.0  # [m] objects this close behind the first one are passed in the same nudge
# The line through bends (``EgoExpert.curve_inside``): a driver keeps to the inside of its lane in a bend. The tracked
# replay of a lane-centred human path runs wide there, and where the outer edge is a kerb that costs DAC.
CURVE_INSIDE_MAX = 0.5  # [m] largest inward shift
CURVE_INSIDE_FULL_RADIUS = 45.0  # [m] bends this tight get the full shift, gentler ones a shift in proportion to 1/R
CURVE_INSIDE_SMOOTH = 25.0  # [m] box filter (applied twice) on the curvature, so the shift eases in and out
CURVE_INSIDE_LANE_MARGIN = 0.1  # [m] the shifted box stays this far inside its lane


def advance(s: float, v: float, a: float, release_at_rest: bool = True) -> tuple[float, float, float]:
    """One DT step along a path: (arc length [m], speed [m/s], applied acceleration [m/s^2]); never reverses.

    ``release_at_rest``: a vehicle at rest that is still commanded to brake reports zero acceleration (the reactive
    controllers); scripted actors keep the commanded value, so their brake release stays jerk-limited.
    """
    if release_at_rest and v <= 0.0 and a < 0.0:
        a = 0.0
    v_new = max(v + a * DT, 0.0)
    return s + 0.5 * (v + v_new) * DT, v_new, a


def project_window(
    path: PolylinePath, s_lo: float, s_hi: float, pts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project (A, 2) points onto the part of ``path`` with arc length in [s_lo, s_hi].

    Returns:
        s (A,) arc length [m], lateral (A,) signed offset (left +) [m], heading (A,) path heading there [rad].
    """
    i0 = max(int(np.searchsorted(path.s, s_lo, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(path.s, s_hi, side="left")) + 1, len(path.s) - 1)
    p0, p1 = path.xy[i0:i1], path.xy[i0 + 1 : i1 + 1]
    if len(p0) == 0:
        p0, p1 = path.xy[-2:-1], path.xy[-1:]
        i0 = len(path.s) - 2
    d = p1 - p0  # (S, 2)
    dd = np.maximum((d * d).sum(-1), 1e-12)
    rel = pts[:, None, :] - p0[None]  # (A, S, 2)
    t = np.clip((rel * d).sum(-1) / dd, 0.0, 1.0)
    near = p0 + d * t[..., None]
    dist2 = ((pts[:, None, :] - near) ** 2).sum(-1)
    k = np.argmin(dist2, axis=1)
    ar = np.arange(len(pts))
    s = path.s[i0 + k] + t[ar, k] * np.sqrt(dd[k])
    relk = rel[ar, k]
    cross = d[k, 0] * relk[:, 1] - d[k, 1] * relk[:, 0]
    lateral = np.sign(cross) * np.sqrt(dist2[ar, k])
    return s, lateral, np.arctan2(d[k, 1], d[k, 0])


@dataclass
class Obstacles:
    """Boxes the controllers react to at one step: (A,) arrays, box centres, global frame."""

    x: np.ndarray
    y: np.ndarray
    h: np.ndarray
    length: np.ndarray
    width: np.ndarray
    v: np.ndarray
    owner: np.ndarray  # id of the participant (to skip oneself)
    lookahead_time: np.ndarray  # [s] how far in the future this sample lies (0 for current states)
    margin: np.ndarray | None = None  # extra lateral clearance [m] (pedestrians)
    extra_gap: np.ndarray | None = None  # extra standstill distance [m] (pedestrians)

    @staticmethod
    def concat(parts: list["Obstacles"]) -> "Obstacles":
        parts = [p for p in parts if len(p.x)]
        if not parts:
            z = np.zeros(0)
            return Obstacles(z, z, z, z, z, z, np.zeros(0, dtype=int), z, z, z)
        for p in parts:
            if p.margin is None:
                p.margin = np.zeros(len(p.x))
            if p.extra_gap is None:
                p.extra_gap = np.zeros(len(p.x))
        return Obstacles(*(np.concatenate([getattr(p, f) for p in parts]) for f in Obstacles.__dataclass_fields__))


@dataclass(frozen=True)
class Nudge:
    """A lateral shift ``offset`` [m] (left +) off the path, held for rear-axle arc lengths [s_in, s_out] and blended
    in over [s_in - ramp, s_in] and out over [s_out, s_out + ramp] (quintic smoothstep, so no jerk at its ends)."""

    s_in: float
    s_out: float
    offset: float
    ramp: float

    def at(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(offset [m], d offset / ds) at rear-axle arc lengths ``s`` [m]."""
        s = np.asarray(s, dtype=float)
        u_in = (s - (self.s_in - self.ramp)) / self.ramp
        u_out = (s - self.s_out) / self.ramp
        value = self.offset * (smoothstep5(u_in) - smoothstep5(u_out))
        return value, self.offset * (smoothstep5_slope(u_in) - smoothstep5_slope(u_out)) / self.ramp

    def done(self, s: float) -> bool:
        return s > self.s_out + self.ramp


@dataclass(frozen=True)
class LateralProfile:
    """A lateral offset (left +) off one path, tabulated along its arc length ``s`` [m]: ``offset`` [m] and its slope
    d offset / ds."""

    s: np.ndarray
    offset: np.ndarray
    slope: np.ndarray

    def at(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(offset [m], d offset / ds) at arc lengths ``s`` [m] (held constant past the ends)."""
        return np.interp(s, self.s, self.offset), np.interp(s, self.s, self.slope)


@dataclass(frozen=True)
class OffsetSum:
    """The sum of lateral offsets (a :class:`Nudge` on top of the line through bends), with the same ``at``."""

    parts: tuple

    def at(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        values = [p.at(s) for p in self.parts]
        return sum(v[0] for v in values), sum(v[1] for v in values)


def curve_inside_cap(lane_width: float) -> float:
    """The largest inward shift [m] in a lane ``lane_width`` [m] wide: the ego's box keeps
    :data:`CURVE_INSIDE_LANE_MARGIN` to its lane's edge, up to :data:`CURVE_INSIDE_MAX`."""
    return float(np.clip((lane_width - EGO_WIDTH) / 2 - CURVE_INSIDE_LANE_MARGIN, 0.0, CURVE_INSIDE_MAX))


def curve_inside_profile(path: PolylinePath, cap: float) -> LateralProfile:
    """The expert's inward shift along ``path``: ``cap`` * clip(kappa * :data:`CURVE_INSIDE_FULL_RADIUS`, -1, 1),
    towards the bend's inside (left in a left bend), with the curvature kappa [1/m] of the path smoothed by
    :data:`CURVE_INSIDE_SMOOTH` so the shift eases in before the bend and out after it."""
    grid = np.arange(0.0, path.length + 1.0, 1.0)  # [m] 1 m steps
    heading = np.unwrap(path.interpolate(grid)[:, 2])
    kappa = np.gradient(heading, grid) if len(grid) > 2 else np.zeros_like(grid)
    width = int(CURVE_INSIDE_SMOOTH)
    box = np.ones(width) / width
    for _ in range(2):
        kappa = np.convolve(np.pad(kappa, (width // 2, width - 1 - width // 2), mode="edge"), box, mode="valid")
    offset = cap * np.clip(kappa * CURVE_INSIDE_FULL_RADIUS, -1.0, 1.0)
    slope = np.gradient(offset, grid) if len(grid) > 2 else np.zeros_like(grid)
    return LateralProfile(grid, offset, slope)


def _extent_across_along(dh: np.ndarray, length: np.ndarray, width: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extent [m] of boxes turned by ``dh`` [rad] from a path: across it and along it, (A,) each."""
    c, s = np.abs(np.cos(dh)), np.abs(np.sin(dh))
    return c * width + s * length, c * length + s * width


def find_leader(
    path: PolylinePath,
    s_self: float,
    half_length: float,
    half_width: float,
    obs: Obstacles,
    self_id: int,
    margin: float = 0.35,
    nudge: Nudge | LateralProfile | OffsetSum | None = None,
    rear_to_center: float = 0.0,
) -> tuple[float, float]:
    """Nearest blocking obstacle ahead along ``path``: (gap [m] bumper to bumper, its speed along the path [m/s]).

    With a ``nudge`` (any lateral offset with ``at(s)``: a :class:`Nudge`, the line through bends or their sum), the
    corridor is shifted by the offset the vehicle will have when its centre reaches each obstacle (the offset is in
    rear-axle arc length, ``rear_to_center`` behind the centre).
    """
    if len(obs.x) == 0:
        return np.inf, 0.0
    sel = obs.owner != self_id
    if not sel.any():
        return np.inf, 0.0
    pts = np.stack([obs.x[sel], obs.y[sel]], -1)
    s_c, lat, hp = project_window(path, s_self - 5.0, s_self + LOOKAHEAD, pts)
    dh = obs.h[sel] - hp
    eff_w, eff_l = _extent_across_along(dh, obs.length[sel], obs.width[sel])
    v_along = obs.v[sel] * np.cos(dh)
    extra_lat = obs.margin[sel] if obs.margin is not None else 0.0
    if nudge is not None:
        lat = lat - nudge.at(s_c - rear_to_center)[0]
    ahead = (
        (s_c > s_self + 0.5) & (s_c < s_self + LOOKAHEAD) & (np.abs(lat) < half_width + eff_w / 2 + margin + extra_lat)
    )
    if not ahead.any():
        return np.inf, 0.0
    gap = s_c - s_self - half_length - eff_l / 2
    if obs.extra_gap is not None:
        gap = gap - obs.extra_gap[sel]
    # A future sample stands in for where the leader is now at its current speed (anticipation of known futures).
    tau = obs.lookahead_time[sel]
    gap = gap - np.maximum(v_along, 0.0) * tau
    gap = np.where(ahead, gap, np.inf)
    i = int(np.argmin(gap))
    return float(gap[i]), float(max(v_along[i], 0.0))


def red_light_gap(tile: Tile, stop_lines: list[tuple[float, int]], s_front: float, v: float, t: float) -> float:
    """Gap [m] to the first red stop line ahead that the vehicle can still stop for (inf otherwise)."""
    for s_stop, cid in stop_lines:
        gap = s_stop - s_front
        if gap < -0.5:
            continue
        if tile.is_red(cid, t) and v * v / (2.0 * max(gap, 0.1)) < 4.0:
            return max(gap, 0.0)
        if gap >= 0:
            return np.inf
    return np.inf


EGO_LATERAL_ACCEL = 3.5  # [m/s^2] the expert's curve speed cap (traffic keeps 2.5); navsim's comfort bound is 4.89
#: [m/s^2] the expert's speed cap through junction turns, and [m] how far past the turn it holds that speed. navsim's
#: tracked replay (LQR on the 2 Hz poses, from zero steering) first runs wide in a turn, then overshoots towards the
#: inside kerb at the exit, by more the faster the turn (docs/world.md, "Junction turns and the tracked replay";
#: ``benchmarks/tracker_turns.py``).
TURN_LATERAL_ACCEL = 1.2
TURN_EXIT_HOLD = 15.0
#: [m/s^2] the range a world of ``junction_turn_speed`` "varied" draws each log's junction-turn lateral acceleration
#: from: at most the replay's bound, down to a cautious driver's, so that the turning speed no longer gives the turn's
#: radius away (docs/world.md, "How fast the expert turns").
TURN_LATERAL_ACCEL_RANGE = (0.5, TURN_LATERAL_ACCEL)
#: ``WorldConfig.junction_turn_speed``: "fixed" (TURN_LATERAL_ACCEL for every log) or "varied" (drawn per log).
JUNCTION_TURN_SPEEDS = ("fixed", "varied")


def path_speed_caps(
    path: PolylinePath, lane_speed: list[tuple[float, float, float]], a_lat: float = 2.5
) -> list[tuple[float, float, float]]:
    """Speed caps from curvature (v <= sqrt(a_lat / |kappa|)) over windows of the path, plus lane limits."""
    h = np.unwrap(path.interpolate(np.arange(0.0, path.length, 2.0))[:, 2])
    if len(h) < 3:
        return list(lane_speed)
    kappa = np.abs(np.gradient(h, 2.0))
    caps = list(lane_speed)
    for i in np.nonzero(kappa > 1e-3)[0]:
        caps.append((2.0 * i - 2.0, 2.0 * i + 2.0, float(np.sqrt(a_lat / kappa[i]))))
    return caps


def turn_speed_caps(
    path: PolylinePath, span: tuple[float, float], a_lat: float = TURN_LATERAL_ACCEL, hold: float = TURN_EXIT_HOLD
) -> list[tuple[float, float, float]]:
    """Curvature caps v <= sqrt(a_lat / |kappa|) over the junction connector ``span`` (s0, s1) [m] of ``path``, each
    held ``hold`` [m] further, so the expert leaves a turn at its turning speed and accelerates once straight."""
    caps = path_speed_caps(path, [], a_lat=a_lat)
    return [(a, b + hold, v) for a, b, v in caps if b > span[0] and a < span[1]]


#: How a log's expert may drive (``WorldConfig.expert_style``): "uniform" (every log's expert is the same driver: the
#: :class:`DriverStyle` defaults, every world before the field existed) or "varied" (each log draws its own driver).
EXPERT_STYLES = ("uniform", "varied")

#: The ranges a "varied" world draws each log's driver from (uniform in each; docs/world.md, "Who drives").
DRIVER_STYLE_RANGES: dict[str, tuple[float, float]] = {
    "speed_factor": (0.92, 1.08),
    "headway": (1.0, 2.0),
    "accel": (1.0, 2.2),
    "decel": (1.5, 3.0),
    "curve_lateral_accel": (2.5, 4.0),
    "curve_brake": (1.0, 2.5),
}


@dataclass(frozen=True)
class DriverStyle:
    """How the expert of one log drives: the parameters of :class:`EgoExpert` that differ between human drivers.

    Attributes:
        speed_factor: desired speed over the lanes' speed limits (the limit caps scale with it).
        headway: IDM time headway T [s]. accel / decel: IDM comfortable acceleration a and braking b [m/s^2].
        curve_lateral_accel: [m/s^2] the lateral acceleration bends are taken at (v <= sqrt(a_lat / |kappa|)).
        curve_brake: [m/s^2] the deceleration the expert looks ahead by to enter a bend at its speed.
        turn_lateral_accel: [m/s^2] the lateral acceleration junction turns are taken at; never above
            TURN_LATERAL_ACCEL, which navsim's tracked replay bounds. Not part of the "varied" draw
            (:data:`DRIVER_STYLE_RANGES`): ``WorldConfig.junction_turn_speed`` draws it on its own.
    The defaults are the one driver of "uniform" worlds.
    """

    speed_factor: float = 1.0
    headway: float = 1.5
    accel: float = 1.5
    decel: float = 2.0
    curve_lateral_accel: float = EGO_LATERAL_ACCEL
    curve_brake: float = 1.5
    turn_lateral_accel: float = TURN_LATERAL_ACCEL

    @classmethod
    def draw(cls, rng: np.random.Generator) -> "DriverStyle":
        """One driver from :data:`DRIVER_STYLE_RANGES` (one uniform draw per field, in the table's order)."""
        return cls(**{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in DRIVER_STYLE_RANGES.items()})

    def record(self) -> dict[str, float]:
        """The style as world.json records it (rounded to what the ranges resolve)."""
        return {k: round(float(getattr(self, k)), 3) for k in DRIVER_STYLE_RANGES}


@dataclass
class EgoExpert:
    """The privileged human driver: IDM with anticipation of scripted actors' true futures, jerk-limited, lane changes.

    State is at the rear axle along ``path``.
    """

    path: PolylinePath
    s: float
    v: float
    v0: float
    adjacent_paths: dict[int, PolylinePath] = field(default_factory=dict)  # lane index -> rear-axle path
    lane_index: int = 0
    a: float = 0.0
    lane_change: LaneChange | None = None
    old_path: PolylinePath | None = None
    old_s: float = 0.0
    nudge: Nudge | None = None
    stop_lines: list[tuple[float, int]] = field(default_factory=list)
    speed_caps: list[tuple[float, float, float]] = field(default_factory=list)
    # headway [s], jam distance [m]: near PDM-Closed's IDM (1.5 s, 1 m), chosen on held-out train logs (docs/world.md)
    T: float = DriverStyle.headway
    s0: float = 2.0
    a_max: float = DriverStyle.accel
    b: float = DriverStyle.decel
    a_min: float = -3.8
    jerk_up: float = 2.0
    jerk_down: float = 3.0
    curve_brake: float = DriverStyle.curve_brake  # [m/s^2] the deceleration desired_speed looks ahead by
    states: list[tuple[float, float, float, float, float]] = field(default_factory=list)  # x, y, h, v, a (rear axle)
    curve_inside: float = 0.0  # [m] the inward shift in bends (:func:`curve_inside_cap`); 0 drives lane centres
    _inside: dict[int, LateralProfile] = field(default_factory=dict, repr=False)  # id(path) -> its profile

    def inside_profile(self, path: PolylinePath | None = None) -> LateralProfile | None:
        """The line through bends along ``path`` (default: the current one), or None when ``curve_inside`` is 0."""
        if self.curve_inside <= 0.0:
            return None
        path = self.path if path is None else path
        if id(path) not in self._inside:
            self._inside[id(path)] = curve_inside_profile(path, self.curve_inside)
        return self._inside[id(path)]

    def corridor(self) -> Nudge | LateralProfile | OffsetSum | None:
        """Every lateral offset off the path the ego keeps besides a lane change: the nudge and the line through
        bends (what :func:`find_leader` shifts its corridor by)."""
        parts = tuple(p for p in (self.nudge, self.inside_profile()) if p is not None)
        return None if not parts else parts[0] if len(parts) == 1 else OffsetSum(parts)

    def rear_pose(self, t: float) -> np.ndarray:
        p = self.path.interpolate(self.s)
        off, doff_ds = self._offset()
        corridor = self.corridor()
        if corridor is not None:
            n_off, n_slope = corridor.at(self.s)
            off, doff_ds = off + float(n_off), doff_ds + float(n_slope)
        h = p[2]
        xy = p[:2] + off * np.array([-np.sin(h), np.cos(h)])
        return np.array([xy[0], xy[1], h + float(np.arctan(doff_ds))])

    def _offset(self) -> tuple[float, float]:
        """Lateral offset [m] from the current path and its slope d(offset)/ds; the ego's lane changes are laid out
        over distance (t0 = start arc length, duration = length [m]), so the heading stays small at any speed."""
        lc = self.lane_change
        if lc is None:
            return 0.0, 0.0
        u = (self.s - lc.t0) / lc.duration
        if u >= 1.0:
            return 0.0, 0.0
        if u <= 0.0:
            return lc.offset0, 0.0
        return float(lc.offset0 * (1 - smoothstep5(u))), float(-lc.offset0 * smoothstep5_slope(u) / lc.duration)

    def desired_speed(self) -> float:
        v0 = self.v0
        for a, b, vmax in self.speed_caps:
            # look ahead by the comfortable braking distance so curves are entered at the capped speed
            if self.s < b and self.s + 8.0 + self.v * self.v / (2 * self.curve_brake) > a:
                v0 = min(v0, vmax)
        return v0

    def step(self, t: float, tile: Tile, obs: Obstacles) -> None:
        half_l, half_w = EGO_LENGTH / 2, EGO_WIDTH / 2
        s_c = self.s + EGO_REAR_TO_CENTER
        if self.nudge is not None and self.nudge.done(self.s):
            self.nudge = None
        lc = self.lane_change
        if self.nudge is None and (lc is None or self.s >= lc.t0 + lc.duration):
            self.nudge = self._plan_nudge(obs)
        gap, v_lead = find_leader(
            self.path, s_c, half_l, half_w, obs, -1, 0.5, nudge=self.corridor(), rear_to_center=EGO_REAR_TO_CENTER
        )
        if (
            self.lane_change is not None
            and self.old_path is not None
            and self.s < self.lane_change.t0 + 0.6 * self.lane_change.duration
        ):
            s_old = float(
                project_window(self.old_path, self.old_s - 5, self.old_s + 60, self.rear_pose(t)[None, :2])[0][0]
            )
            g2, v2 = find_leader(self.old_path, s_old + EGO_REAR_TO_CENTER, half_l, half_w, obs, -1, 0.5)
            if g2 < gap:
                gap, v_lead = g2, v2
        red = red_light_gap(tile, self.stop_lines, self.s + EGO_REAR_TO_CENTER + half_l, self.v, t)
        if np.isfinite(red):
            red += self.s0 - STOP_LINE_MARGIN  # stop right at the line, not a jam distance before it
        if red < gap:
            gap, v_lead = red, 0.0
        self._maybe_change_lane(t, obs)
        a_cmd = idm_accel(self.v, self.desired_speed(), gap, v_lead, self.T, self.s0, self.a_max, self.b)
        a_cmd = float(np.clip(a_cmd, self.a_min, self.a_max))
        # braking fades out as the car comes to rest, so stopping has no jerk spike
        a_cmd = max(a_cmd, -self.v / 1.3 - 0.05)
        release = self.jerk_up if self.a >= 0.0 else 3.0  # releasing the brake may be quicker than accelerating
        a = float(np.clip(a_cmd, self.a - self.jerk_down * DT, self.a + release * DT))
        self.s, self.v, self.a = advance(self.s, self.v, a)
        self.old_s += self.v * DT

    def _plan_nudge(self, obs: Obstacles) -> Nudge | None:
        """A nudge past the static objects ahead that jut into the ego's corridor from one side, if a shift of at
        most NUDGE_MAX clears them all (walkers, moving traffic and objects in the lane's middle are waited for)."""
        if len(obs.x) == 0:
            return None
        margin = obs.margin if obs.margin is not None else np.zeros(len(obs.x))
        static = (obs.v < 0.1) & (obs.lookahead_time == 0) & (margin == 0) & (obs.owner != -1)
        if not static.any():
            return None
        s_c = self.s + EGO_REAR_TO_CENTER
        pts = np.stack([obs.x[static], obs.y[static]], -1)
        s_o, lat, hp = project_window(self.path, s_c, s_c + LOOKAHEAD + NUDGE_CLUSTER, pts)
        dh = obs.h[static] - hp
        eff_w, eff_l = _extent_across_along(dh, obs.length[static], obs.width[static])
        inside = self.inside_profile()
        if inside is not None:  # the nudge comes on top of the line through bends
            lat = lat - inside.at(s_o - EGO_REAR_TO_CENTER)[0]
        half_w = EGO_WIDTH / 2
        need = half_w + NUDGE_CLEARANCE - (np.abs(lat) - eff_w / 2)  # shift that clears each object [m]
        ahead = (s_o > s_c + EGO_LENGTH / 2 + 2.0) & (s_o < s_c + LOOKAHEAD + NUDGE_CLUSTER) & (need > 0)
        if not ahead.any():
            return None
        s_first = float(s_o[ahead].min())
        if s_first > s_c + LOOKAHEAD:
            return None  # not yet in the leader search's view
        group = ahead & (s_o < s_first + NUDGE_CLUSTER)
        sides = np.sign(lat[group])
        shift = float(need[group].max())
        if shift > NUDGE_MAX or np.any(sides != sides[0]) or sides[0] == 0:
            return None
        ramp = max(15.0, 3.0 * self.v)
        half_l = EGO_LENGTH / 2
        s_in = float((s_o - eff_l / 2)[group].min()) - EGO_REAR_TO_CENTER - half_l - 1.0
        s_out = float((s_o + eff_l / 2)[group].max()) - EGO_REAR_TO_CENTER + half_l + 1.5
        room = s_in - self.s
        if room < 8.0:
            return None  # too close to shift smoothly: wait behind it
        return Nudge(s_in=s_in, s_out=s_out, offset=-float(sides[0]) * shift, ramp=min(ramp, room))

    def _maybe_change_lane(self, t: float, obs: Obstacles) -> None:
        if self.lane_change is not None and self.s < self.lane_change.t0 + self.lane_change.duration:
            return
        if not self.adjacent_paths or len(obs.x) == 0:
            return
        s_c = self.s + EGO_REAR_TO_CENTER
        pts = np.stack([obs.x, obs.y], -1)
        s_o, lat, _ = project_window(self.path, s_c, s_c + 80.0, pts)
        blockers = (
            (obs.v < 0.5) & (np.abs(lat) < 2.2) & (s_o > s_c + 25.0) & (s_o < s_c + 90.0) & (obs.lookahead_time == 0)
        )
        if not blockers.any():
            return
        s_block = float(s_o[blockers].min())
        for idx in sorted(self.adjacent_paths, key=lambda k: (abs(k - self.lane_index), k)):
            if abs(idx - self.lane_index) != 1:
                continue
            cand = self.adjacent_paths[idx]
            s_new = float(project_window(cand, self.s - 10, self.s + 10, self.rear_pose(t)[None, :2])[0][0])
            s_n, lat_n, _ = project_window(cand, s_new - 30.0, s_block + 40.0, pts)
            busy = (np.abs(lat_n) < 2.6) & (s_n > s_new - 30.0) & (s_n < s_block + 35.0)
            if busy.any():
                continue
            pose = self.rear_pose(t)
            _, lat0, _ = project_window(cand, s_new - 1, s_new + 1, pose[None, :2])
            inside = self.inside_profile(cand)
            if inside is not None:  # the new lane's line through bends is part of where the ego ends up
                lat0 = lat0 - inside.at(s_new)[0]
            room = s_block - (s_new + EGO_REAR_TO_CENTER) - 10.0
            length = max(40.0, 4.5 * self.v)  # [m] keeps the heading change below ~0.16 rad
            if room < length:
                if self.v > 2.0 or room < 12.0:
                    continue  # not enough room at speed: slow down behind the blocker first (still in its lane)
                length = room  # crawling: a short manoeuvre at walking pace
            self.old_path, self.old_s = self.path, self.s
            self.path, self.s, self.lane_index = cand, s_new, idx
            self.lane_change = LaneChange(t0=s_new, duration=length, offset0=float(lat0[0]))
            self.nudge = None  # the lane change starts from where the nudge had put the ego
            self.stop_lines = []
            return

    def record(self, t: float) -> None:
        p = self.rear_pose(t)
        self.states.append((float(p[0]), float(p[1]), float(p[2]), self.v, self.a))

    def lane_change_indicator(self, t: float) -> int:
        lc = self.lane_change
        if lc is None or not (lc.t0 - 5.0 <= self.s <= lc.t0 + lc.duration):
            return IND_OFF
        return IND_LEFT if lc.offset0 < 0 else IND_RIGHT


def ego_box_center(rear: np.ndarray) -> np.ndarray:
    """(..., 3) box-centre pose of the ego from its rear-axle pose."""
    c = rear.copy()
    c[..., 0] += EGO_REAR_TO_CENTER * np.cos(rear[..., 2])
    c[..., 1] += EGO_REAR_TO_CENTER * np.sin(rear[..., 2])
    return c


def follower_obstacles(followers: list[PathFollower], step: int, t: float) -> Obstacles:
    act = [f for f in followers if f.active and t >= 0]
    if not act:
        return Obstacles.concat([])
    poses = np.stack([f.pose(t) for f in act])
    return Obstacles(
        poses[:, 0],
        poses[:, 1],
        poses[:, 2],
        np.array([f.record.length for f in act]),
        np.array([f.record.width for f in act]),
        np.array([f.v for f in act]),
        np.array([id(f) for f in act]),
        np.zeros(len(act)),
    )


def walkers_on_road(drivable, records: list[TrackRecord]) -> dict[int, np.ndarray]:
    """id(record) -> (S,) bool per step for every pedestrian: on the ``drivable`` area (a shapely polygon: the tile's
    :func:`~prodrive.world.tiles.drivable_union`) or within PED_ROAD_BUFFER of it."""
    walkers = [r for r in records if r.category == "pedestrian"]
    if not walkers:
        return {}
    road = shapely.buffer(drivable, PED_ROAD_BUFFER)
    shapely.prepare(road)
    return {id(r): shapely.contains_xy(road, r.xyhv[:, 0], r.xyhv[:, 1]) for r in walkers}


def record_obstacles(
    records: list[TrackRecord], step: int, taus: tuple[float, ...], on_road: dict[int, np.ndarray] | None = None
) -> Obstacles:
    """Scripted / static participants at ``step`` and at future offsets ``taus`` [s] (their futures are known).

    Pedestrians get the extra clearance PED_LATERAL_MARGIN where ``on_road`` (:func:`walkers_on_road`) marks them on
    the road at that step; without ``on_road``, everywhere.
    """
    parts = []
    for tau in taus:
        k = step + int(round(tau / DT))
        sel = [r for r in records if k < len(r.valid) and r.valid[k]]
        if not sel:
            continue
        xyhv = np.stack([r.xyhv[k] for r in sel])
        walker = np.array([r.category == "pedestrian" for r in sel])
        on = (
            walker
            if on_road is None
            else walker & np.array([w and bool(on_road[id(r)][k]) for r, w in zip(sel, walker)])
        )
        parts.append(
            Obstacles(
                xyhv[:, 0],
                xyhv[:, 1],
                xyhv[:, 2],
                np.array([r.length for r in sel]),
                np.array([r.width for r in sel]),
                xyhv[:, 3],
                np.array([id(r) for r in sel]),
                np.full(len(sel), tau),
                np.where(on, PED_LATERAL_MARGIN, 0.0),
                np.where(walker, PED_EXTRA_GAP, 0.0),
            )
        )
    return Obstacles.concat(parts)


#: [s] how far into the scripted actors' true futures the expert sees by default (every world generated before
#: ``WorldConfig.expert_anticipation`` existed)
EXPERT_ANTICIPATION = 3.5
ANTICIPATION_STEP = 0.5  # [s] between the future samples the expert reads


def simulate(
    tile: Tile,
    ego: EgoExpert,
    followers: list[PathFollower],
    scripted: list[TrackRecord],
    num_steps: int,
    anticipation: float = EXPERT_ANTICIPATION,
) -> None:
    """Run the closed loop for ``num_steps`` steps, filling every follower's record and the ego's states.

    The expert sees the scripted actors now and every ANTICIPATION_STEP of their true futures up to ``anticipation``
    [s]. :func:`find_leader` treats a future sample as where the leader stands now and keeps the nearest: a cut-in or
    a walker is met before it enters the lane, a leader that will brake is not (its future samples lie further ahead
    than its present). Background traffic sees the present.
    """
    anticip = tuple(ANTICIPATION_STEP * k for k in range(int(round(anticipation / ANTICIPATION_STEP)) + 1))
    on_road = walkers_on_road(drivable_union(tile), scripted)
    for n in range(num_steps):
        t = n * DT
        _activate_arrivals(followers, ego, t)
        ego_pose = ego_box_center(ego.rear_pose(t))
        ego_obs = Obstacles(
            np.array([ego_pose[0]]),
            np.array([ego_pose[1]]),
            np.array([ego_pose[2]]),
            np.array([EGO_LENGTH]),
            np.array([EGO_WIDTH]),
            np.array([ego.v]),
            np.array([-1]),
            np.zeros(1),
        )
        fol = follower_obstacles(followers, n, t)
        now = record_obstacles(scripted, n, (0.0,), on_road)
        everything = Obstacles.concat([ego_obs, fol, now])
        # record current states first (so step n holds the state at time t), then advance
        for f in followers:
            _record_follower(f, n, t)
        ego.record(t)
        for f in followers:
            if f.active:
                _step_follower(f, tile, everything, t)
        ego.step(t, tile, Obstacles.concat([fol, record_obstacles(scripted, n, anticip, on_road)]))


def _record_follower(f: PathFollower, n: int, t: float) -> None:
    r = f.record
    if not f.active:
        return
    p = f.pose(t)
    r.xyhv[n] = (p[0], p[1], p[2], f.v)
    r.accel[n] = f.a
    r.valid[n] = f.s < f.path.length - 1.0
    lc = f.lane_change
    if lc is not None and lc.t0 - 2.0 <= t <= lc.t0 + lc.duration * 0.8:
        r.indicator[n] = IND_LEFT if lc.offset0 < 0 else IND_RIGHT


def _step_follower(f: PathFollower, tile: Tile, obs: Obstacles, t: float) -> None:
    if f.s >= f.path.length - 1.0:
        f.active = False
        f.start_time = -1.0
        return
    hl, hw = f.record.length / 2, f.record.width / 2
    gap, v_lead = find_leader(f.path, f.s, hl, hw, obs, id(f))
    red = red_light_gap(tile, f.stop_lines, f.s + hl, f.v, t)
    if np.isfinite(red):
        red += f.idm_s0 - STOP_LINE_MARGIN
    if red < gap:
        gap, v_lead = red, 0.0
    a = idm_accel(f.v, f.desired_speed(t), gap, v_lead, f.idm_T, f.idm_s0, f.idm_a, f.idm_b)
    a = float(np.clip(a, -6.0, f.idm_a))
    a = float(np.clip(a, f.a - 4.0 * DT, f.a + 3.0 * DT))
    f.s, f.v, f.a = advance(f.s, f.v, a)


def _activate_arrivals(followers: list[PathFollower], ego: EgoExpert, t: float) -> None:
    """Start waiting arrivals whose entry is free (no vehicle within 14 m of the path start); else retry later."""
    for f in followers:
        if f.active or f.start_time < 0 or t < f.start_time:
            continue
        start = f.path.xy[0]
        others = [g.pose(t)[:2] for g in followers if g.active] + [ego.rear_pose(t)[:2]]
        if min(float(np.hypot(*(start - o))) for o in others) > 14.0:
            f.active = True
        else:
            f.start_time = t + 0.5
