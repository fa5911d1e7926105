"""Log pickles: a restricted unpickler (no code execution) and a writer whose files numpy 1.x can read.

Real OpenScene pickles come from the internet; ``pickle.load`` on them would run any code they name. The
:class:`RestrictedUnpickler` admits only the builtin containers and the handful of numpy reconstruction
functions a log contains, and raises :class:`~prodrive.errors.UnsafePickleError` for anything else.

navsim v1.1 pins numpy 1.x, which cannot resolve the ``numpy._core`` globals numpy 2 writes. The writer
therefore reduces every array to ``numpy.ndarray(shape, dtype_str, bytearray)`` and every numpy scalar to a
Python scalar, which both numpy generations read (docs/data.md).
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from prodrive.data.atomic import atomic_write_bytes
from prodrive.errors import DataFormatError, UnsafePickleError

_NUMPY_CORE = "numpy._core" if int(np.__version__.split(".")[0]) >= 2 else "numpy.core"

# (module, name) pairs a log pickle may reference. numpy.core.* and numpy._core.* are the same objects.
_ALLOWED_BUILTINS = {
    "list",
    "dict",
    "tuple",
    "set",
    "frozenset",
    "str",
    "int",
    "float",
    "bool",
    "bytes",
    "bytearray",
    "complex",
    "slice",
}
_ALLOWED_NUMPY = {
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("multiarray", "_reconstruct"),
    ("multiarray", "scalar"),
    ("numeric", "_frombuffer"),
}


class RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that only resolves builtin containers and numpy array/scalar reconstruction."""

    def find_class(self, module: str, name: str) -> Any:
        if module == "builtins" and name in _ALLOWED_BUILTINS:
            return getattr(__import__("builtins"), name)
        if module == "collections" and name == "OrderedDict":
            from collections import OrderedDict

            return OrderedDict
        if module == "_codecs" and name == "encode":  # protocol-2 pickles encode bytes this way
            import codecs

            return codecs.encode
        if module == "numpy" and (module, name) in _ALLOWED_NUMPY:
            return getattr(np, name)
        for prefix in ("numpy.core.", "numpy._core."):
            if module.startswith(prefix):
                sub = module[len(prefix) :]
                if (sub, name) in _ALLOWED_NUMPY:
                    mod = __import__(f"{_NUMPY_CORE}.{sub}", fromlist=[name])
                    return getattr(mod, name)
        if module == "numpy" and name in {"bool_", "float64", "float32", "int64", "int32", "uint8"}:
            return getattr(np, name)
        raise UnsafePickleError(f"pickle references forbidden global {module}.{name}")


def load_pickle(path: str | Path) -> Any:
    """Load a log pickle with :class:`RestrictedUnpickler`.

    Raises:
        FileNotFoundError: the file does not exist.
        UnsafePickleError: the pickle names a non-allowed global (the message names the file).
        DataFormatError: the file is truncated or not a pickle.
    """
    path = Path(path)
    data = path.read_bytes()
    try:
        return RestrictedUnpickler(io.BytesIO(data)).load()
    except UnsafePickleError as e:
        raise UnsafePickleError(f"{path}: {e}") from None
    except Exception as e:  # truncated, corrupted, wrong format
        raise DataFormatError(f"{path}: not a readable log pickle ({type(e).__name__}: {e})") from None


class _Numpy1CompatiblePickler(pickle.Pickler):
    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            if obj.dtype.hasobject:
                return list, (obj.tolist(),)
            arr = np.ascontiguousarray(obj)
            return np.ndarray, (arr.shape, arr.dtype.str, bytearray(arr.tobytes()))
        if isinstance(obj, np.generic):
            return type(obj.item()), (obj.item(),)
        return NotImplemented


def dumps_numpy1_compatible(obj: Any) -> bytes:
    """Pickle ``obj`` (protocol 4) so that numpy 1.x and 2.x both read it."""
    buf = io.BytesIO()
    _Numpy1CompatiblePickler(buf, protocol=4).dump(obj)
    return buf.getvalue()


def save_pickle(path: str | Path, obj: Any) -> None:
    """Atomically write ``obj`` as a numpy-1-compatible pickle."""
    atomic_write_bytes(path, dumps_numpy1_compatible(obj))
