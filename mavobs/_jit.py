"""Lazy numba kernels: ONE Python source per kernel, run compiled (numba, the default) or
interpreted (the same function by CPython, numba never imported).

``@njit(**numba_options)`` replaces ``@numba.njit(**numba_options)``. It returns a
:class:`LazyKernel` that keeps the Python function and imports numba, and compiles the kernel
or loads it from numba's cache (``cache=True``), only when it is first needed compiled:

- called from Python while the mode is ``compiled`` (the default, process-wide): the numba
  dispatcher is made and called; the name the kernel has in the module that defined it is
  rebound to that dispatcher, so later calls through the module skip this wrapper;
- referenced as a global by a function numba compiles (a kernel of another module, or a
  plain ``numba.njit`` function elsewhere, e.g. ``sim_vehicle``): numba types it through
  ``_numba_type_``, which makes the dispatcher, so a lazy callee compiles like a real one.

:func:`interpreted` (a context manager) or :func:`set_mode` switch the mode; :func:`resolve`
gives the callable of a kernel for the current mode: its dispatcher when compiled; when
interpreted, the Python function with every lazy (or already compiled) kernel among its
globals bound to its interpreted twin, so a whole call tree runs in CPython without numba.

``lists=("x", "out")`` declares a kernel whose source also runs on nested Python lists
(scalar code: ``len(a)``, ``a[i]``, ``a[i][j]`` rows, no ``.shape``, no slicing of writes):
interpreted, its array arguments are passed as lists (``ndarray.tolist()``; CPython indexes and
adds Python floats 3-5x faster than numpy scalars, the same IEEE doubles) and the arguments
named there are copied back into their arrays after the call. Compiled, it changes nothing.

Why: ``mavobs replay`` on a short log spends longer importing numba and loading the kernels
(0.7 s idle) than running them interpreted; it chooses per run (docs/replay_speed.md).
"""

from __future__ import annotations

import contextlib
import sys
import types

COMPILED = "compiled"
INTERPRETED = "interpreted"
MODES = (COMPILED, INTERPRETED)

_mode = COMPILED
#: id(numba dispatcher) -> its LazyKernel (a dispatcher rebound into a module's globals maps
#: back to its Python source for the interpreted mode)
_BY_DISPATCHER: dict[int, "LazyKernel"] = {}


def mode() -> str:
    """The current mode, ``compiled`` or ``interpreted`` (process-wide)."""
    return _mode


def set_mode(m: str) -> str:
    """Set the mode; returns the previous one."""
    global _mode
    if m not in MODES:
        raise ValueError(f"jit mode must be one of {MODES}, got {m!r}")
    prev, _mode = _mode, m
    return prev


@contextlib.contextmanager
def interpreted(on: bool = True):
    """``with interpreted():`` kernels resolved or called inside run interpreted."""
    prev = set_mode(INTERPRETED if on else _mode)
    try:
        yield
    finally:
        set_mode(prev)


def numba_loaded() -> bool:
    return "numba" in sys.modules


def _global_names(code) -> set[str]:
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= _global_names(c)
    return names


def _as_lazy(v):
    if isinstance(v, LazyKernel):
        return v
    return _BY_DISPATCHER.get(id(v))


class LazyKernel:
    """A kernel made by :func:`njit`; see the module docstring."""

    def __init__(self, fn, options: dict, lists, home: dict | None):
        self.py_func = fn
        self.options = options
        self.lists = tuple(lists) if lists else None
        self._home = home              # globals of the module that applied the decorator
        self._disp = None
        self._interp = None
        self._entry = None
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__doc__ = fn.__doc__
        self.__module__ = fn.__module__
        self.__wrapped__ = fn

    def __repr__(self) -> str:
        state = "compiled" if self._disp is not None else "lazy"
        return f"<LazyKernel {self.__module__}.{self.__qualname__} ({state})>"

    # --- compiled ---------------------------------------------------------------------
    def compiled(self):
        """The numba dispatcher (numba imported, the kernel compiled or loaded on its first
        call as numba does); its name in the defining module is rebound to it."""
        d = self._disp
        if d is None:
            import numba

            d = numba.njit(**self.options)(self.py_func)
            self._disp = d
            _BY_DISPATCHER[id(d)] = self
            for g in (self._home, self.py_func.__globals__):
                if g is None:
                    continue
                for k, v in list(g.items()):
                    if v is self:
                        g[k] = d
        return d

    @property
    def _numba_type_(self):
        # numba's typeof() asks for this when a compiled function refers to this object
        from numba.core import types as nbtypes

        return nbtypes.Dispatcher(self.compiled())

    # --- interpreted ------------------------------------------------------------------
    def interpreted(self):
        """The Python function with its lazy/compiled kernel globals bound to their
        interpreted twins (arrays passed as they are)."""
        f = self._interp
        if f is None:
            fn = self.py_func
            g = dict(fn.__globals__)       # a snapshot, as numba freezes globals at compile
            f = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
            f.__doc__, f.__qualname__ = fn.__doc__, fn.__qualname__
            self._interp = f               # before the callees: recursion ends here
            for name in _global_names(fn.__code__):
                lk = _as_lazy(g.get(name))
                if lk is not None:
                    g[name] = f if lk is self else lk.interpreted()
        return f

    def entry(self):
        """The interpreted callable for a call from Python: with ``lists``, array
        arguments passed as nested lists and the declared outputs copied back."""
        e = self._entry
        if e is None:
            f = self.interpreted()
            if not self.lists:
                e = f
            else:
                e = _list_entry(f, self.py_func, self.lists)
            self._entry = e
        return e

    def __call__(self, *args):
        if _mode == COMPILED:
            return self.compiled()(*args)
        return self.entry()(*args)


def _list_entry(f, fn, outputs):
    import numpy as np

    argnames = fn.__code__.co_varnames[:fn.__code__.co_argcount]
    unknown = set(outputs) - set(argnames)
    if unknown:
        raise TypeError(f"{fn.__qualname__}: lists= names {sorted(unknown)} are not arguments")
    out_pos = tuple(i for i, a in enumerate(argnames) if a in outputs)
    ndarray = np.ndarray

    def entry(*args):
        conv = list(args)
        seen = {}
        for i, a in enumerate(args):
            if type(a) is ndarray:
                c = seen.get(id(a))
                if c is None:
                    c = seen[id(a)] = a.tolist()
                conv[i] = c
        r = f(*conv)
        for i in out_pos:
            a = args[i]
            if type(a) is ndarray:
                a[...] = conv[i]
        for i, c in enumerate(conv):
            if r is c and c is not args[i]:
                return args[i]
        return r

    entry.__wrapped__ = fn
    return entry


def njit(_fn=None, *, lists=None, **options):
    """``@njit`` / ``@njit(cache=True, ...)`` / ``njit(**opts)(fn)``: a :class:`LazyKernel`
    (numba options as ``numba.njit`` takes them; ``lists``: see the module docstring)."""
    home = sys._getframe(1).f_globals

    def wrap(fn):
        return LazyKernel(fn, options, lists, home)

    return wrap if _fn is None else wrap(_fn)


def resolve(kernel):
    """The callable of ``kernel`` (a LazyKernel or its numba dispatcher) for the current mode:
    the dispatcher when compiled, the interpreted entry when interpreted. Anything else is
    returned as it is."""
    lk = _as_lazy(kernel)
    if lk is None:
        return kernel
    return lk.compiled() if _mode == COMPILED else lk.entry()


def lazy(kernel) -> "LazyKernel | None":
    """The LazyKernel behind ``kernel`` (itself or its dispatcher), or None."""
    return _as_lazy(kernel)


def compiled(kernel):
    """The numba dispatcher of ``kernel`` (a LazyKernel or already its dispatcher), whatever
    the mode: for Python callers that always want the compiled kernel."""
    lk = _as_lazy(kernel)
    return kernel if lk is None else lk.compiled()
