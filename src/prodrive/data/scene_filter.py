"""Scene filters (navsim ``SceneFilter``) and reading navsim's scene-filter YAML files as they are."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

from prodrive.errors import ConfigError

NAVSIM_FILTER_TARGET = "navsim.common.dataloader.SceneFilter"
_HYDRA_KEYS = {"_target_", "_convert_"}

#: navsim's train_test_split -> data split (docs/data.md); synthetic worlds add theirs in world.json.
NAVSIM_DATA_SPLITS: dict[str, str] = {
    "mini": "mini",
    "navmini": "mini",
    "warmup_test_e2e": "mini",
    "trainval": "trainval",
    "navtrain": "trainval",
    "test": "test",
    "navtest": "test",
    "private_test_e2e": "private_test_e2e",
}


@dataclass(frozen=True)
class SceneFilter:
    """Which windows of which logs are scenes (navsim/common/dataloader.py@v1.1 semantics).

    Attributes:
        num_history_frames: frames up to and including the current one (>= 1).
        num_future_frames: frames after the current one (>= 0).
        frame_interval: stride between window starts; None means non-overlapping windows (= total frames).
        has_route: drop windows whose current frame has no route roadblocks.
        max_scenes: stop after this many scenes. log_names / tokens: restrict to these (None: all).
    """

    num_history_frames: int = 4
    num_future_frames: int = 10
    frame_interval: int | None = None
    has_route: bool = True
    max_scenes: int | None = None
    log_names: tuple[str, ...] | None = None
    tokens: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.num_history_frames < 1:
            raise ConfigError(f"SceneFilter.num_history_frames must be >= 1, got {self.num_history_frames}")
        if self.num_future_frames < 0:
            raise ConfigError(f"SceneFilter.num_future_frames must be >= 0, got {self.num_future_frames}")
        if self.frame_interval is None:
            object.__setattr__(self, "frame_interval", self.num_frames)
        if self.frame_interval < 1:
            raise ConfigError(f"SceneFilter.frame_interval must be >= 1, got {self.frame_interval}")
        for name in ("log_names", "tokens"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, tuple(str(x) for x in v))

    @property
    def num_frames(self) -> int:
        return self.num_history_frames + self.num_future_frames

    def to_yaml_dict(self) -> dict:
        """The navsim YAML form (``_target_`` included, lists for log names and tokens)."""
        d = {"_target_": NAVSIM_FILTER_TARGET, "_convert_": "all"}
        for f in fields(self):
            v = getattr(self, f.name)
            d[f.name] = list(v) if isinstance(v, tuple) else v
        return d


def load_scene_filter(path: str | Path) -> SceneFilter:
    """Read a navsim scene-filter YAML (navtrain.yaml, navtest.yaml, ...) or one of ours.

    Raises:
        ConfigError: malformed YAML, unknown keys (Hydra would pass them to SceneFilter), bad values.
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: malformed YAML ({e})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a scene filter must be a mapping, got {type(data).__name__}")
    allowed = {f.name for f in fields(SceneFilter)}
    unknown = sorted(set(data) - allowed - _HYDRA_KEYS)
    if unknown:
        raise ConfigError(
            f"{path}: unknown scene-filter keys {unknown}; allowed: {sorted(allowed)} plus _target_/_convert_"
        )
    target = data.get("_target_")
    if target is not None and target != NAVSIM_FILTER_TARGET:
        warnings.warn(f"{path}: _target_ is {target!r}, expected {NAVSIM_FILTER_TARGET!r}", stacklevel=2)
    kwargs = {k: v for k, v in data.items() if k in allowed}
    for k in ("num_history_frames", "num_future_frames", "frame_interval", "max_scenes"):
        if kwargs.get(k) is not None and not isinstance(kwargs[k], int):
            raise ConfigError(f"{path}: {k} must be an integer or null, got {kwargs[k]!r}")
    for k in ("log_names", "tokens"):
        if kwargs.get(k) is not None and not isinstance(kwargs[k], list):
            raise ConfigError(f"{path}: {k} must be a list or null, got {type(kwargs[k]).__name__}")
    if "has_route" in kwargs and not isinstance(kwargs["has_route"], bool):
        raise ConfigError(f"{path}: has_route must be true/false")
    return SceneFilter(**kwargs)


def save_scene_filter(path: str | Path, scene_filter: SceneFilter) -> None:
    from prodrive.data.atomic import atomic_write_text

    atomic_write_text(path, yaml.safe_dump(scene_filter.to_yaml_dict(), sort_keys=False))
