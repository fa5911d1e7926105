"""Per-frame ground-truth boxes (ego frame)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Annotations:
    """3-D boxes of one frame.

    Attributes:
        boxes: (N, 7) x, y, z, length, width, height [m], yaw [rad]; ego rear-axle frame (``BoxIndex``).
        names: (N,) nuPlan categories.
        velocity_3d: (N, 3) [m/s]; ego frame.
        instance_tokens: N per-frame box tokens.
        track_tokens: N tokens stable across frames.
    """

    boxes: np.ndarray
    names: list[str]
    velocity_3d: np.ndarray
    instance_tokens: list[str]
    track_tokens: list[str]

    def __post_init__(self) -> None:
        n = len(self.boxes)
        lengths = {
            "boxes": n,
            "names": len(self.names),
            "velocity_3d": len(self.velocity_3d),
            "instance_tokens": len(self.instance_tokens),
            "track_tokens": len(self.track_tokens),
        }
        if len(set(lengths.values())) != 1:
            raise ValueError(f"Annotations fields have different lengths: {lengths}")
        if np.asarray(self.boxes).shape != (n, 7) or np.asarray(self.velocity_3d).shape != (n, 3):
            raise ValueError(
                f"Annotations shapes must be (N, 7) and (N, 3); got {np.shape(self.boxes)} and "
                f"{np.shape(self.velocity_3d)}"
            )

    @property
    def num_boxes(self) -> int:
        return len(self.boxes)
