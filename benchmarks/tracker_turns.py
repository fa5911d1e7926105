"""How far navsim's tracked replay leaves an ideal turn, against turn radius and speed.

A logged trajectory is scored after navsim's LQR tracker and kinematic bicycle have replayed it (``scoring.simulate``)
from the scene's initial state, whose steering angle navsim always sets to zero. This script drives an ideal path
(straight, an 8 m clothoid into an arc of radius R, the arc, an 8 m clothoid out, straight: a 90 degree right turn) at
constant speed v, starts a scene every 2 m from 4 s before the turn to its end, replays the 8 future poses of each
(2 Hz, as a human trajectory) and reports the largest lateral error of the tracked rear axle from the path: towards
the outside of the turn and towards the inside (the kerb of a right turn). With ``--true-steering`` the replay starts
from the path's steering angle instead (not what navsim does; it isolates the zero-steering start). The world's
expert turns at v = sqrt(1.2 m/s^2 * R), at most 5 m/s (``world.simulation.TURN_LATERAL_ACCEL``,
``world.network.TURN_SPEED_LIMIT``; docs/world.md, "Junction turns and the tracked replay").

Usage: python benchmarks/tracker_turns.py [--json FILE] [--true-steering]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import torch

from prodrive.datatypes.vehicle import PACIFICA
from prodrive.geometry.polyline import PolylinePath
from prodrive.scoring.interpolate import reference_poses
from prodrive.scoring.simulate import simulate
from prodrive.world.network import TURN_SPEED_LIMIT
from prodrive.world.simulation import TURN_LATERAL_ACCEL

RADII = (10.0, 15.0, 20.0, 25.0)  # [m]
SPEEDS = (4.0, 5.0, 6.0, 7.0, 8.0)  # [m/s]
RAMP = 8.0  # [m] clothoid length in and out
PRE = 40.0  # [m] straight before the turn
DS = 0.1  # [m] path resolution


def turn_path(radius: float, angle: float = np.pi / 2) -> tuple[PolylinePath, np.ndarray]:
    """(path, curvature per DS step) of the right turn; the turn starts at arc length PRE."""
    k = 1.0 / radius
    arc = max(0.0, (angle - k * RAMP) / k)
    ramp = np.linspace(0.0, k, int(RAMP / DS) + 1)[1:]
    kappa = np.concatenate(
        [np.zeros(int(PRE / DS)), ramp, np.full(int(arc / DS), k), ramp[::-1], np.zeros(int(60.0 / DS))]
    )
    heading = -np.concatenate([[0.0], np.cumsum(kappa) * DS])[:-1]  # right turn: heading decreases
    xy = np.cumsum(np.stack([np.cos(heading), np.sin(heading)], -1) * DS, 0)
    return PolylinePath.from_points(xy), kappa


def worst_errors(radius: float, v: float, true_steering: bool) -> tuple[float, float]:
    """(largest outside error, largest inside error) [m] of the tracked rear axle over the scene starts."""
    path, kappa = turn_path(radius)
    grid = np.arange(0.0, path.length, 0.05)
    dense = path.interpolate(grid)  # (G, 3)
    turn_len = 2 * RAMP + max(0.0, (np.pi / 2 - RAMP / radius) * radius)
    worst_out, worst_in = 0.0, 0.0
    for s0 in np.arange(PRE - 4.0 * v, PRE + turn_len, 2.0):
        q = path.interpolate(s0 + v * np.arange(0.0, 4.01, 0.5))  # (9, 3) now and the 8 future poses
        x0, y0, h0 = q[0]
        c, s = np.cos(h0), np.sin(h0)
        dx, dy = q[1:, 0] - x0, q[1:, 1] - y0
        rel = np.stack([c * dx + s * dy, -s * dx + c * dy, q[1:, 2] - h0], -1)  # (8, 3) ego frame
        steer = float(np.arctan(PACIFICA.wheel_base * -kappa[min(int(s0 / DS), len(kappa) - 1)]))
        ego = torch.tensor([[x0, y0, h0, v, 0.0, 0.0, 0.0, steer if true_steering else 0.0, 0.0, 0.0, 0.0]])
        ego = ego.double()
        ref = reference_poses(torch.tensor(rel)[None, None], ego, [1_000_000_000])
        states = simulate(ref, ego[:, None, :])[0, 0].numpy()  # (41, 11)
        d = np.hypot(dense[None, :, 0] - states[:, None, 0], dense[None, :, 1] - states[:, None, 1])
        near = dense[np.argmin(d, axis=1)]  # (41, 3) closest path points
        off = states[:, :2] - near[:, :2]
        lateral = -np.sin(near[:, 2]) * off[:, 0] + np.cos(near[:, 2]) * off[:, 1]  # + left = outside of a right turn
        worst_out, worst_in = max(worst_out, float(lateral.max())), min(worst_in, float(lateral.min()))
    return worst_out, worst_in


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--true-steering", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    rows = []
    print(f"tracked replay of a 90 deg right turn ({'path' if args.true_steering else 'zero'} initial steering)")
    print("R [m] | expert v [m/s] | " + " | ".join(f"v={v:.0f}: out / in [m]" for v in SPEEDS))
    for radius in RADII:
        cells = []
        for v in SPEEDS:
            out, inside = worst_errors(radius, v, args.true_steering)
            rows.append({"radius": radius, "speed": v, "outside": round(out, 3), "inside": round(-inside, 3)})
            cells.append(f"{out:.2f} / {-inside:.2f}")
        v_exp = min(TURN_SPEED_LIMIT, float(np.sqrt(TURN_LATERAL_ACCEL * radius)))
        print(f"{radius:5.0f} | {v_exp:14.1f} | " + " | ".join(f"{c:>18s}" for c in cells))
    print(f"{time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as f:
            machine = platform.processor() or platform.machine()
            json.dump({"machine": machine, "true_steering": args.true_steering, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
