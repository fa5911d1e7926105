"""Traffic participants of the synthetic world and their recorded 10 Hz tracks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from prodrive.geometry.polyline import PolylinePath

# Indicator codes stored per step.
IND_OFF, IND_LEFT, IND_RIGHT, IND_HAZARD = 0, 1, 2, 3


@dataclass
class TrackRecord:
    """A participant's box-centre states at every simulation step (global frame).

    Attributes:
        token: 16-hex track token. category: nuPlan category.
        length, width, height: box size [m].
        xyhv: (S, 4) x, y [m], heading [rad], speed [m/s] per step. valid: (S,) present in the world.
        accel: (S,) longitudinal acceleration [m/s^2]. indicator: (S,) IND_* code. color: RGB for rendering.
        scripted: placed by an event or the roadside (not background traffic). parked: in a parking bay.
    """

    token: str
    category: str
    length: float
    width: float
    height: float
    xyhv: np.ndarray
    valid: np.ndarray
    accel: np.ndarray
    indicator: np.ndarray
    color: tuple[int, int, int] = (180, 180, 180)
    scripted: bool = False
    parked: bool = False  # switched off in a parking bay: never lit

    @property
    def braking(self) -> np.ndarray:
        """(S,) brake lights lit (decelerating harder than 0.4 m/s^2, or standing still in traffic; a parked car's
        stay dark)."""
        if self.parked:
            return np.zeros(len(self.accel), dtype=bool)
        return (self.accel < -0.4) | ((self.xyhv[:, 3] < 0.3) & (self.category == "vehicle"))


def smoothstep5(u: np.ndarray | float) -> np.ndarray:
    """Quintic smoothstep on [0, 1] (zero velocity and acceleration at both ends)."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def smoothstep5_slope(u: np.ndarray | float) -> np.ndarray:
    """d smoothstep5 / du = 30 u^2 (1 - u)^2 on [0, 1], 0 outside."""
    u = np.clip(u, 0.0, 1.0)
    return 30 * u**2 * (1 - u) ** 2


@dataclass
class LaneChange:
    """A lateral transition onto ``path``: offset goes from ``offset0`` to 0 over [t0, t0 + duration]."""

    t0: float
    duration: float
    offset0: float


#: [s] how long a slow-down of :class:`PathFollower` takes to reach its low, holds it, and takes to recover
SLOWDOWN_RAMPS = (2.5, 2.0, 4.0)


def slowdown_factor(slowdowns: tuple[tuple[float, float], ...], t: float) -> float:
    """The desired-speed factor in (0, 1] at time ``t`` [s] of ``(t0, factor)`` slow-downs (the lowest applies)."""
    down, hold, up = SLOWDOWN_RAMPS
    out = 1.0
    for t0, factor in slowdowns:
        u = t - t0
        if u <= 0.0 or u >= down + hold + up:
            continue
        depth = min(u / down, 1.0) if u < down + hold else 1.0 - (u - down - hold) / up
        out = min(out, 1.0 - (1.0 - factor) * depth)
    return out


@dataclass
class PathFollower:
    """A vehicle driving along a path with IDM longitudinal control (state at the box centre).

    ``lights`` maps an s-position of a stop line on the path to the connector id it guards.
    """

    record: TrackRecord
    path: PolylinePath
    s: float
    v: float
    v0: float
    a: float = 0.0
    lane_change: LaneChange | None = None
    stop_lines: list[tuple[float, int]] = field(default_factory=list)
    speed_caps: list[tuple[float, float, float]] = field(default_factory=list)  # (s_start, s_end, v_max)
    idm_T: float = 1.5
    idm_s0: float = 2.5
    idm_a: float = 1.2
    idm_b: float = 2.0
    start_time: float = 0.0  # parked until then
    active: bool = True
    # (t0, factor) slow-downs of the desired speed: from t0 [s] it falls to factor x v0 (SLOWDOWN_RAMPS) and recovers
    slowdowns: tuple[tuple[float, float], ...] = ()

    def lateral_offset(self, t: float) -> tuple[float, float]:
        """Lateral offset [m] and its time derivative [m/s] at time t."""
        lc = self.lane_change
        if lc is None:
            return 0.0, 0.0
        u = (t - lc.t0) / lc.duration
        if u >= 1.0:
            return 0.0, 0.0
        if u <= 0.0:
            return lc.offset0, 0.0
        du = smoothstep5_slope(u) / lc.duration
        return float(lc.offset0 * (1 - smoothstep5(u))), float(-lc.offset0 * du)

    def pose(self, t: float) -> np.ndarray:
        """(3,) box-centre pose on the path including the lateral offset."""
        p = self.path.interpolate(self.s)
        off, doff = self.lateral_offset(t)
        h = p[2]
        xy = p[:2] + off * np.array([-np.sin(h), np.cos(h)])
        dh = np.arctan2(doff, max(self.v, 0.5)) if doff else 0.0
        return np.array([xy[0], xy[1], h + dh])

    def desired_speed(self, t: float | None = None) -> float:
        """IDM's desired speed [m/s]: v0 under the path's speed caps 25 m ahead and, at time ``t``, the slow-downs."""
        v0 = self.v0 * (slowdown_factor(self.slowdowns, t) if t is not None and self.slowdowns else 1.0)
        for s0, s1, vmax in self.speed_caps:
            if self.s < s1 and self.s + 25.0 > s0:
                v0 = min(v0, vmax)
        return v0


def idm_accel(v: float, v0: float, gap: float, v_lead: float, T: float, s0: float, a: float, b: float) -> float:
    """Intelligent Driver Model acceleration (exponent 4).

    Args:
        v, v0: speed and desired speed [m/s]. gap: bumper-to-bumper gap to the leader [m] (inf: none).
        v_lead: leader speed along the path [m/s]. T: headway [s]. s0: jam distance [m]. a, b: accel / comfort decel.
    """
    free = 1.0 - (v / max(v0, 0.1)) ** 4
    if not np.isfinite(gap):
        return a * free
    s_star = s0 + max(0.0, v * T + v * (v - v_lead) / (2.0 * np.sqrt(a * b)))
    return a * (free - (s_star / max(gap, 0.1)) ** 2)
