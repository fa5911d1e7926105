"""Domain exceptions shared by every prodrive package."""

from __future__ import annotations


class ProdriveError(Exception):
    """Base class of all prodrive errors."""


class DataFormatError(ProdriveError, ValueError):
    """A file or record does not follow the NAVSIM v1 on-disk format (names the file and the field)."""


class UnsafePickleError(DataFormatError):
    """A pickle asked for a global outside the allow-list of the restricted unpickler."""


class SceneNotFoundError(ProdriveError, KeyError):
    """A scene token is not part of the loaded split."""


class MapError(ProdriveError, ValueError):
    """A map is missing, incomplete or inconsistent."""


class ConfigError(ProdriveError, ValueError):
    """A configuration has an unknown key or an invalid value."""
