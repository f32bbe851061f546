"""The one place that configures numba for the package (and imports it, only when needed).

``FORMFLIGHT_CACHE_DIR`` (or numba's own ``NUMBA_CACHE_DIR``) moves the compiled
cache, e.g. when the package is installed read-only; by default numba keeps it
beside the sources or, where they are not writable, in the user's cache folder.
"""

from __future__ import annotations

import os
import threading
import time

if "FORMFLIGHT_CACHE_DIR" in os.environ and "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = os.environ["FORMFLIGHT_CACHE_DIR"]

#: Options of every compiled function. error_model="numpy": a division by zero gives inf/nan
#: (which the divergence scan reports with time, vehicle and state) instead of raising inside
#: the kernel. fastmath="contract" only: fused multiply-adds (round-off of one ulp per
#: operation); no reassociation, no approximate functions, no NaN/inf assumptions.
OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": {"contract"}}
#: Inlined in numba's IR: the three large per-stage pieces of the kernel (time cache, controller
#: update, derivative), so that their many array arguments cost no call, and the small pieces of
#: the equations that the one-run kernel and the batched lanes share (a term of the plant, of the
#: observer, of a law), so that each caller compiles the expression it would have written out:
#: with fused multiply-adds allowed, which products LLVM fuses depends on what it sees at once.
#: Other helpers are plain compiled calls, which LLVM inlines itself (docs/performance.md, "inlining").
INLINE_OPTIONS = {"inline": "always", **OPTIONS}


class Deferred:
    """A function to be compiled by numba, handed to numba only when first needed.

    Importing numba and setting it up takes a second or more (docs/performance.md); where the engine runs the
    ahead-of-time kernel (:mod:`formflight.sim.loader`) nothing needs it, so the decorators below
    import nothing. Calling a deferred function, reading any attribute of numba's
    dispatcher from it (``py_func``, ``signatures``, ...) or importing
    :mod:`formflight.sim.kernel` compiles: :func:`materialize` then imports numba, makes every
    deferred function a dispatcher, and rebinds the package's module globals to the
    dispatchers, so that numba, typing the kernel, sees (and IR-inlines) dispatchers only.
    A deferred function referenced from elsewhere (e.g. a user's own ``@njit`` code) is
    typed as its dispatcher.
    """

    __slots__ = ("py_func_", "options", "dispatcher", "__dict__")

    def __init__(self, fn, options: dict) -> None:
        self.py_func_ = fn
        self.options = options
        self.dispatcher = None
        self.__dict__.update({"__name__": fn.__name__, "__qualname__": fn.__qualname__, "__module__": fn.__module__,
                              "__doc__": fn.__doc__, "__wrapped__": fn})

    def compiled(self):
        """numba's dispatcher of this function (importing and setting up numba on first use)."""
        if self.dispatcher is None:
            materialize()
        return self.dispatcher

    def __call__(self, *args, **kwargs):
        return self.compiled()(*args, **kwargs)

    def __getattr__(self, name: str):
        return getattr(self.compiled(), name)

    def __repr__(self) -> str:
        return f"<deferred numba function {self.__module__}.{self.__qualname__}>"


_deferred: list[Deferred] = []
_numba = None
_lock = threading.RLock()  # two threads calling deferred functions at once set numba up once


def _decorator(options: dict):
    def decorate(fn):
        if _numba is not None:  # numba is set up already: compile as usual
            return _numba.njit(**options)(fn)
        d = Deferred(fn, options)
        _deferred.append(d)
        return d

    return decorate


jit = _decorator(OPTIONS)
jit_inline = _decorator(INLINE_OPTIONS)


def materialize():
    """Import numba, make every deferred function a dispatcher and rebind the package's globals
    (idempotent). Returns the numba module."""
    with _lock:
        return _materialize()


def _materialize():
    global _numba
    if _numba is not None:
        return _numba
    import sys

    import numba
    from numba.extending import typeof_impl

    @typeof_impl.register(Deferred)
    def _typeof_deferred(val, c):
        return typeof_impl(val.compiled(), c)

    for d in _deferred:
        d.dispatcher = numba.njit(**d.options)(d.py_func_)
    _numba = numba
    package = __name__.split(".")[0]  # "formflight" (or the name benchmarks/ab.py imports a second copy under)
    for name, mod in list(sys.modules.items()):
        if (name == package or name.startswith(package + ".")) and mod is not None:
            for key, value in list(vars(mod).items()):
                if isinstance(value, Deferred):
                    setattr(mod, key, value.dispatcher)
    return numba


class _CompileNotice:
    """Say, once per compilation, that the simulation kernel is being compiled, and how long it took.

    Listens to numba's ``"numba:compile"`` events, which numba broadcasts only when a function
    is not in its cache; the helpers compiled inside the kernel's compilation stay silent.
    ``echo`` takes one line (the CLI passes a writer to stderr).
    """

    DRIVERS = ("run_one", "run_range", "run_one_law", "run_range_law")

    def __init__(self, echo, why: str = "") -> None:
        self.echo = echo
        self.why = why
        self.current = None
        self.t0 = 0.0

    @staticmethod
    def _dispatcher(event):
        return event.data.get("dispatcher") if isinstance(event.data, dict) else None

    def _is_driver(self, dispatcher) -> bool:
        fn = getattr(dispatcher, "py_func", None)
        module = str(getattr(fn, "__module__", ""))
        return ((module.endswith(".sim.kernel") and getattr(fn, "__name__", None) in self.DRIVERS)
                or (module.endswith(".sim.flight") and getattr(fn, "__name__", None) == "fly"))

    def on_start(self, event) -> None:
        d = self._dispatcher(event)
        if self.current is None and self._is_driver(d):
            self.current = d
            self.t0 = time.perf_counter()
            self.echo(f"formflight: compiling the simulation kernel ({self.current.py_func.__name__}) into numba's "
                      "cache: once per install or update, 10-30 s on a 2-core machine"
                      + (f" (no ahead-of-time kernel to use: {self.why}; `formflight warmup` builds it)" if self.why
                         else "") + " ...")

    def on_end(self, event) -> None:
        if self.current is not None and self._dispatcher(event) is self.current:
            self.echo(f"formflight: kernel compiled in {time.perf_counter() - self.t0:.1f} s (cached from now on)")
            self.current = None


def announce_compilation(echo, why: str = ""):
    """Context manager: report kernel compilations through ``echo`` while it is active (sets numba up);
    ``why``: why the ahead-of-time kernel is not used, said with the first line."""
    materialize()
    import numba.core.event as event

    class CompileNotice(_CompileNotice, event.Listener):
        pass

    return event.install_listener("numba:compile", CompileNotice(echo, why))
