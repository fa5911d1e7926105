import gc

import pytest

from prodrive.errors import DataFormatError
from prodrive.scoring.cache_io import read_cache, write_cache
from prodrive.scoring.gc_pause import cyclic_gc_paused


def test_the_collector_is_paused_inside_and_restored_after_nesting_and_errors():
    assert gc.isenabled()
    with cyclic_gc_paused():
        assert not gc.isenabled()
        with cyclic_gc_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # the inner pause restores the outer's (paused) state
    assert gc.isenabled()
    with pytest.raises(RuntimeError), cyclic_gc_paused():
        raise RuntimeError("boom")
    assert gc.isenabled()
    gc.disable()
    try:
        with cyclic_gc_paused():
            pass
        assert not gc.isenabled()  # a collector that was off stays off
    finally:
        gc.enable()


def test_reading_a_cache_file_leaves_the_collector_as_it_was(tmp_path):
    path = tmp_path / "t.json.gz"
    write_cache(path, {"a": [[1.0, 2.0]] * 100})
    assert read_cache(path)["a"][0] == [1.0, 2.0] and gc.isenabled()
    path.write_bytes(b"not gzip")
    with pytest.raises(DataFormatError, match="unreadable metric cache"):
        read_cache(path)
    assert gc.isenabled()
