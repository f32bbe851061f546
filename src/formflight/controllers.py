"""Sliding-mode trajectory controllers: NSTSTSM (33)-(34) and the baselines.

Every law acts channel by channel on the compact form (5),
``x2' = f(x) + b u + d``, with tracking errors ``e1 = x1 - x1d``, ``e2 = x2 - x1d'``.
Each returns a "law term" w and the control is

.. math::
    u = b^{-1} [-f(x) + \\ddot x_{1d} - \\hat d + w],

with ``d_hat`` from the observer (21) when compensation is on (0 otherwise).
The position rows give the virtual control ``[ux, uy, uz]`` that (4) turns into
thrust and attitude references; the attitude rows give ``u2, u3, u4``.

Laws (``sig^a(x) = |x|^a sign(x)``; bands as in :mod:`formflight.mathfn`):

* **NSTSTSM** (33)-(34): ``s = e1 + (1/beta) sig^(p1/q1)(e2)``,
  ``w = -beta (q1/p1) sig^(2 - p1/q1)(e2) - k1 sqrt(s^2 + k3|s|) sign(s) + z``,
  ``z' = -k2 sign(s)``; p1 > q1 odd, 1 < p1/q1 < 2.
* **STSM** (classic super-twisting, linear surface): ``s = c e1 + e2``,
  ``w = -c e2 - k1 sig^(1/2)(s) + z``, ``z' = -k2 sign(s)``.
* **FNTSM** (fast non-singular terminal, Yang & Yang 2011 form):
  ``s = e1 + a sig^g1(e1) + b sig^(p/q)(e2)`` with reaching law
  ``s' = -H (ka s + kb sig^r(s))``, ``H = b (p/q)|e2|^(p/q - 1)``, so
  ``w = -(1/(b p/q)) (1 + a g1 |e1|^(g1-1)) sig^(2-p/q)(e2) - ka s - kb sig^r(s)``.
* **TSM** ("traditional terminal sliding mode"): ``s = e2 + beta sig^(q/p)(e1)``,
  ``w = -beta (q/p) |e1|^(q/p - 1) e2 - k sign(s)``; the singular factor uses
  ``max(|e1|, eps)`` (guard).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Protocol, Union

import numpy as np

from . import layout as L
from ._jit import jit
from .errors import ConfigError, closest
from .mathfn import sig, sig_band, sign_band, st_term
from .observers import ObserverGains
from .validation import odd_int, positive, vector


class ControllerKind(enum.StrEnum):
    """The trajectory controllers (value = name used in scenario files)."""

    NSTSTSM = "nststsm"
    STSM = "stsm"
    FNTSM = "fntsm"
    TSM = "tsm"

    @property
    def code(self) -> int:
        return {"nststsm": L.K_NSTSTSM, "stsm": L.K_STSM, "fntsm": L.K_FNTSM, "tsm": L.K_TSM}[self.value]

    @classmethod
    def parse(cls, value: str | ControllerKind, field_name: str = "controller.kind") -> ControllerKind:
        try:
            return cls(value)
        except ValueError:
            names = [k.value for k in cls]
            raise ConfigError(field_name, value, f"one of {names}", closest(str(value), names)) from None


# --------------------------------------------------------------------------- laws

#: Below this magnitude a power is taken directly rather than derived from a shared one
#: (whose square or higher power could underflow).
TINY = 1e-100


@jit
def sliding_variable(kind, e1, e2, c, pq, a, g1):
    """The sliding variable s of one channel for controller ``kind`` (see module docstring)."""
    if kind == L.K_NSTSTSM:
        return e1 + sig(e2, pq) / c
    if kind == L.K_STSM:
        return c * e1 + e2
    if kind == L.K_FNTSM:
        return e1 + a * sig(e1, g1) + c * sig(e2, pq)
    return e2 + c * sig(e1, 1.0 / pq)


@jit
def law_term(kind, e1, e2, z, c, k1, k2, k3, pq, a, g1, r, eps, be, bs):
    """Law term w and sliding variable s of one channel.

    ``c`` is beta (NSTSTSM, TSM), c (STSM) or b (FNTSM); ``k1, k2`` are
    (k1, k2), (k1, k2), (ka, kb), (k, -); ``be, bs`` are the band widths on e2 and
    s (0: the law as written).

    Returns
    -------
    tuple of float
        ``(w, s)``.
    """
    if kind == L.K_NSTSTSM or kind == L.K_FNTSM:
        # one power serves the surface and the law: |e2|^(2 - p/q) = e2^2 / |e2|^(p/q)
        ae = abs(e2)
        pw = ae**pq if ae > 0.0 else 0.0
        sg = pw if e2 >= 0.0 else -pw  # sig^(p/q)(e2)
        if be > 0.0 and ae < be:
            lin = e2 * be ** (1.0 - pq)  # the band's straight line
        elif ae > TINY:
            lin = e2 * ae / pw  # sig^(2 - p/q)(e2)
        else:  # |e2|^(p/q) would underflow: take the power directly
            lin = sig(e2, 2.0 - pq)
        if kind == L.K_NSTSTSM:
            s = e1 + sg / c
            w = -c / pq * lin - k1 * st_term(s, k3, bs) + z
        else:
            s = e1 + a * sig(e1, g1) + c * sg
            w = -(1.0 + a * g1 * abs(e1) ** (g1 - 1.0)) / (c * pq) * lin - k1 * s - k2 * sig_band(s, r, bs)
        return (w, s)
    s = sliding_variable(kind, e1, e2, c, pq, a, g1)
    if kind == L.K_STSM:
        w = -c * e2 - k1 * sig_band(s, 0.5, bs) + z
    else:
        ae = abs(e1)
        if ae < eps:
            ae = eps
        w = -c / pq * ae ** (1.0 / pq - 1.0) * e2 - k1 * sign_band(s, bs)
    return (w, s)


@jit
def integrator_rate(kind, s, k2, bs):
    """``z' = -k2 sign(s)`` for the super-twisting laws (NSTSTSM, STSM); 0 for the others."""
    if kind == L.K_NSTSTSM or kind == L.K_STSM:
        return -k2 * sign_band(s, bs)
    return 0.0


#: Magnitudes within which ``x^p`` (p <= :data:`MAX_INT_POWER`) stays a normal float.
INT_POWER_RANGE = (1e-15, 1e15)
MAX_INT_POWER = 15


@jit
def int_power(x, n):
    """``x^n`` for an integer-valued float ``1 <= n <= 15`` (:data:`MAX_INT_POWER`): the
    product of the squarings ``x, x^2, x^4, x^8`` that n's bits select, without a loop
    (a few ulp; no libm call)."""
    m = int(n)
    x2 = x * x
    x4 = x2 * x2
    x8 = x4 * x4
    f1 = x if m & 1 else 1.0
    f2 = x2 if m & 2 else 1.0
    f4 = x4 if m & 4 else 1.0
    f8 = x8 if m & 8 else 1.0
    return (f1 * f2) * (f4 * f8)


@jit
def integrator_rate_of_errors(kind, e1, e2, c, k2, pq, p, q, a, g1, bs):
    """``z' = -k2 sign(s(e1, e2))`` of (34) from the errors, with no fractional power where the
    sign is certain.

    Equal to ``integrator_rate(kind, sliding_variable(kind, e1, e2, ...), k2, bs)`` exactly.
    FNTSM and TSM have no integrator (0 without evaluating s). For NSTSTSM without a band on
    s, ``s = e1 + sig^(p/q)(e2)/beta`` and only its sign matters: ``sign(e1)`` where
    ``beta |e1| > |e2|^(p/q)``, else ``sign(e2)`` (when e1 and e2 have one sign, both are
    that sign). The comparison is made between the integer powers ``(beta |e1|)^q`` and
    ``|e2|^p`` (p, q the odd integers of the law, ``p <=`` :data:`MAX_INT_POWER`, magnitudes
    in :data:`INT_POWER_RANGE`), which need a few multiplications instead of a ``pow``.

    The comparison has a relative margin of 1e-10 on the q-th powers (about 2e-11 on
    ``beta |e1|``), far above the rounding of s (a few ulp, plus ``|ln|e2|| * 2e-16`` from
    p/q itself being rounded, under 1e-14 in the range). The floating-point sum
    ``e1 + sig^(p/q)(e2)/beta`` of opposite-signed terms has the sign of the larger
    magnitude, so the shortcut returns the very value of the full evaluation, which is
    taken only inside the margin, outside the range, or for other laws or a band on s.
    (The kernel's first shortcut, ``sign(e1 + e2)`` for errors of one sign, also took
    ``|e2|`` so small that ``|e2|^(p/q)/beta`` underflows to 0, where for ``e1 = 0`` the
    full s is 0: found by the property test.)
    """
    if kind != L.K_NSTSTSM and kind != L.K_STSM:
        return 0.0
    if kind == L.K_NSTSTSM and bs == 0.0 and 0.0 < q < p <= MAX_INT_POWER:
        lo, hi = INT_POWER_RANGE
        ae2 = abs(e2)
        ce = c * abs(e1)
        if lo < ae2 < hi and lo < ce < hi:
            cq = int_power(ce, q)
            ap = int_power(ae2, p)
            if abs(cq - ap) > 1e-10 * ap:  # e1, e2 are nonzero here: copysign is sign, without branches
                return -k2 * math.copysign(1.0, e1 if cq > ap else e2)
    return integrator_rate(kind, sliding_variable(kind, e1, e2, c, pq, a, g1), k2, bs)


# --------------------------------------------------------------------------- gains

Vec6 = tuple[float, float, float, float, float, float]


def _pq(prefix: str, p: object, q: object, lo: float, hi: float) -> tuple[int, int]:
    p_ = odd_int(f"{prefix}.p1" if "nst" in prefix else f"{prefix}.p", p)
    q_ = odd_int(f"{prefix}.q1" if "nst" in prefix else f"{prefix}.q", q)
    name = "p1" if "nst" in prefix else "p"
    if p_ <= q_:
        raise ConfigError(f"{prefix}.{name}", p, f"an odd integer > {'q1' if name == 'p1' else 'q'} = {q_}")
    if not lo < p_ / q_ < hi:
        raise ConfigError(f"{prefix}.{name}", p, f"{lo:g} < {name}/{'q1' if name == 'p1' else 'q'} < {hi:g} "
                          f"(got {p_}/{q_} = {p_ / q_:.4g})")
    return p_, q_


@dataclass(frozen=True)
class NSTSTSMGains:
    """Gains of the NSTSTSM law (33)-(34); six channels [x, y, z, phi, theta, psi].

    Paper values (experiment 1): ``beta = [5,5,5,15,15,15], p1 = 7, q1 = 5,
    k1 = [8,8,5,30,30,30], k2 = [1,1,1,10,10,10], k3 = [2,2,2,5,5,5]``.
    """

    beta: Vec6 = (5.0, 5.0, 5.0, 15.0, 15.0, 15.0)
    k1: Vec6 = (8.0, 8.0, 5.0, 30.0, 30.0, 30.0)
    k2: Vec6 = (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)
    k3: Vec6 = (2.0, 2.0, 2.0, 5.0, 5.0, 5.0)
    p1: int = 7
    q1: int = 5

    def __post_init__(self) -> None:
        for n in ("beta", "k1", "k2", "k3"):
            object.__setattr__(self, n, vector(f"nststsm.{n}", getattr(self, n), 6))
        _pq("nststsm", self.p1, self.q1, 1.0, 2.0)


@dataclass(frozen=True)
class STSMGains:
    """Gains of the classic super-twisting law with linear surface ``s = c e1 + e2``."""

    c: Vec6 = (5.0, 5.0, 5.0, 15.0, 15.0, 15.0)
    k1: Vec6 = (8.0, 8.0, 5.0, 30.0, 30.0, 30.0)
    k2: Vec6 = (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)

    def __post_init__(self) -> None:
        for n in ("c", "k1", "k2"):
            object.__setattr__(self, n, vector(f"stsm.{n}", getattr(self, n), 6))


@dataclass(frozen=True)
class FNTSMGains:
    """Gains of the fast non-singular terminal sliding mode (Yang & Yang 2011 form).

    ``s = e1 + a sig^g1(e1) + b sig^(p/q)(e2)``, reaching law
    ``s' = -H (ka s + kb sig^r(s))``; requires 1 < p/q < 2, g1 > p/q, 0 < r < 1.
    """

    b: Vec6 = (0.2, 0.2, 0.2, 1 / 15, 1 / 15, 1 / 15)
    ka: Vec6 = (8.0, 8.0, 5.0, 30.0, 30.0, 30.0)
    kb: Vec6 = (8.0 * math.sqrt(2), 8.0 * math.sqrt(2), 5.0 * math.sqrt(2),
                30.0 * math.sqrt(5), 30.0 * math.sqrt(5), 30.0 * math.sqrt(5))
    a: float = 0.25
    gamma1: float = 1.5
    r: float = 0.5
    p: int = 7
    q: int = 5

    def __post_init__(self) -> None:
        for n in ("b", "ka", "kb"):
            object.__setattr__(self, n, vector(f"fntsm.{n}", getattr(self, n), 6))
        p, q = _pq("fntsm", self.p, self.q, 1.0, 2.0)
        positive("fntsm.a", self.a)
        if not positive("fntsm.gamma1", self.gamma1) > p / q:
            raise ConfigError("fntsm.gamma1", self.gamma1, f"> p/q = {p / q:.4g}")
        if not 0.0 < positive("fntsm.r", self.r) < 1.0:
            raise ConfigError("fntsm.r", self.r, "0 < r < 1")


@dataclass(frozen=True)
class TSMGains:
    """Gains of the traditional terminal sliding mode ``s = e2 + beta sig^(q/p)(e1)``.

    ``eps`` guards the singular factor ``|e1|^(q/p - 1)`` (used as ``max(|e1|, eps)``).
    """

    beta: Vec6 = (5.0, 5.0, 5.0, 15.0, 15.0, 15.0)
    k: Vec6 = (8.0, 8.0, 5.0, 30.0, 30.0, 30.0)
    p: int = 7
    q: int = 5
    eps: float = 1e-4

    def __post_init__(self) -> None:
        for n in ("beta", "k"):
            object.__setattr__(self, n, vector(f"tsm.{n}", getattr(self, n), 6))
        _pq("tsm", self.p, self.q, 1.0, math.inf)
        positive("tsm.eps", self.eps)


Gains = Union[NSTSTSMGains, STSMGains, FNTSMGains, TSMGains]
_GAIN_TYPES = {ControllerKind.NSTSTSM: NSTSTSMGains, ControllerKind.STSM: STSMGains,
               ControllerKind.FNTSM: FNTSMGains, ControllerKind.TSM: TSMGains}


@dataclass(frozen=True)
class Bands:
    """Boundary-band widths per channel (0: the law as written).

    ``e2`` bands the ``sig^(2 - p/q)(e2)`` term (m/s, rad/s); ``s`` bands the
    square-root / fractional reaching term and the switch in ``z'`` (m, rad).
    :meth:`recommended` gives the widths of equations.md (1e-3 on e2, 1e-4 on s).
    """

    e2: Vec6 = (0.0,) * 6
    s: Vec6 = (0.0,) * 6

    def __post_init__(self) -> None:
        object.__setattr__(self, "e2", vector("bands.e2", self.e2, 6, kind="nonnegative"))
        object.__setattr__(self, "s", vector("bands.s", self.s, 6, kind="nonnegative"))

    @classmethod
    def recommended(cls) -> Bands:
        return cls(e2=(1e-3,) * 6, s=(1e-4,) * 6)

    @property
    def enabled(self) -> bool:
        return any(self.e2) or any(self.s)


@dataclass(frozen=True)
class ControllerConfig:
    """One vehicle's trajectory controller: law, gains, observer and bands."""

    kind: ControllerKind = ControllerKind.NSTSTSM
    gains: Gains = field(default_factory=NSTSTSMGains)
    observer: ObserverGains = field(default_factory=ObserverGains)
    use_observer: bool = True
    bands: Bands = field(default_factory=Bands)

    def __post_init__(self) -> None:
        kind = ControllerKind.parse(self.kind)
        object.__setattr__(self, "kind", kind)
        expected = _GAIN_TYPES[kind]
        if not isinstance(self.gains, expected):
            raise ConfigError("controller.gains", type(self.gains).__name__,
                              f"{expected.__name__} for controller kind {kind.value!r}")
        if not isinstance(self.use_observer, bool):
            raise ConfigError("controller.use_observer", self.use_observer, "true or false")

    def pack(self, row: np.ndarray) -> None:
        """Write the law's gains, bands and observer gains into an engine gain row."""
        g = self.gains
        z6 = (0.0,) * 6
        if isinstance(g, NSTSTSMGains):
            surf, k1, k2, k3, pq, a, g1, r, eps = g.beta, g.k1, g.k2, g.k3, g.p1 / g.q1, 0.0, 0.0, 0.0, 0.0
        elif isinstance(g, STSMGains):
            surf, k1, k2, k3, pq, a, g1, r, eps = g.c, g.k1, g.k2, z6, 1.0, 0.0, 0.0, 0.0, 0.0
        elif isinstance(g, FNTSMGains):
            surf, k1, k2, k3, pq, a, g1, r, eps = g.b, g.ka, g.kb, z6, g.p / g.q, g.a, g.gamma1, g.r, 0.0
        else:
            surf, k1, k2, k3, pq, a, g1, r, eps = g.beta, g.k, z6, z6, g.p / g.q, 0.0, 0.0, 0.0, g.eps
        row[L.G_SURF:L.G_SURF + 6] = surf
        row[L.G_K1:L.G_K1 + 6] = k1
        row[L.G_K2:L.G_K2 + 6] = k2
        row[L.G_K3:L.G_K3 + 6] = k3
        row[L.G_PQ] = pq
        row[L.G_P], row[L.G_Q] = (g.p1, g.q1) if isinstance(g, NSTSTSMGains) else (0.0, 0.0)
        row[L.G_A] = a
        row[L.G_G1] = g1
        row[L.G_R] = r
        row[L.G_EPS] = eps
        row[L.G_BE:L.G_BE + 6] = self.bands.e2
        row[L.G_BS:L.G_BS + 6] = self.bands.s
        row[L.G_KD1:L.G_KD1 + 6] = self.observer.kd1
        row[L.G_KD2:L.G_KD2 + 6] = self.observer.kd2
        row[L.G_GD] = self.observer.gamma


# --------------------------------------------------------------------------- presets


def paper_gains(case: str = "circle") -> NSTSTSMGains:
    """The paper's NSTSTSM gains: ``"circle"`` (experiment 1), ``"leader"`` or ``"follower"`` (experiment 2).

    **[choice]** followers use the leader's k3 (the paper's follower list repeats
    ``k_m3`` where ``k3`` should stand).
    """
    if case == "circle":
        return NSTSTSMGains()
    if case == "leader":
        return NSTSTSMGains(k1=(5.0, 5.0, 5.0, 30.0, 30.0, 30.0), k2=(0.5, 0.5, 0.5, 10.0, 10.0, 10.0))
    if case == "follower":
        return NSTSTSMGains(k1=(5.0, 5.0, 5.0, 30.0, 30.0, 30.0), k2=(0.1, 0.1, 0.1, 10.0, 10.0, 10.0))
    raise ConfigError("paper gains case", case, "'circle', 'leader' or 'follower'")


def equal_gain_baseline(kind: ControllerKind | str, ref: NSTSTSMGains | None = None) -> Gains:
    """Baseline gains by the "equal gains" rule: the same numbers where the structures match.

    STSM: ``c = beta, k1 = k1, k2 = k2``. FNTSM: ``b = 1/beta, ka = k1,
    kb = k1 sqrt(k3)`` (the small-s slope of ``k1 sqrt(s^2 + k3|s|)``),
    ``a = 0.25, gamma1 = 1.5, r = 1/2, p/q = p1/q1``. TSM: ``beta = beta, k = k1,
    p/q = p1/q1``. NSTSTSM: ``ref`` itself.
    """
    ref = ref or NSTSTSMGains()
    kind = ControllerKind.parse(kind)
    if kind is ControllerKind.NSTSTSM:
        return ref
    if kind is ControllerKind.STSM:
        return STSMGains(c=ref.beta, k1=ref.k1, k2=ref.k2)
    if kind is ControllerKind.FNTSM:
        return FNTSMGains(b=tuple(1.0 / b for b in ref.beta), ka=ref.k1,
                          kb=tuple(k * math.sqrt(k3) for k, k3 in zip(ref.k1, ref.k3)),
                          p=ref.p1, q=ref.q1)
    return TSMGains(beta=ref.beta, k=ref.k1, p=ref.p1, q=ref.q1)


def scale_gains(gains: Gains, factor: float) -> Gains:
    """Scale every reaching-law gain (k1, k2 / ka, kb / k) of ``gains`` by ``factor``.

    Used by tuning rules that equalise control effort across methods.
    """
    f = positive("scale factor", factor)
    mul = lambda v: tuple(f * x for x in v)  # noqa: E731
    if isinstance(gains, NSTSTSMGains):
        return NSTSTSMGains(gains.beta, mul(gains.k1), mul(gains.k2), gains.k3, gains.p1, gains.q1)
    if isinstance(gains, STSMGains):
        return STSMGains(gains.c, mul(gains.k1), mul(gains.k2))
    if isinstance(gains, FNTSMGains):
        return FNTSMGains(gains.b, mul(gains.ka), mul(gains.kb), gains.a, gains.gamma1, gains.r, gains.p, gains.q)
    return TSMGains(gains.beta, mul(gains.k), gains.p, gains.q, gains.eps)


def time_scaled(gains: NSTSTSMGains, lam: float) -> NSTSTSMGains:
    """Run the NSTSTSM law ``lam`` times slower: ``beta / lam^1.4, k1 / lam^2, k2 / lam^3``.

    k3 and p1/q1 are unchanged (equations.md, "a third look"): the knob that made
    the paper's law fly a small quadrotor with motor lag (``lam`` about 2-3).
    """
    lam = positive("time scale", lam)
    return NSTSTSMGains(beta=tuple(b / lam**1.4 for b in gains.beta), k1=tuple(k / lam**2 for k in gains.k1),
                        k2=tuple(k / lam**3 for k in gains.k2), k3=gains.k3, p1=gains.p1, q1=gains.q1)




class Controller(Protocol):
    """The small protocol every step-by-step controller follows.

    ``reset()`` clears internal states; ``update(t, state, reference)`` takes the
    time (s), the measured 12-state (see :mod:`formflight.dynamics`) and a
    reference, advances the internal states to t and returns the command
    ``[u1, u2, u3, u4]`` to hold until the next call.
    """

    def reset(self) -> None: ...

    def update(self, t: float, state: np.ndarray, reference: object) -> np.ndarray: ...
