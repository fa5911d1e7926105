"""Which scenes a training run learns from and which it validates on (one place for every agent).

Validation holds out the first ``data.val_fraction`` of the training split's logs (sorted by name), whole logs, so no
validation scene shares frames with a training scene. ``data.train_filter`` narrows the *training* scenes to the
tokens of a scene-filter YAML, as navsim trains on navtrain (the curated scenes of navtrain.yaml) rather than on every
window of its logs; the validation logs stay the same, so runs with and without the filter are validated alike
(docs/data.md, "Training scenes"). ``data.limit_scenes`` keeps the first N training scenes (learning curves).
"""

from __future__ import annotations

from pathlib import Path

from prodrive.data.loader import SceneLoader
from prodrive.data.scene_filter import load_scene_filter
from prodrive.errors import ConfigError
from prodrive.training.config import DataConfig


def split_logs(loader: SceneLoader, val_fraction: float) -> tuple[list[str], list[str]]:
    """(training tokens, validation tokens): the first ``val_fraction`` of the logs (at least one) validate."""
    per_log = loader.get_tokens_list_per_log()
    logs = sorted(per_log)
    n_val = max(1, int(round(len(logs) * val_fraction))) if len(logs) > 1 else 0
    val_logs = set(logs[:n_val])
    train = [t for log in logs if log not in val_logs for t in per_log[log]]
    val = [t for log in logs if log in val_logs for t in per_log[log]]
    return train, val


def training_tokens(loader: SceneLoader, data: DataConfig) -> tuple[list[str], list[str]]:
    """(training tokens, validation tokens) of a run: :func:`split_logs`, then ``data.train_filter`` and
    ``data.limit_scenes`` on the training side (``limit_scenes`` also keeps ``N // 8`` validation scenes).

    Raises:
        ConfigError: ``data.train_filter`` names a missing file, a filter without explicit tokens, or one that keeps
            no training scene.
    """
    train, val = split_logs(loader, data.val_fraction)
    if data.train_filter:
        path = Path(data.train_filter)
        if not path.is_file():
            raise ConfigError(f"data.train_filter: {path} is not a file")
        wanted = load_scene_filter(path).tokens
        if wanted is None:
            raise ConfigError(f"data.train_filter: {path} lists no tokens (a curated filter names its scenes)")
        wanted = set(wanted)
        train = [t for t in train if t in wanted]
        if not train:
            raise ConfigError(f"data.train_filter: no training scene of the split is among the tokens of {path}")
    if data.limit_scenes:
        train = train[: data.limit_scenes]
        val = val[: max(1, data.limit_scenes // 8)]
    return train, val
