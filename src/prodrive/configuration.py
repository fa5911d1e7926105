"""The one field check and the one ``key=value`` coercion that every frozen-dataclass config uses."""

from __future__ import annotations

import dataclasses
from typing import Any

from prodrive.errors import ConfigError


def check_keys(cls: type, keys, where: str) -> None:
    """Raise :class:`ConfigError` naming every key of ``keys`` that is not a field of dataclass ``cls``."""
    known = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(keys) - known)
    if bad:
        raise ConfigError(f"unknown {where} key(s) {bad}; {cls.__name__} has {sorted(known)}")


def coerce(value: str, like: Any, key: str) -> Any:
    """The string ``value`` of an override as the type of the field's current value ``like``."""
    if isinstance(like, bool):
        if value.lower() in ("true", "1", "yes"):
            return True
        if value.lower() in ("false", "0", "no"):
            return False
        raise ConfigError(f"{key}: expected a boolean, got {value!r}")
    if isinstance(like, tuple):
        items = [v for v in value.strip("()[] ").split(",") if v.strip()]
        kind = type(like[0]) if like else str
        try:
            return tuple(kind(v.strip()) for v in items)
        except ValueError:
            raise ConfigError(f"{key}: expected a comma-separated list of {kind.__name__}, got {value!r}") from None
    try:
        return type(like)(value) if like is not None else value
    except ValueError:
        raise ConfigError(f"{key}: expected {type(like).__name__}, got {value!r}") from None
