"""Configuration and presets of the synthetic world generator."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

from prodrive.errors import ConfigError
from prodrive.world.calibration import LidarConfig
from prodrive.world.scenario import FAMILY_EVENTS, LEADER_BRAKING
from prodrive.world.simulation import ANTICIPATION_STEP, EXPERT_STYLES, JUNCTION_TURN_SPEEDS
from prodrive.world.simulation import EXPERT_ANTICIPATION as DEFAULT_ANTICIPATION
from prodrive.world.tiles import JUNCTION_SIZES, ROAD_SHAPES


def config_record(cfg: "WorldConfig") -> dict:
    """``cfg`` as world.json and the resume plan record it: every field, but ``expert_anticipation``,
    ``expert_style``, ``junction_size``, ``junction_turn_share``, ``junction_turn_speed`` and ``leader_braking`` only
    when they differ from what every earlier world was made with (:data:`DEFAULT_ANTICIPATION`, "uniform", "roomy",
    None, "fixed", "once"), so those worlds regenerate identically."""
    out = asdict(cfg)
    if cfg.expert_anticipation == DEFAULT_ANTICIPATION:
        del out["expert_anticipation"]
    if cfg.expert_style == "uniform":
        del out["expert_style"]
    if cfg.junction_size == "roomy":
        del out["junction_size"]
    if cfg.junction_turn_share is None:
        del out["junction_turn_share"]
    if cfg.leader_braking == "once":
        del out["leader_braking"]
    if cfg.junction_turn_speed == "fixed":
        del out["junction_turn_speed"]
    return out


@dataclass(frozen=True)
class WorldConfig:
    """What ``prodrive world`` generates.

    Attributes:
        preset: name of the preset this config came from.
        num_train_logs / num_test_logs: logs per split. frames_per_log: 2 Hz frames per log (scenes = frames - 13).
        camera_width / camera_height: rendered resolution [px] (intrinsics scale from nuPlan's 1920 x 1080).
        lidar: the LiDAR rig. family_weights: relative frequency of each road family (weight 0 leaves
            a family out).
        secondary_event_prob: chance of a second, independent event (jaywalker, roadwork) on road families.
        max_attempts: re-simulations allowed for a log whose expert collides or is faulted by the expert check
            (half on the log's map, half on a regenerated one; then the log is reported).
        repair_attempts: more re-simulations, with the expert on the line through bends, for a log the expert check
            still faults after ``max_attempts`` (``world/generator.py: generate_log``; none if
            ``expert_curve_inside`` is already on).
        road_shapes: "arcs" (one arc per curve tile, junction arms at right angles) or "varied" (S-bends, compound
            curves, side arms 75-105 degrees off the through road); ``world/tiles.py: ROAD_SHAPES``. The benchmark
            presets (small, medium, full) and the demo use "varied": the road must be seen, not extrapolated
            (docs/world.md "Road shapes"); ``ci`` keeps "arcs", and the studies recorded on arcs worlds name it.
            "winding": varied's junctions, and every curve tile bend after bend (``world/tiles.py:
            _winding_segments``; docs/world.md, "Road shapes"); "twisty": the same with tighter bends (radius 25-60
            m) closer together (0-15 m of straight between); "spaced": bends with 35-70 m of straight between.
        expert_curve_inside: the expert keeps to the inside of its lane in bends of road tiles
            (``world/simulation.py: curve_inside_profile``).
        expert_anticipation: [s] how far into the scripted actors' true futures the expert sees (0.5 s steps;
            ``world/simulation.py: simulate``): 3.5 reacts to a cut-in or a walker stepping out up to 3.5 s before
            it happens (every world before the field existed); 0 reacts to the present only.
            Recorded in world.json only when it differs from 3.5, so the worlds documented before it regenerate
            byte for byte (docs/world.md, "How far ahead it sees").
        expert_style: "uniform" (every log's expert is one driver, every world before the field existed) or "varied"
            (each log draws its own driver: desired speed, headway, acceleration, braking, how fast it takes bends;
            ``world/simulation.py: DriverStyle``, recorded per log in world.json). Recorded in world.json only when
            "varied" (docs/world.md, "Who drives").
        junction_size: "roomy" (arm mouths 13 m beyond the widest arm's half-width, every world before the field
            existed), "compact" (6 m: city junctions, where a turn taken at the wrong place leaves the road) or
            "varied" (5-13 m, drawn per junction); ``world/tiles.py: JUNCTION_SIZES``. Recorded in world.json only
            when not "roomy" (docs/world.md, "Junction size and how often the route turns").
        junction_turn_share: None (the ego's movement through a junction drawn uniformly from the junction's
            movements: two in three turn; every world before the field) or the probability that it turns left or
            right (``world/tiles.py: build_tile``). Recorded in world.json only when set (same section).
        junction_turn_speed: "fixed" (every junction turn at TURN_LATERAL_ACCEL, 1.2 m/s^2, so the turning speed
            sqrt(1.2 R) gives the radius away; every world before the field) or "varied" (each log's expert turns at
            its own 0.5-1.2 m/s^2, ``world/simulation.py: TURN_LATERAL_ACCEL_RANGE``, recorded per log). Recorded in
            world.json only when "varied" (docs/world.md, "How fast the expert turns").
        leader_braking: how traffic ahead brakes: "once" (a ``lead_brake`` leader brakes once, background cars
            keep their desired speed; every world before the field) or "stop_and_go" (that leader brakes again and
            again, every background car's desired speed dips again and again; ``world/scenario.py:
            LEADER_BRAKING``). Recorded in world.json only when "stop_and_go" (docs/world.md, "Stop-and-go traffic").
    """

    preset: str = "ci"
    num_train_logs: int = 4
    num_test_logs: int = 2
    frames_per_log: int = 24
    camera_width: int = 384
    camera_height: int = 216
    lidar: LidarConfig = field(default_factory=lambda: LidarConfig(num_azimuths=360))
    family_weights: tuple[tuple[str, float], ...] = (
        ("straight", 0.25),
        ("curve", 0.2),
        ("t_junction", 0.2),
        ("cross_junction", 0.2),
        ("carpark", 0.15),
    )
    secondary_event_prob: float = 0.3
    max_attempts: int = 8
    repair_attempts: int = 4
    road_shapes: str = "arcs"
    expert_curve_inside: bool = False
    expert_anticipation: float = DEFAULT_ANTICIPATION
    expert_style: str = "uniform"
    junction_size: str = "roomy"
    junction_turn_share: float | None = None
    junction_turn_speed: str = "fixed"
    leader_braking: str = "once"

    def __post_init__(self) -> None:
        steps = self.expert_anticipation / ANTICIPATION_STEP
        if not (0.0 <= self.expert_anticipation <= 5.0 and abs(steps - round(steps)) < 1e-9):
            raise ConfigError(
                f"expert_anticipation must be a multiple of 0.5 s in [0, 5], got {self.expert_anticipation}"
            )
        if self.expert_style not in EXPERT_STYLES:
            raise ConfigError(f"expert_style {self.expert_style!r}: choose from {EXPERT_STYLES}")
        if self.junction_turn_share is not None and not 0.0 <= self.junction_turn_share <= 1.0:
            raise ConfigError(f"junction_turn_share must lie in [0, 1], got {self.junction_turn_share}")
        if self.junction_size not in JUNCTION_SIZES:
            raise ConfigError(f"junction_size {self.junction_size!r}: choose from {JUNCTION_SIZES}")
        if self.junction_turn_speed not in JUNCTION_TURN_SPEEDS:
            raise ConfigError(f"junction_turn_speed {self.junction_turn_speed!r}: choose from {JUNCTION_TURN_SPEEDS}")
        if self.leader_braking not in LEADER_BRAKING:
            raise ConfigError(f"leader_braking {self.leader_braking!r}: choose from {LEADER_BRAKING}")
        if self.road_shapes not in ROAD_SHAPES:
            raise ConfigError(f"road_shapes {self.road_shapes!r}: choose from {ROAD_SHAPES}")
        names = [name for name, _ in self.family_weights]
        unknown = sorted(set(names) - set(FAMILY_EVENTS))
        if unknown or len(set(names)) != len(names):
            raise ConfigError(
                f"family_weights {names}: each of {tuple(FAMILY_EVENTS)} at most once"
                + (f" (unknown: {unknown})" if unknown else " (a family named twice)")
            )
        weights = [w for _, w in self.family_weights]
        if not all(isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in weights) or sum(weights) <= 0:
            raise ConfigError(f"family_weights {list(self.family_weights)}: weights must be finite, >= 0, not all 0")
        if self.max_attempts < 1 or self.repair_attempts < 0:
            raise ConfigError(
                f"max_attempts must be >= 1 and repair_attempts >= 0, got {self.max_attempts} / {self.repair_attempts}"
            )


PRESETS: dict[str, WorldConfig] = {
    "ci": WorldConfig(),
    "small": WorldConfig(
        preset="small",
        num_train_logs=86,
        num_test_logs=18,
        frames_per_log=60,
        camera_width=480,
        camera_height=270,
        lidar=LidarConfig(num_azimuths=450),
        road_shapes="varied",
    ),
    "full": WorldConfig(
        preset="full",
        num_train_logs=852,
        num_test_logs=128,
        frames_per_log=60,
        camera_width=640,
        camera_height=360,
        lidar=LidarConfig(num_azimuths=720),
        road_shapes="varied",
    ),
}


# the learning curve's 16k-scene point: the `small` sensors and test split with 4x its training logs (340 x 47 = 15,980
# training scenes); about 3 h on 2 cores, resumable (rerun the same command)
PRESETS["medium"] = replace(PRESETS["small"], preset="medium", num_train_logs=340)


def world_config(preset: str, **overrides) -> WorldConfig:
    """The preset ``preset`` with field overrides (unknown fields raise ``TypeError``)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown world preset {preset!r}; choose from {sorted(PRESETS)}")
    return replace(PRESETS[preset], **overrides)


def parse_family_weights(text: str, base: tuple[tuple[str, float], ...]) -> tuple[tuple[str, float], ...]:
    """``base`` (a preset's ``family_weights``) with the weights ``text`` names, e.g. ``"curve=0.4,carpark=0"``;
    a family ``text`` does not name keeps its weight, and weight 0 leaves a family out. The result is checked by
    :class:`WorldConfig` like any other."""
    weights = dict(base)
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        try:
            weight = float(value)
        except ValueError:
            weight = None
        if not sep or weight is None:
            raise ConfigError(f"--family-weights {text!r}: expected NAME=WEIGHT[,NAME=WEIGHT...], got {item!r}")
        if name not in FAMILY_EVENTS:
            raise ConfigError(f"--family-weights: unknown family {name!r}; choose from {tuple(FAMILY_EVENTS)}")
        weights[name] = weight
    return tuple(weights.items())
