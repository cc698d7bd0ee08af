"""numpy's own ``cblas_dgemv`` for the native per-step code (private).

The simulated person's trajectory sample (``MinJerkPath.sample``) and the native loop's
``v = J q_dot`` were numpy dots (``ndarray.dot``, a BLAS ``dgemv``) when the README's
results were measured. The native code calls the very same function, found here in the
BLAS library numpy loaded, so the values are the same to the last bit (a plain sum
differs in the last bit: the BLAS kernels use fused multiply-adds and their own order).

:func:`install` looks for numpy's BLAS (the OpenBLAS of numpy's PyPI wheels,
``numpy.libs/lib*openblas*``: ``scipy_cblas_dgemv64_`` for numpy >= 2, ``cblas_dgemv64_``
for numpy 1.x; then a ``cblas_dgemv`` in the process), checks on a
few products that it gives numpy's own ``M.dot(x)`` bit for bit, and hands its address
to ``progauto._core``. Where none is found or the check fails, the native code sums
plainly (equal up to rounding; runs then differ from the README's in the last bits).
"""

from __future__ import annotations

import ctypes
import glob
import os
from typing import Any, Optional, Tuple

import numpy as np

from . import _core

#: Where the gemv came from: "numpy's BLAS (<file>: <symbol>)", or why there is none.
SOURCE = "not installed"

_I64 = ctypes.c_int64
_I32 = ctypes.c_int32
_P = ctypes.POINTER(ctypes.c_double)


def _candidates() -> list[Tuple[Optional[str], str, bool]]:
    here = os.path.dirname(np.__file__)
    out: list[Tuple[Optional[str], str, bool]] = []
    for lib in sorted(glob.glob(os.path.join(here, os.pardir, "numpy.libs", "lib*openblas*"))):
        # numpy >= 2 wheels: scipy-openblas (ILP64, prefixed); numpy 1.x wheels: openblas64_
        # (ILP64, suffixed); LP64 builds: the plain name.
        out += [
            (lib, "scipy_cblas_dgemv64_", True),
            (lib, "cblas_dgemv64_", True),
            (lib, "scipy_cblas_dgemv", False),
            (lib, "cblas_dgemv", False),
        ]
    out += [(None, "cblas_dgemv", False)]
    return out


def _agrees(fn: Any, ilp64: bool) -> bool:
    """The function gives numpy's M.dot(x) bit for bit on the shapes the native code uses."""
    I = _I64 if ilp64 else _I32
    fn.argtypes = [ctypes.c_int, ctypes.c_int, I, I, ctypes.c_double, _P, I, _P, I, ctypes.c_double, _P, I]
    fn.restype = None
    rng = np.random.default_rng(12345)
    for rows, cols in ((12, 6), (6, 7), (6, 6)):
        for _ in range(50):
            m = rng.standard_normal((rows, cols)) * 10.0 ** rng.uniform(-3, 3, (rows, 1))
            x = rng.standard_normal(cols)
            y = np.empty(rows)
            fn(101, 111, rows, cols, 1.0, m.ctypes.data_as(_P), cols, x.ctypes.data_as(_P), 1, 0.0, y.ctypes.data_as(_P), 1)
            if not np.array_equal(m.dot(x).view(np.int64), y.view(np.int64)):
                return False
    return True


def install() -> str:
    """Finds, checks and installs numpy's cblas_dgemv (once per process); returns SOURCE."""
    global SOURCE
    if _core._blas_dgemv_set():
        return SOURCE
    why = "no cblas_dgemv found in numpy's BLAS"
    for lib, sym, ilp64 in _candidates():
        try:
            handle = ctypes.CDLL(lib, mode=os.RTLD_NOLOAD | os.RTLD_LOCAL) if lib else ctypes.CDLL(None)
            fn = getattr(handle, sym)
        except (OSError, AttributeError):
            continue
        if not _agrees(fn, ilp64):
            why = f"{os.path.basename(lib or 'the process')}: {sym} differs from numpy's dot"
            continue
        address = ctypes.cast(fn, ctypes.c_void_p).value
        if not address:
            continue
        _core._set_blas_dgemv(address, ilp64)
        SOURCE = f"numpy's BLAS ({os.path.basename(lib or 'the process')}: {sym})"
        return SOURCE
    SOURCE = f"plain sums ({why})"
    return SOURCE
