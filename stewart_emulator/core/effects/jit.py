"""Compiled column kernels for the nonlinear blocks' batch simulations.

The diagnosis simulates a nonlinear candidate hundreds of times on a 1 kHz grid; a Python loop
over 80,000 samples costs tens of milliseconds, the compiled loop a fraction of one.  ``njit``
compiles with numba when it is installed (a dependency of the package) and leaves the plain
Python function otherwise, so the kernels give the same numbers either way (tested).

numba is imported on a kernel's first call, not with this module: its import is 0.3 s of the
0.9 s that ``core.model`` took to import, paid by every process that loads a model and runs no
kernel (the campaign's command, the CLI's start).  A process that will run kernels imports
numba up front: the campaign's fork server preloads it, and the real-time emulator calls
:func:`prepare` as it is made, so that no tick imports it.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import warnings


def _disabled_by_env() -> bool:
    """``NUMBA_DISABLE_JIT`` as numba reads it (an integer; anything else is numba's default,
    0).  numba's ``.numba_config.yaml`` is not read here: if it disables the compiler, the
    kernels run as plain Python (the same numbers, slower)."""
    try:
        return bool(int(os.environ.get("NUMBA_DISABLE_JIT", "0") or 0))
    except ValueError:
        return False


#: Whether the kernels really run compiled (numba installed, not ``NUMBA_DISABLE_JIT=1``):
#: where a numpy or scipy path exists it is taken instead of a kernel run as plain Python.
#: Read it as ``jit.COMPILED`` when it matters: it turns False if numba, imported on the first
#: kernel call, cannot run (:func:`_numba_njit`).
COMPILED = importlib.util.find_spec("numba") is not None and not _disabled_by_env()


#: Every kernel made so far (for :func:`prepare`).
_KERNELS: list = []
#: What :func:`prepare` runs once the dispatchers are made (:func:`on_prepare`).
_WARMERS: list = []


class _Kernel:
    """A function compiled by numba on its first call (cached on disk, no Python objects).

    On that call every kernel named in the function's module is replaced there by its numba
    dispatcher, so that compiled kernels calling each other see compiled callees, and calls
    from the same module go to the dispatcher directly; a caller elsewhere that imported the
    name goes through this object (one Python call more, about 0.1 us)."""

    def __init__(self, fn) -> None:
        self.py_func = fn
        self._compiled = None
        functools.update_wrapper(self, fn)
        _KERNELS.append(self)

    def __call__(self, *args):
        fn = self._compiled
        if fn is None:
            fn = _dispatcher(self)
        return fn(*args)


def _numba_njit():
    """numba's ``njit``, or None when numba cannot be imported or its own configuration (a
    ``.numba_config.yaml``) turns the compiler off: then :data:`COMPILED` becomes False, with
    a warning, and the numpy and scipy paths are taken from there on (every caller reads
    ``jit.COMPILED`` when it runs)."""
    global COMPILED
    try:
        from numba import config, njit as numba_njit
    except ImportError as err:  # pragma: no cover - numba is a dependency
        why = f"numba cannot be imported ({err})"
    else:
        if not config.DISABLE_JIT:
            return numba_njit
        why = "numba's configuration turns its compiler off"
    if COMPILED:
        COMPILED = False
        warnings.warn(f"{why}: the kernels run as plain Python", RuntimeWarning, stacklevel=3)
    return None


def _dispatcher(kernel: _Kernel):
    if kernel._compiled is None:
        make = _numba_njit()
        kernel._compiled = kernel.py_func if make is None else make(
            cache=True, nogil=True)(kernel.py_func)
        _resolve(kernel.py_func.__globals__)
    return kernel._compiled


def _resolve(namespace: dict) -> None:
    """Every :class:`_Kernel` in a module's namespace replaced by its dispatcher."""
    for name, obj in list(namespace.items()):
        if isinstance(obj, _Kernel):
            namespace[name] = _dispatcher(obj)


def on_prepare(fn):
    """Register ``fn`` (no arguments) to be run by :func:`prepare`, once per process: a
    module whose kernel a real-time tick may call loads it there (used as a decorator)."""
    _WARMERS.append(fn)
    return fn


def prepare() -> None:
    """Import numba now and make the dispatcher of every kernel imported so far, in every
    module of the package that names it (no call then goes through a :class:`_Kernel`), and
    run the warm-ups registered with :func:`on_prepare`, once per process: for a real-time
    loop, before its first tick.  The complete model's tick kernel is loaded here, and with
    it numba's compiler targets (0.1-0.2 s the first time anything is compiled or loaded from
    numba's cache in a process): a switch to the complete model at run time -- a parameter
    callback between two ticks -- then builds its state in about 2 ms instead of 120-210 ms
    (measured).  Nothing when the compiler is off."""
    import sys

    for kernel in list(_KERNELS):
        _dispatcher(kernel)
    for name, module in list(sys.modules.items()):  # a kernel imported by name elsewhere:
        if name.startswith("stewart_emulator.") and module is not None:  # no wrapper per call
            _resolve(vars(module))
    while _WARMERS and COMPILED:
        _WARMERS.pop(0)()


def njit(fn):
    """``fn`` compiled with numba on its first call (:class:`_Kernel`); ``fn`` itself when
    the compiler is off or numba is not installed."""
    return _Kernel(fn) if COMPILED else fn
