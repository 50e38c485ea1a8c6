"""Compilation helper: physics is written once, as scalar functions, and compiled when needed.

:func:`elementwise` turns a scalar function into a NumPy ufunc with numba (cached on disk). From
Python it accepts scalars and broadcast arrays; the compiled solver kernels call the same ufunc
with scalars, which numba inlines. :func:`inline` makes a scalar function a numba function the
kernels inline (``njit(cache=True, inline="always")``).

Neither imports numba: until a compiled function is needed, each decorated function is a
*lazy* one (a callable keeping the scalar function as ``__wrapped__``), so that a
process that never runs a compiled kernel (``robustwf evaluate`` of one operating point, which
takes the NumPy sweep of :mod:`robustwf.wake.vectorised`) does not pay numba's import and set-up.
:func:`activate` -- called by :mod:`robustwf.wake.kernel`, or by the first call of a lazy
function -- imports numba, builds every registered function's dispatcher or ufunc and puts it in
its module in place of the lazy function, before anything is compiled: numba resolves the
globals a compiled function calls (``_d.deficit_bastankhah2016``) from the modules when it
compiles, and must find its own dispatchers there. Functions decorated after activation are
compiled functions straight away.

Each scalar function may carry a NumPy twin, ``vectorised`` (:func:`twin`): the same formula on
broadcast arrays, which :mod:`robustwf.wake.vectorised` runs.
"""

from __future__ import annotations

import functools
import sys
import threading
from typing import Callable

__all__ = ["elementwise", "inline", "activate", "active", "compiled", "python_function", "twin",
           "vectorised_of"]

_REGISTRY: list[Callable] = []
_ACTIVE = False
_LOCK = threading.RLock()


def _vectorize(fn: Callable) -> Callable:
    import numba

    return numba.vectorize(cache=True)(fn)


def _inline(fn: Callable) -> Callable:
    import numba

    return numba.njit(cache=True, inline="always")(fn)


class _Lazy:
    """A scalar function standing in for its compiled version until numba is activated.

    Calling it activates numba and calls the compiled version; pickled, it is the module
    attribute of its name (the compiled version once numba is active there).
    """

    def __init__(self, fn: Callable, make: Callable[[Callable], Callable]):
        functools.update_wrapper(self, fn)
        self._rwf_make = make
        self._rwf_compiled = None

    def __call__(self, *args):
        return compiled(self)(*args)

    def __reduce__(self):
        return _restore, (self.__module__, self.__name__)

    def __repr__(self) -> str:
        return f"<lazy numba function {self.__module__}.{self.__qualname__}>"


def _restore(module: str, name: str) -> Callable:
    """The function ``module.name`` (unpickling a lazy function)."""
    import importlib

    return getattr(importlib.import_module(module), name)


def _lazy(fn: Callable, make: Callable[[Callable], Callable]) -> Callable:
    """``make(fn)`` if numba is active, else a lazy function registered for :func:`activate`."""
    if _ACTIVE:
        return make(fn)
    lazy = _Lazy(fn, make)
    _REGISTRY.append(lazy)
    return lazy


def elementwise(fn: Callable) -> Callable:
    """A broadcasting ufunc of the scalar function ``fn``, callable from numba kernels too."""
    return _lazy(fn, _vectorize)


def inline(fn: Callable) -> Callable:
    """``fn`` as a numba function the kernels inline (built when numba is activated)."""
    return _lazy(fn, _inline)


def active() -> bool:
    """Whether numba has been imported and the compiled functions built."""
    return _ACTIVE


def activate() -> None:
    """Import numba and put every registered function's compiled version in its module."""
    global _ACTIVE
    if _ACTIVE:
        return
    with _LOCK:  # one thread builds; another one waiting finds them built
        if _ACTIVE:
            return
        for lazy in _REGISTRY:
            lazy._rwf_compiled = lazy._rwf_make(lazy.__wrapped__)
        for lazy in _REGISTRY:
            module = sys.modules.get(lazy.__module__)
            if module is not None and getattr(module, lazy.__name__, None) is lazy:
                setattr(module, lazy.__name__, lazy._rwf_compiled)
        _ACTIVE = True


def compiled(fn: Callable) -> Callable:
    """The compiled function of a lazy one (activating numba); any other function as it is."""
    if not isinstance(fn, _Lazy):
        return fn
    activate()
    return fn._rwf_compiled


def python_function(fn: Callable) -> Callable:
    """The scalar Python function behind a lazy function, a numba dispatcher or a ufunc."""
    if isinstance(fn, _Lazy):
        return fn.__wrapped__
    dispatcher = getattr(fn, "_dispatcher", None)  # numba's DUFunc
    if dispatcher is not None:
        return dispatcher.py_func
    return getattr(fn, "py_func", fn)


def twin(scalar: Callable) -> Callable[[Callable], Callable]:
    """Decorator: register the decorated NumPy function as the twin of ``scalar``."""

    def register(fn: Callable) -> Callable:
        python_function(scalar).vectorised = fn
        return fn

    return register


def vectorised_of(fn: Callable) -> Callable | None:
    """The NumPy twin of a scalar function (lazy, compiled or plain), or ``None``."""
    return getattr(python_function(fn), "vectorised", None)
