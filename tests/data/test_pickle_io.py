import io
import os
import pickle

import numpy as np
import pytest

from prodrive.data.pickle_io import RestrictedUnpickler, dumps_numpy1_compatible, load_pickle, save_pickle
from prodrive.errors import DataFormatError, UnsafePickleError


def _sample():
    return [
        {
            "token": "0123456789abcdef",
            "ts": 1,
            "boxes": np.arange(14.0).reshape(2, 7),
            "names": np.array(["vehicle", "barrier"]),
            "cmd": np.array([0, 1, 0, 0]),
            "scalar": np.float64(2.5),
            "lights": [(12, True)],
            "none": None,
        }
    ]


def test_round_trip_is_exact(tmp_path):
    save_pickle(tmp_path / "a.pkl", _sample())
    back = load_pickle(tmp_path / "a.pkl")
    ref = _sample()
    np.testing.assert_array_equal(back[0]["boxes"], ref[0]["boxes"])
    assert back[0]["boxes"].dtype == np.float64 and back[0]["names"].tolist() == ["vehicle", "barrier"]
    assert back[0]["scalar"] == 2.5 and type(back[0]["scalar"]) is float
    assert back[0]["lights"] == [(12, True)] and back[0]["none"] is None


def test_written_pickles_name_no_numpy2_globals():
    data = dumps_numpy1_compatible(_sample())
    assert b"numpy._core" not in data and b"numpy.core" not in data
    # the only numpy global is numpy.ndarray, which numpy 1.x resolves
    globals_used = {
        arg for op, arg, _ in __import__("pickletools").genops(data) if op.name in ("GLOBAL", "STACK_GLOBAL") and arg
    }
    assert all("_core" not in str(g) for g in globals_used)


def test_reads_numpy1_style_pickles():
    # a pickle as numpy 1.x writes it (numpy.core.multiarray._reconstruct)
    raw = pickle.dumps(np.arange(3.0), protocol=2).replace(b"numpy._core", b"numpy.core")
    arr = RestrictedUnpickler(io.BytesIO(raw)).load()
    np.testing.assert_array_equal(arr, [0.0, 1.0, 2.0])


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def test_malicious_pickle_is_refused_and_names_the_file(tmp_path):
    p = tmp_path / "evil.pkl"
    p.write_bytes(pickle.dumps([_Evil()]))
    with pytest.raises(UnsafePickleError, match="evil.pkl.*forbidden global"):
        load_pickle(p)


def test_truncated_pickle_names_the_file(tmp_path):
    p = tmp_path / "cut.pkl"
    save_pickle(p, _sample())
    p.write_bytes(p.read_bytes()[:40])
    with pytest.raises(DataFormatError, match="cut.pkl"):
        load_pickle(p)
