"""One BLAS thread for the design numerics (D–K iteration, μc).

The design code works on many small matrices (8×8 … 80×80); OpenBLAS's threads cost more than they
save there, and on a shared 2-core machine they spin on a contended core: measured on K2b2's D–K
design at load 7, 47.0 s wall / 30.3 s CPU with two OpenBLAS threads against 12.1 s / 11.7 s with
one (same μ, 0.7991).  :func:`single_threaded` sets every OpenBLAS loaded in the process (NumPy's and
SciPy's copies) to one thread and restores the previous count on exit; without OpenBLAS it does
nothing.
"""
from __future__ import annotations

import contextlib
import ctypes
import functools

_SET = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
        "openblas_set_num_threads")
_GET = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads64_",
        "openblas_get_num_threads")


@functools.lru_cache(maxsize=1)
def _libraries() -> tuple:
    """(set, get) function pairs of the OpenBLAS libraries mapped into this process."""
    paths = set()
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                p = line.split()[-1] if "/" in line else ""
                if "openblas" in p.lower() and ".so" in p:
                    paths.add(p)
    except OSError:
        return ()
    out = []
    for p in sorted(paths):
        try:
            lib = ctypes.CDLL(p)
        except OSError:
            continue
        s = next((getattr(lib, n) for n in _SET if hasattr(lib, n)), None)
        g = next((getattr(lib, n) for n in _GET if hasattr(lib, n)), None)
        if s is not None and g is not None:
            s.argtypes, g.restype = [ctypes.c_int], ctypes.c_int
            out.append((s, g))
    return tuple(out)


@contextlib.contextmanager
def single_threaded():
    """Context: one OpenBLAS thread inside, the previous counts restored after."""
    import numpy  # noqa: F401  (loads NumPy's OpenBLAS before the libraries are looked up)
    import scipy.linalg  # noqa: F401
    libs = _libraries()
    before = [g() for _, g in libs]
    for s, _ in libs:
        s(1)
    try:
        yield
    finally:
        for (s, _), n in zip(libs, before):
            s(max(int(n), 1))


def one_thread(fn):
    """Decorator: run ``fn`` inside :func:`single_threaded`."""
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        with single_threaded():
            return fn(*a, **kw)
    return wrapper
