import numpy as np
import pytest
from PIL import Image

from prodrive.data.images import read_jpeg, write_jpeg
from prodrive.errors import DataFormatError


def test_jpeg_round_trip_keeps_shape_and_is_deterministic(tmp_path):
    yy, xx = np.mgrid[0:30, 0:40]
    img = np.stack([xx * 6, yy * 8, np.full_like(xx, 128)], -1).astype(np.uint8)  # smooth: JPEG keeps it closely
    write_jpeg(tmp_path / "a.jpg", img)
    write_jpeg(tmp_path / "b.jpg", img)
    assert (tmp_path / "a.jpg").read_bytes() == (tmp_path / "b.jpg").read_bytes()
    back = read_jpeg(tmp_path / "a.jpg")
    assert back.shape == (30, 40, 3) and back.dtype == np.uint8
    assert np.abs(back.astype(int) - img).mean() < 4


def test_missing_png_and_grayscale_images_are_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.jpg"):
        read_jpeg(tmp_path / "nope.jpg")
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "png.jpg", format="PNG")
    with pytest.raises(DataFormatError, match="expected a JPEG"):
        read_jpeg(tmp_path / "png.jpg")
    Image.fromarray(np.zeros((4, 4), np.uint8)).save(tmp_path / "gray.jpg", format="JPEG")
    with pytest.raises(DataFormatError, match=r"\(H, W, 3\)"):
        read_jpeg(tmp_path / "gray.jpg")
