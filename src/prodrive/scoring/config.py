"""Scorer configuration (field names and defaults identical to navsim v1.1 ``PDMScorerConfig``) and constants."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum, IntEnum

from prodrive.datatypes.vehicle import PACIFICA as PACIFICA  # noqa: F401 (the scorer's default ego)
from prodrive.datatypes.vehicle import VehicleParameters as VehicleParameters


class ScoringMode(str, Enum):
    """``navsim``: reproduce navsim v1.1 to float64 round-off, quirks included.
    ``stable``: a true first-difference jerk regulariser and linear solves instead of ``pinv`` (navsim#52, #136)."""

    NAVSIM = "navsim"
    STABLE = "stable"


@dataclass(frozen=True)
class PDMScorerConfig:
    """Mirrors navsim/planning/simulation/planner/pdm_planner/scoring/pdm_scorer.py@v1.1 ``PDMScorerConfig``."""

    progress_weight: float = 5.0
    ttc_weight: float = 5.0
    comfortable_weight: float = 2.0
    driving_direction_weight: float = 0.0
    driving_direction_horizon: float = 1.0  # [s]
    driving_direction_compliance_threshold: float = 2.0  # [m]
    driving_direction_violation_threshold: float = 6.0  # [m]
    stopped_speed_threshold: float = 5e-03  # [m/s] (ttc)
    progress_distance_threshold: float = 5.0  # [m]
    mode: ScoringMode = ScoringMode.NAVSIM
    # How the tracker's regularised normal equations (symmetric positive definite) are solved. navsim uses
    # numpy pinv; "cholesky" gives the same solution to float64 round-off about 10x faster; "pinv" is a
    # (symmetric) pseudo-inverse like navsim's.
    lstsq_solver: str = "cholesky"

    def __post_init__(self) -> None:
        if self.lstsq_solver not in ("cholesky", "pinv"):
            raise ValueError(f"lstsq_solver must be 'cholesky' or 'pinv', got {self.lstsq_solver!r}")


NUM_POSES = 40  # simulated steps (4 s at 0.1 s)
INTERVAL = 0.1  # [s] proposal sampling
SIM_DT = 100_000 * 1e-6  # [s] nuPlan TimePoint difference of 0.1 s, as the simulator sees it
NUM_OBS_FRAMES = 51  # GT observation maps at 0.0 ... 5.0 s


class StateIndex(IntEnum):
    """Columns of the 11-D state array (navsim ``StateIndex``)."""

    X = 0
    Y = 1
    HEADING = 2
    VELOCITY_X = 3
    VELOCITY_Y = 4
    ACCELERATION_X = 5
    ACCELERATION_Y = 6
    STEERING_ANGLE = 7
    STEERING_RATE = 8
    ANGULAR_VELOCITY = 9
    ANGULAR_ACCELERATION = 10


class BBCoordsIndex(IntEnum):
    FRONT_LEFT = 0
    REAR_LEFT = 1
    REAR_RIGHT = 2
    FRONT_RIGHT = 3
    CENTER = 4


class EgoAreaIndex(IntEnum):
    MULTIPLE_LANES = 0
    NON_DRIVABLE_AREA = 1
    ONCOMING_TRAFFIC = 2


class MapType(IntEnum):
    """Polygon types of the drivable-area map (nuPlan SemanticMapLayer subset)."""

    ROADBLOCK = 0
    LANE = 1
    LANE_CONNECTOR = 2
    INTERSECTION = 3
    CARPARK_AREA = 4
    DRIVABLE_AREA = 5


AGENT_TYPES = frozenset({"vehicle", "pedestrian", "bicycle", "ego"})
