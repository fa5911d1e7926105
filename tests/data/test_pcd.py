import numpy as np
import pytest

from prodrive.data.pcd import decode_pcd, encode_pcd, read_pcd, write_pcd
from prodrive.errors import DataFormatError


def _cloud(n=50):
    return np.random.default_rng(0).normal(size=(6, n)).astype(np.float32)


def test_round_trip_is_exact(tmp_path):
    c = _cloud()
    write_pcd(tmp_path / "a.pcd", c)
    back = read_pcd(tmp_path / "a.pcd")
    assert back.dtype == np.float32 and back.shape == (6, 50)
    np.testing.assert_array_equal(back, c)


def test_header_has_exactly_the_nuplan_keys_and_integer_viewpoint():
    data = encode_pcd(_cloud(3))
    header = data.split(b"DATA binary\n")[0].decode().splitlines()
    keys = [ln.split()[0] for ln in header if not ln.startswith("#")] + ["DATA"]
    assert keys == ["VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA"]
    assert next(ln for ln in header if ln.startswith("FIELDS")) == "FIELDS x y z intensity ring lidar_info"
    assert next(ln for ln in header if ln.startswith("VIEWPOINT")) == "VIEWPOINT 0 0 0 1 0 0 0"


def test_reader_accepts_other_field_types():
    n = 4
    rec = np.zeros(
        n,
        dtype=[
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("intensity", "<u1"),
            ("ring", "<u2"),
            ("lidar_info", "<u1"),
            ("extra", "<f8"),
        ],
    )
    rec["x"] = [1, 2, 3, 4]
    rec["ring"] = [5, 6, 7, 8]
    header = (
        "VERSION 0.7\nFIELDS x y z intensity ring lidar_info extra\nSIZE 4 4 4 1 2 1 8\nTYPE F F F U U U F\n"
        f"COUNT 1 1 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
    pts = decode_pcd(header.encode() + rec.tobytes())
    np.testing.assert_array_equal(pts[0], [1, 2, 3, 4])
    np.testing.assert_array_equal(pts[4], [5, 6, 7, 8])


@pytest.mark.parametrize(
    "bad,msg",
    [
        (lambda h: h.replace(b"DATA binary", b"DATA ascii"), "DATA binary"),
        (lambda h: h.replace(b"VIEWPOINT 0 0 0 1 0 0 0", b"VIEWPOINT 0.0 0 0 1 0 0 0"), "non-integer"),
        (lambda h: h.replace(b"HEIGHT 1\n", b""), "exactly"),
        (lambda h: h[:-20], "truncated"),
    ],
)
def test_malformed_pcd_raises_with_the_reason(bad, msg):
    with pytest.raises(DataFormatError, match=msg):
        decode_pcd(bad(encode_pcd(_cloud(10))), source="x.pcd")
