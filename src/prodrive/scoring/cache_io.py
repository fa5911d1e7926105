"""Metric-cache files on disk: one gzip'd interchange JSON per scene (docs/scoring.md; safe to read: no pickle).

Layout: ``<cache>/<log_name>/<token>.json.gz`` plus ``<cache>/manifest.json`` (written by ``prodrive cache-metrics``),
which lists every file's SHA-256 under ``files``. Readers verify a file against it (:func:`read_verified`), so a
changed or foreign file is refused by name instead of being scored.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from pathlib import Path

from prodrive.data.atomic import atomic_write_bytes
from prodrive.errors import DataFormatError
from prodrive.scoring.gc_pause import cyclic_gc_paused

CACHE_FORMAT = "prodrive-metric-cache/1"


def cache_file(out: Path, log_name: str, token: str) -> Path:
    return Path(out) / log_name / f"{token}.json.gz"


def write_cache(path: Path, block: dict) -> None:
    atomic_write_bytes(path, gzip.compress(json.dumps(block).encode("utf-8"), compresslevel=6, mtime=0))


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_cache(path: Path, sha256: str | None = None) -> dict:
    """One cache file's interchange block; with ``sha256``, the file must have that hash (else DataFormatError)."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise
    if sha256 is not None and hashlib.sha256(data).hexdigest() != sha256:
        raise DataFormatError(
            f"{path}: changed since prodrive cache-metrics wrote it (its SHA-256 differs from the "
            "manifest's); rebuild the cache, or pass --no-verify to use it anyway"
        )
    try:
        with cyclic_gc_paused():  # ~10^5 lists and floats at once (scoring/gc_pause.py)
            return json.loads(gzip.decompress(data).decode("utf-8"))
    except Exception as e:
        raise DataFormatError(f"{path}: unreadable metric cache ({type(e).__name__}: {e})") from None


def expected_hash(manifest: dict, cache_dir: Path, token: str) -> str:
    """The manifest's SHA-256 of ``token``'s file; a token the manifest does not list is a foreign file."""
    files = manifest.get("files")
    if files is None:
        raise DataFormatError(
            f"{Path(cache_dir) / 'manifest.json'}: no per-file hashes (a cache from an older prodrive); "
            "rebuild it with prodrive cache-metrics, or pass --no-verify"
        )
    if token not in files:
        raise DataFormatError(
            f"{cache_file(cache_dir, manifest['tokens'].get(token, '?'), token)}: not listed in the "
            "cache's manifest (a foreign file)"
        )
    return files[token]


def read_verified(cache_dir: Path, manifest: dict, log_name: str, token: str, verify: bool = True) -> dict:
    """``token``'s cache block, checked against the manifest unless ``verify`` is False."""
    path = cache_file(cache_dir, log_name, token)
    return read_cache(path, expected_hash(manifest, cache_dir, token) if verify else None)


def load_manifest(cache_dir: str | Path, require_complete: bool = True) -> dict:
    """The cache's manifest; with ``require_complete`` an incomplete or partly failed cache is an error."""
    path = Path(cache_dir) / "manifest.json"
    if not path.is_file():
        raise DataFormatError(f"{path}: no metric-cache manifest (run prodrive cache-metrics first)")
    manifest = json.loads(path.read_text())
    if require_complete and (manifest["counts"].get("failed", 0) or len(manifest["tokens"]) != manifest["expected"]):
        raise DataFormatError(
            f"{path}: the metric cache is incomplete ({manifest['counts']}, expected "
            f"{manifest['expected']}); nothing is computed from a partial set of scenes"
        )
    return manifest
