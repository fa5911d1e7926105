"""Writers for the NAVSIM v1 on-disk format: log pickles and sensor blobs under a dataset root."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prodrive.data.images import write_jpeg
from prodrive.data.log_schema import validate_log
from prodrive.data.pcd import write_pcd
from prodrive.data.pickle_io import save_pickle


def write_log(navsim_logs_dir: str | Path, log_name: str, frames: list[dict]) -> Path:
    """Validate and atomically write ``<navsim_logs_dir>/<log_name>.pkl`` (numpy-1-compatible pickle)."""
    path = Path(navsim_logs_dir) / f"{log_name}.pkl"
    validate_log(frames, str(path))
    save_pickle(path, frames)
    return path


def write_camera_blob(sensor_blobs_dir: str | Path, data_path: str, image: np.ndarray) -> None:
    """Write a camera JPEG at ``sensor_blobs/<split>/<data_path>``."""
    write_jpeg(Path(sensor_blobs_dir) / data_path, image)


def write_lidar_blob(sensor_blobs_dir: str | Path, lidar_path: str, cloud: np.ndarray) -> None:
    """Write a (6, N) merged point cloud at ``sensor_blobs/<split>/<lidar_path>``."""
    write_pcd(Path(sensor_blobs_dir) / lidar_path, cloud)
