"""Laws of your own: register a channel law under a name and fly it wherever a built-in law flies.

A registered law acts on one channel of the compact form (5) exactly as the built-in laws of
:mod:`formflight.control.laws` do: it returns the law term w, and the kernel applies

.. math::
    u = b^{-1} [-f(x) + \\ddot x_{1d} - \\hat d + w]

(``d_hat`` from the observer (21) when compensation is on), on the position rows (the virtual
control ``[ux, uy, uz]`` that (4) turns into thrust and attitude references) and on the attitude
rows (``u2, u3, u4``). Two plain Python functions, of the same arguments, define it:

``term(e1, e2, z1, z2, g) -> (w, s)``
    the law term w and the sliding variable s (recorded, and used by the chattering figures);
``rates(e1, e2, z1, z2, g) -> (z1', z2')``
    the rates of the law's own states (at most :data:`MAX_STATES` a channel; the unused ones
    are 0 and their rates are ignored).

``e1 = x1 - x1d`` and ``e2 = x2 - x1d'`` are the channel's tracking errors (the attitude rows
against the command filter's output, as for the built-in laws), ``z1, z2`` the channel's states
and ``g`` the channel's gains, a float array in the order the law declares them
(:data:`MAX_GAINS` at most). formflight compiles both with numba (``nopython``, the package's
options) into C-callable functions that the compiled kernel calls through a pointer: one compiled
kernel serves every registered law, cached on disk after its first compilation.

Example, the classic super-twisting law written as a registered law::

    import math
    import formflight as ff

    def term(e1, e2, z1, z2, g):
        c, k1 = g[0], g[1]
        s = c * e1 + e2
        return -c * e2 - k1 * math.sqrt(abs(s)) * math.copysign(1.0, s) + z1, s

    def rates(e1, e2, z1, z2, g):
        s = g[0] * e1 + e2
        return -g[2] * (0.0 if s == 0.0 else math.copysign(1.0, s)), 0.0

    ff.register_law("my-stsm", term, rates, gains=("c", "k1", "k2"), states=1, reaching=("k1", "k2"),
                    defaults={"c": [5, 5, 5, 15, 15, 15], "k1": [8, 8, 5, 30, 30, 30],
                              "k2": [1, 1, 1, 10, 10, 10]})
"""

from __future__ import annotations

import math
import re
import threading
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..core.errors import ConfigError, closest
from .codes import K_REGISTERED, MAX_GAINS, MAX_STATES

#: The built-in law names, which no registered law may take.
BUILT_IN = ("nststsm", "stsm", "fntsm", "tsm", "geometric")
_NAME = re.compile(r"^[a-z][a-z0-9_-]{0,39}$")


@dataclass(frozen=True, eq=False)
class RegisteredLaw:
    """A law registered with :func:`register_law` (see the module docstring for ``term`` and ``rates``).

    It stands where a :class:`formflight.control.gains.ControllerKind` stands: ``value`` is its
    name in scenario files, ``code`` the kernel's code (:data:`K_REGISTERED`).
    """

    name: str
    term: Callable
    rates: Callable | None
    gains: tuple[str, ...]
    states: int
    reaching: tuple[str, ...]
    defaults: dict[str, tuple[float, ...]]
    from_nststsm: Callable[[Any], Mapping[str, Sequence[float]]] | None = None
    reference: str = ""
    _compiled: list = field(default_factory=list, repr=False)

    @property
    def value(self) -> str:
        return self.name

    @property
    def code(self) -> int:
        return K_REGISTERED

    def __str__(self) -> str:
        return self.name

    def compiled(self) -> tuple:
        """``(term, rates)`` compiled into numba C callbacks (compiled once, on first use)."""
        with _lock:
            if not self._compiled:
                self._compiled.append(_compile_pair(self))
            return self._compiled[0]


@dataclass(frozen=True)
class LawGains:
    """The gains of a registered law: one 6-vector ``[x, y, z, phi, theta, psi]`` per declared gain.

    Unset gains take the law's defaults; every gain without a default must be given.
    """

    law: str
    values: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        law = registered(self.law, "controller.kind")
        prefix = f"{law.name}"
        for k in self.values:
            if k not in law.gains:
                raise ConfigError(f"{prefix}.{k}", self.values[k], f"a gain of {law.name}: {list(law.gains)}",
                                  closest(str(k), law.gains))
        out = {}
        for k in law.gains:
            v = self.values.get(k, law.defaults.get(k))
            if v is None:
                raise ConfigError(f"{prefix}.{k}", "missing", f"a value for each of {list(law.gains)} "
                                  "(no default was registered)")
            out[k] = _vector6(f"{prefix}.{k}", v)
        object.__setattr__(self, "values", out)

    def channel(self, j: int) -> list[float]:
        """Channel j's gains in the law's order (the ``g`` the kernel hands the law)."""
        return [self.values[k][j] for k in registered(self.law).gains]

    def scaled(self, factor: float) -> LawGains:
        """The gains with every declared reaching gain multiplied by ``factor``."""
        law = registered(self.law)
        return LawGains(self.law, {k: tuple(factor * x for x in v) if k in law.reaching else v
                                   for k, v in self.values.items()})


def _vector6(name: str, v: object) -> tuple[float, ...]:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = (v,) * 6
    if (isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or len(v) != 6
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v)):
        raise ConfigError(name, v, "a finite number or a list of 6 finite numbers [x, y, z, phi, theta, psi]")
    return tuple(float(x) for x in v)


_registry: dict[str, RegisteredLaw] = {}
#: Laws shipped with the package, registered the first time they are named (their modules' ``register``).
SHIPPED: dict[str, str] = {"pd": "formflight.control.pd"}
_lock = threading.RLock()


def register_law(name: str, term: Callable, rates: Callable | None = None, *, gains: Sequence[str],
                 states: int = 0, reaching: Sequence[str] = (),
                 defaults: Mapping[str, float | Sequence[float]] | None = None,
                 from_nststsm: Callable[[Any], Mapping[str, Sequence[float]]] | None = None,
                 reference: str = "", replace: bool = False) -> RegisteredLaw:
    """Register a channel law under ``name`` (compiling it at once, so that errors show here).

    Parameters
    ----------
    name : str
        Its name in scenario files (``controller.kind``, ``compare``) and the API: lower case,
        letters, digits, ``-`` and ``_``; not a built-in law's name.
    term, rates : callable
        ``term(e1, e2, z1, z2, g) -> (w, s)`` and ``rates(e1, e2, z1, z2, g) -> (z1', z2')``
        (module docstring); ``rates`` may be omitted when ``states`` is 0.
    gains : sequence of str
        The names of its gains, in the order ``g`` holds them (at most :data:`MAX_GAINS`).
    states : int
        How many states (0, 1 or 2) it keeps per channel; they start at 0.
    reaching : sequence of str
        The gains the effort-matching rules of a comparison scale (``equal-peak``, ``equal-rms``):
        its reaching-law gains, as k1 and k2 for the super-twisting laws.
    defaults : mapping, optional
        Default values (a number for all six channels, or six numbers).
    from_nststsm : callable, optional
        The "equal gains" rule of a comparison: NSTSTSM gains
        (:class:`formflight.control.gains.NSTSTSMGains`) to this law's gains (a mapping of
        name to value); without it the comparison flies the defaults.
    reference : str
        Where the law is published (shown in reports).
    replace : bool
        Replace a law registered under the same name.

    Returns
    -------
    RegisteredLaw

    Raises
    ------
    ConfigError
        For a bad name, gain list, state count or default, or a function numba cannot compile
        or that does not return two finite floats at the defaults.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError("law name", name, "lower-case letters, digits, '-' or '_', starting with a letter "
                          "(at most 40)")
    if name in BUILT_IN:
        raise ConfigError("law name", name, f"a name other than the built-in laws {list(BUILT_IN)}")
    if not callable(term):
        raise ConfigError(f"law {name}: term", term, "a function term(e1, e2, z1, z2, g) -> (w, s)")
    if isinstance(states, bool) or not isinstance(states, int) or not 0 <= states <= MAX_STATES:
        raise ConfigError(f"law {name}: states", states, f"0, 1 or {MAX_STATES}")
    if rates is None and states > 0:
        raise ConfigError(f"law {name}: rates", None, f"a function rates(e1, e2, z1, z2, g) -> (z1', z2') "
                          f"for a law with {states} state(s)")
    if rates is not None and not callable(rates):
        raise ConfigError(f"law {name}: rates", rates, "a function rates(e1, e2, z1, z2, g) -> (z1', z2')")
    if isinstance(gains, str) or not isinstance(gains, Sequence) or not all(isinstance(k, str) for k in gains):
        raise ConfigError(f"law {name}: gains", gains, "a list of gain names")
    gains = tuple(gains)
    if not 1 <= len(gains) <= MAX_GAINS or len(set(gains)) != len(gains):
        raise ConfigError(f"law {name}: gains", list(gains), f"1 to {MAX_GAINS} distinct names")
    for k in gains:
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", k) or k == "preset":
            raise ConfigError(f"law {name}: gains", k, "names of letters, digits and '_' (not 'preset')")
    reaching = tuple(reaching)
    for k in reaching:
        if k not in gains:
            raise ConfigError(f"law {name}: reaching", k, f"one of its gains {list(gains)}", closest(str(k), gains))
    defaults = dict(defaults or {})
    for k, v in defaults.items():
        if k not in gains:
            raise ConfigError(f"law {name}: defaults.{k}", v, f"a gain of the law: {list(gains)}", closest(str(k), gains))
        defaults[k] = _vector6(f"law {name}: defaults.{k}", v)
    if from_nststsm is not None and not callable(from_nststsm):
        raise ConfigError(f"law {name}: from_nststsm", from_nststsm, "a function of NSTSTSM gains")
    law = RegisteredLaw(name, term, rates, gains, states, reaching, defaults, from_nststsm, str(reference))
    law.compiled()
    _try_once(law)
    with _lock:
        if name in _registry and not replace and _registry[name].term is not term:
            raise ConfigError("law name", name, "a name not registered yet (pass replace=True to replace it)")
        _registry[name] = law
    return law


def unregister_law(name: str) -> None:
    """Remove a registered law (no error if there is none by that name)."""
    with _lock:
        _registry.pop(name, None)


def registered(name: str, field_name: str = "law") -> RegisteredLaw:
    """The law registered under ``name``."""
    law = _registry.get(name) if isinstance(name, str) else None
    if law is None and name in SHIPPED:
        import importlib

        law = importlib.import_module(SHIPPED[name]).register()
    if law is None:
        names = registered_names()
        raise ConfigError(field_name, name, f"a registered law ({list(names)})",
                          closest(str(name), names))
    return law


def registered_names() -> tuple[str, ...]:
    """The names of the registered laws and the shipped ones (:data:`SHIPPED`), sorted."""
    return tuple(sorted(set(_registry) | set(SHIPPED)))


# --------------------------------------------------------------------------- compiling


def _signature():
    from ..core.jit import materialize

    types = materialize().types
    return types.UniTuple(types.float64, 2)(types.float64, types.float64, types.float64, types.float64,
                                            types.float64[:])


def _no_rates(e1, e2, z1, z2, g):
    """The rates of a law without states."""
    return 0.0, 0.0


def quiet_first_class_functions() -> None:
    """Silence numba's notice that first-class function types are experimental (the kernel takes the
    registered laws' functions as such; this message only, for the whole process)."""
    warnings.filterwarnings("ignore", message="First-class function type feature is experimental")


def _compile(law_name: str, role: str, fn: Callable):
    """``fn`` as a numba C callback of the law signature; a ConfigError naming the law if it cannot be."""
    numba = __import__("numba")
    from ..core.jit import OPTIONS

    quiet_first_class_functions()

    opts = {k: v for k, v in OPTIONS.items() if k in ("error_model", "fastmath")}
    sig = _signature()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", numba.NumbaWarning)
            try:
                return numba.cfunc(sig, cache=True, **opts)(fn)
            except RuntimeError as err:  # no file to cache beside (a function typed in at a prompt)
                if "cannot cache" not in str(err):
                    raise
            except ImportError:  # cached from the same file imported under another module name
                pass
            return numba.cfunc(sig, **opts)(fn)
    except numba.core.errors.NumbaError as err:
        raise ConfigError(f"law {law_name}: {role}", getattr(fn, "__name__", fn),
                          f"a function numba can compile in nopython mode as {role}(e1, e2, z1, z2, g) -> two "
                          f"floats, calling only math, numpy and numba-compiled functions "
                          f"(numba: {numba_reason(err)})") from None


def numba_reason(err: Exception) -> str:
    """The line of a numba compilation error that says what is wrong (not where it was found)."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(err))
    skip = ("Failed in ", "During:", "File ", "- Resolution", "- Of which", "Resolution failure", "^", ">")
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.strip().startswith(skip)]
    return (lines[0] if lines else type(err).__name__)[:300]


_unused_pair: list = []


def unused_law() -> tuple:
    """A ``(term, rates)`` pair of C callbacks of the law signature that no vehicle calls (both return
    ``(0.0, 0.0)``): what a compiled loop that always takes a pair is handed where every vehicle flies
    a built-in law, so that one compilation serves built-in and registered laws alike (the full rigid
    body's loop, :func:`formflight.sim.flight.fly`)."""
    with _lock:
        if not _unused_pair:
            unused = _compile("unused", "term and rates", _no_rates)
            _unused_pair.append((unused, unused))
        return _unused_pair[0]


def _compile_pair(law: RegisteredLaw) -> tuple:
    """The law's ``(term, rates)`` as C callbacks."""
    term = _compile(law.name, "term", law.term)
    rates = _compile(law.name, "rates", law.rates if law.rates is not None else _no_rates)
    return (term, rates)


def _try_once(law: RegisteredLaw) -> None:
    """Call the compiled law once at its defaults (0 for a gain without one): it must return finite floats."""
    import numpy as np

    g = np.array([law.defaults[k][0] if k in law.defaults else 0.0 for k in law.gains] + [0.0] * (MAX_GAINS - len(law.gains)))
    term, rates = law.compiled()
    for role, f in (("term", term), ("rates", rates)):
        out = _call(f, 0.3, -0.2, 0.0, 0.0, g)
        if not all(math.isfinite(x) for x in out) and all(k in law.defaults for k in law.gains):
            raise ConfigError(f"law {law.name}: {role}", getattr(law, role).__name__,
                              f"finite outputs at e1 = 0.3, e2 = -0.2 and the default gains (got {out})")


_caller = []


def _call(f, e1, e2, z1, z2, g):
    """Call a compiled law from Python (through a small compiled trampoline)."""
    if not _caller:
        from ..core.jit import materialize

        numba = materialize()

        @numba.njit
        def call(f, e1, e2, z1, z2, g):
            return f(e1, e2, z1, z2, g)

        _caller.append(call)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", __import__("numba").NumbaWarning)
        return _caller[0](f, e1, e2, z1, z2, g)


def call_law(law: RegisteredLaw | str, e1: float, e2: float, z1: float, z2: float, g) -> tuple[tuple, tuple]:
    """``(term(...), rates(...))`` of a registered law's compiled functions, from Python (for tests and checks)."""
    import numpy as np

    law = registered(law) if isinstance(law, str) else law
    gg = np.zeros(MAX_GAINS)
    gg[:len(g)] = g
    term, rates = law.compiled()
    return _call(term, e1, e2, z1, z2, gg), _call(rates, e1, e2, z1, z2, gg)


__all__ = ["K_REGISTERED", "LawGains", "MAX_GAINS", "MAX_STATES", "RegisteredLaw", "call_law", "register_law",
           "registered", "registered_names", "unregister_law"]
