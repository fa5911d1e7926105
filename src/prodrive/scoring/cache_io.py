"""Metric-cache files on disk: one gzip'd §10 interchange JSON per scene (safe to read: no pickle).

Layout: ``<cache>/<log_name>/<token>.json.gz`` plus ``<cache>/manifest.json`` (written by ``prodrive cache-metrics``).
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from prodrive.data.atomic import atomic_write_bytes
from prodrive.errors import DataFormatError

CACHE_FORMAT = "prodrive-metric-cache/1"


def cache_file(out: Path, log_name: str, token: str) -> Path:
    return Path(out) / log_name / f"{token}.json.gz"


def write_cache(path: Path, block: dict) -> None:
    atomic_write_bytes(path, gzip.compress(json.dumps(block).encode("utf-8"), compresslevel=6, mtime=0))


def read_cache(path: Path) -> dict:
    try:
        return json.loads(gzip.decompress(Path(path).read_bytes()).decode("utf-8"))
    except FileNotFoundError:
        raise
    except Exception as e:
        raise DataFormatError(f"{path}: unreadable metric cache ({type(e).__name__}: {e})") from None


def load_manifest(cache_dir: str | Path, require_complete: bool = True) -> dict:
    """The cache's manifest; with ``require_complete`` an incomplete or partly failed cache is an error."""
    path = Path(cache_dir) / "manifest.json"
    if not path.is_file():
        raise DataFormatError(f"{path}: no metric-cache manifest (run prodrive cache-metrics first)")
    manifest = json.loads(path.read_text())
    if require_complete and (manifest["counts"].get("failed", 0) or len(manifest["tokens"]) != manifest["expected"]):
        raise DataFormatError(f"{path}: the metric cache is incomplete ({manifest['counts']}, expected "
                              f"{manifest['expected']}); nothing is computed from a partial set of scenes")
    return manifest
