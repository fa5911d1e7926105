"""Trajectories and their time sampling (nuPlan ``TrajectorySampling`` semantics)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TrajectorySampling:
    """Time sampling of a trajectory; any two of the three fields determine the third.

    ``num_poses`` counts poses in addition to the initial state (nuPlan convention).
    """

    num_poses: int | None = None
    time_horizon: float | None = None  # [s]
    interval_length: float | None = None  # [s]

    def __post_init__(self) -> None:
        n, h, dt = self.num_poses, self.time_horizon, self.interval_length
        given = sum(v is not None for v in (n, h, dt))
        if given < 2:
            raise ValueError(f"TrajectorySampling needs two of num_poses/time_horizon/interval_length, got {self}")
        if n is None:
            n = int(round(h / dt))
        elif h is None:
            h = n * dt
        elif dt is None:
            dt = h / n
        if n <= 0 or dt <= 0 or abs(n * dt - h) > 1e-9:
            raise ValueError(f"inconsistent TrajectorySampling(num_poses={n}, time_horizon={h}, interval_length={dt})")
        object.__setattr__(self, "num_poses", int(n))
        object.__setattr__(self, "time_horizon", float(h))
        object.__setattr__(self, "interval_length", float(dt))


def _default_sampling() -> TrajectorySampling:
    return TrajectorySampling(time_horizon=4.0, interval_length=0.5)


@dataclass(frozen=True)
class Trajectory:
    """Future poses of the ego rear axle.

    Attributes:
        poses: (T, 3) x, y [m], heading [rad]; current rear-axle frame; t = dt, 2 dt, ..., T dt (current pose excluded).
        trajectory_sampling: the time sampling (default 8 poses x 0.5 s).
    """

    poses: np.ndarray
    trajectory_sampling: TrajectorySampling = field(default_factory=_default_sampling)

    def __post_init__(self) -> None:
        poses = np.asarray(self.poses)
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"Trajectory.poses must have shape (T, 3), got {poses.shape}")
        if poses.shape[0] != self.trajectory_sampling.num_poses:
            raise ValueError(
                f"Trajectory has {poses.shape[0]} poses but its sampling expects {self.trajectory_sampling.num_poses}"
            )
        object.__setattr__(self, "poses", poses)

    def validate(self) -> None:
        """Raise ``ValueError`` if any pose is not finite."""
        if not np.all(np.isfinite(self.poses)):
            raise ValueError("Trajectory.poses contains NaN or inf")
