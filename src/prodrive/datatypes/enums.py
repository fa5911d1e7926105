"""Column indices and name tables of the NAVSIM v1 format."""

from __future__ import annotations

from enum import IntEnum

NAVSIM_INTERVAL_LENGTH = 0.5  # [s] log sampling interval (2 Hz)

#: Camera keys as stored in the log pickles (upper case); navsim lower-cases them for ``Cameras`` attributes.
CAMERA_NAMES: tuple[str, ...] = ("CAM_F0", "CAM_L0", "CAM_L1", "CAM_L2", "CAM_R0", "CAM_R1", "CAM_R2", "CAM_B0")

#: nuPlan tracked-object categories allowed in ``anns.gt_names``.
NUPLAN_CATEGORIES: tuple[str, ...] = (
    "vehicle",
    "pedestrian",
    "bicycle",
    "traffic_cone",
    "barrier",
    "czone_sign",
    "generic_object",
)
AGENT_CATEGORIES: frozenset[str] = frozenset({"vehicle", "pedestrian", "bicycle"})

#: The four nuPlan map locations; navsim asserts ``map_location`` is one of them.
MAP_LOCATIONS: tuple[str, ...] = ("sg-one-north", "us-ma-boston", "us-nv-las-vegas-strip", "us-pa-pittsburgh-hazelwood")
MAP_VERSION = "nuplan-maps-v1.0"


class PoseIndex(IntEnum):
    """Columns of a pose (x, y, heading)."""

    X = 0
    Y = 1
    HEADING = 2


class BoxIndex(IntEnum):
    """Columns of ``anns.gt_boxes`` (navsim ``BoundingBoxIndex``)."""

    X = 0
    Y = 1
    Z = 2
    LENGTH = 3
    WIDTH = 4
    HEIGHT = 5
    HEADING = 6


class LidarIndex(IntEnum):
    """Rows of the (6, N) merged point cloud."""

    X = 0
    Y = 1
    Z = 2
    INTENSITY = 3
    RING = 4
    ID = 5
