"""Compiled column kernels for the nonlinear blocks' batch simulations.

The diagnosis simulates a nonlinear candidate hundreds of times on a 1 kHz grid; a Python loop
over 80,000 samples costs tens of milliseconds, the compiled loop a fraction of one.  ``njit``
is numba's when it is installed (a dependency of the package) and the identity otherwise, so
the kernels are plain Python functions that give the same numbers either way (tested).
"""

from __future__ import annotations

try:  # pragma: no cover - exercised by the import itself
    from numba import config as _numba_config
    from numba import njit as _numba_njit

    def njit(fn):
        """Compile ``fn`` with numba (cached on disk, no Python objects)."""
        return _numba_njit(cache=True, nogil=True)(fn)

    #: Whether the kernels really run compiled (not with ``NUMBA_DISABLE_JIT=1``): where a
    #: numpy or scipy path exists it is taken instead of a kernel run as plain Python.
    COMPILED = not _numba_config.DISABLE_JIT
except ImportError:  # pragma: no cover - numba is a dependency; this is the fallback
    def njit(fn):
        return fn

    COMPILED = False
