"""Binary PCD files of the nuPlan merged point cloud (fields x y z intensity ring lidar_info).

Follows the header rules of nuplan-devkit ``PointCloud.parse_header``: exactly the ten keys VERSION, FIELDS, SIZE,
TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA (``#`` lines skipped), integer VIEWPOINT, ``DATA binary`` only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prodrive.data.atomic import atomic_write_bytes
from prodrive.errors import DataFormatError

PCD_FIELDS = ("x", "y", "z", "intensity", "ring", "lidar_info")
_HEADER_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
_TYPE_CHAR = {"F": "f", "I": "i", "U": "u"}


def encode_pcd(points: np.ndarray) -> bytes:
    """Encode a (6, N) cloud as binary PCD with six ``F 4`` fields."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[0] != 6:
        raise ValueError(f"a merged point cloud must have shape (6, N), got {points.shape}")
    n = points.shape[1]
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\n"
        "VERSION 0.7\n"
        f"FIELDS {' '.join(PCD_FIELDS)}\n"
        "SIZE 4 4 4 4 4 4\n"
        "TYPE F F F F F F\n"
        "COUNT 1 1 1 1 1 1\n"
        f"WIDTH {n}\n"
        "HEIGHT 1\n"
        "VIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {n}\n"
        "DATA binary\n"
    )
    return header.encode("ascii") + np.ascontiguousarray(points.T).astype("<f4").tobytes()


def write_pcd(path: str | Path, points: np.ndarray) -> None:
    atomic_write_bytes(path, encode_pcd(points))


def decode_pcd(data: bytes, source: str = "<bytes>") -> np.ndarray:
    """Decode binary PCD bytes into a float32 (6, N) array (rows x, y, z, intensity, ring, lidar_info).

    Raises:
        DataFormatError: malformed header, unsupported DATA mode, missing fields or truncated payload.
    """
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise DataFormatError(f"{source}: PCD header is truncated (no DATA line)")
        line = data[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        key = key.upper()
        if key in header:
            raise DataFormatError(f"{source}: PCD header key {key} appears twice")
        header[key] = values
        if key == "DATA":
            break
    if set(header) != set(_HEADER_KEYS):
        raise DataFormatError(f"{source}: PCD header keys must be exactly {list(_HEADER_KEYS)}, got {list(header)}")
    if header["DATA"] != ["binary"]:
        raise DataFormatError(f"{source}: only 'DATA binary' PCD is supported, got DATA {' '.join(header['DATA'])}")
    try:
        [int(v) for v in header["VIEWPOINT"]]
        n = int(header["POINTS"][0])
        sizes = [int(s) for s in header["SIZE"]]
        counts = [int(c) for c in header["COUNT"]]
    except ValueError as e:
        raise DataFormatError(f"{source}: PCD header has a non-integer value ({e})") from None
    names = header["FIELDS"]
    if any(c != 1 for c in counts) or not (len(names) == len(sizes) == len(header["TYPE"]) == len(counts)):
        raise DataFormatError(f"{source}: PCD FIELDS/SIZE/TYPE/COUNT disagree or COUNT != 1")
    missing = [f for f in PCD_FIELDS if f not in names]
    if missing:
        raise DataFormatError(f"{source}: PCD lacks fields {missing}")
    try:
        dtype = np.dtype([(nm, f"<{_TYPE_CHAR[t.upper()]}{s}") for nm, t, s in zip(names, header["TYPE"], sizes)])
    except KeyError as e:
        raise DataFormatError(f"{source}: unsupported PCD TYPE {e}") from None
    need = n * dtype.itemsize
    if len(data) - pos < need:
        raise DataFormatError(f"{source}: PCD payload truncated ({len(data) - pos} of {need} bytes)")
    rec = np.frombuffer(data, dtype=dtype, count=n, offset=pos)
    return np.stack([rec[f].astype(np.float32) for f in PCD_FIELDS])


def read_pcd(path: str | Path) -> np.ndarray:
    path = Path(path)
    return decode_pcd(path.read_bytes(), source=str(path))
