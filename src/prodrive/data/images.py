"""Camera JPEGs."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

from prodrive.data.atomic import atomic_write_bytes
from prodrive.errors import DataFormatError

JPEG_QUALITY = 90


def encode_jpeg(image: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    """Encode an (H, W, 3) uint8 RGB image as JPEG (deterministic for fixed Pillow/libjpeg)."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"camera images must be uint8 (H, W, 3), got {image.dtype} {image.shape}")
    buf = io.BytesIO()
    Image.fromarray(image, mode="RGB").save(buf, format="JPEG", quality=quality, optimize=False)
    return buf.getvalue()


def write_jpeg(path: str | Path, image: np.ndarray) -> None:
    atomic_write_bytes(path, encode_jpeg(image))


def read_jpeg(path: str | Path) -> np.ndarray:
    """Load a camera image as uint8 (H, W, 3) RGB, as navsim does with ``np.array(Image.open(path))``.

    Raises:
        FileNotFoundError: the file is missing (the message names it).
        DataFormatError: the file is not a decodable JPEG or not 3-channel RGB.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"camera image not found: {path}")
    try:
        with Image.open(path) as im:
            if im.format != "JPEG":
                raise DataFormatError(f"{path}: expected a JPEG, found {im.format}")
            arr = np.array(im)
    except DataFormatError:
        raise
    except Exception as e:
        raise DataFormatError(f"{path}: unreadable image ({type(e).__name__}: {e})") from None
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
        raise DataFormatError(f"{path}: camera image must decode to uint8 (H, W, 3), got {arr.dtype} {arr.shape}")
    return arr
