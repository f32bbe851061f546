"""The laws' gains and configuration: one dataclass per law, the bands, a vehicle's controller,
the paper's presets and the baselines' equal-gain rule; the step-by-step controller protocol.

The laws themselves (NSTSTSM (33)-(34), STSM, FNTSM, TSM) are in :mod:`formflight.control.laws`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Protocol, Union

import numpy as np

from ..core.errors import ConfigError, closest
from ..core.validation import nonnegative, odd_int, positive, vector
from ..model.observers import ObserverGains
from .codes import K_FNTSM, K_GEOMETRIC, K_NSTSTSM, K_STSM, K_TSM  # the kernel's codes of the laws (ControllerKind.code)
from .registry import LawGains, RegisteredLaw, registered_names
from .registry import registered as registered_law


class ControllerKind(enum.StrEnum):
    """The trajectory controllers (value = name used in scenario files)."""

    NSTSTSM = "nststsm"
    STSM = "stsm"
    FNTSM = "fntsm"
    TSM = "tsm"
    GEOMETRIC = "geometric"  # Lee, Leok, McClamroch 2010 (formflight.control.geometric): rigid-body plant only

    @property
    def code(self) -> int:
        return {"nststsm": K_NSTSTSM, "stsm": K_STSM, "fntsm": K_FNTSM, "tsm": K_TSM,
                "geometric": K_GEOMETRIC}[self.value]

    @classmethod
    def parse(cls, value: str | ControllerKind | RegisteredLaw,
              field_name: str = "controller.kind") -> ControllerKind | RegisteredLaw:
        """The built-in law of that name, or the law registered under it
        (:func:`formflight.control.registry.register_law`)."""
        if isinstance(value, RegisteredLaw):
            return registered_law(value.name, field_name)
        try:
            return cls(value)
        except ValueError:
            if isinstance(value, str) and value in registered_names():
                return registered_law(value, field_name)
            names = [k.value for k in cls] + list(registered_names())
            raise ConfigError(field_name, value, f"one of {names}", closest(str(value), names)) from None


def kind_names() -> tuple[str, ...]:
    """The names a controller kind may take: the built-in laws, then the registered ones."""
    return tuple(k.value for k in ControllerKind) + registered_names()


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


@dataclass(frozen=True)
class GeometricGains:
    """Gains of the geometric controller on SE(3) (:mod:`formflight.control.geometric`), per unit mass
    (``kx`` in 1/s^2, ``kv`` in 1/s) and per unit inertia (``kR`` in 1/s^2, ``kOmega`` in 1/s)."""

    kx: float = 6.0
    kv: float = 4.0
    kR: float = 100.0
    kOmega: float = 20.0

    def __post_init__(self) -> None:
        for n in ("kx", "kv", "kR", "kOmega"):
            object.__setattr__(self, n, positive(f"geometric.{n}", getattr(self, n)))


Gains = Union[NSTSTSMGains, STSMGains, FNTSMGains, TSMGains, GeometricGains, LawGains]
_GAIN_TYPES = {ControllerKind.NSTSTSM: NSTSTSMGains, ControllerKind.STSM: STSMGains,
               ControllerKind.FNTSM: FNTSMGains, ControllerKind.TSM: TSMGains,
               ControllerKind.GEOMETRIC: GeometricGains}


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
    """One vehicle's trajectory controller: law, gains, observer and bands.

    ``anti_windup``: the integrators z of (34) (NSTSTSM and STSM) stop where the limits cut the input
    they drive (thrust for z, u2, u3, u4 for the attitude rows) and z' would push further into the
    limit (conditional integration); off, the law as written.
    """

    kind: ControllerKind = ControllerKind.NSTSTSM
    gains: Gains = field(default_factory=NSTSTSMGains)
    observer: ObserverGains = field(default_factory=ObserverGains)
    use_observer: bool = True
    bands: Bands = field(default_factory=Bands)
    anti_windup: bool = False

    def __post_init__(self) -> None:
        kind = ControllerKind.parse(self.kind)
        object.__setattr__(self, "kind", kind)
        if isinstance(kind, RegisteredLaw):
            if not isinstance(self.gains, LawGains) or self.gains.law != kind.name:
                raise ConfigError("controller.gains", type(self.gains).__name__,
                                  f"LawGains({kind.name!r}, ...) for the registered law {kind.name!r}")
        elif not isinstance(self.gains, _GAIN_TYPES[kind]):
            expected = _GAIN_TYPES[kind]
            raise ConfigError("controller.gains", type(self.gains).__name__,
                              f"{expected.__name__} for controller kind {kind.value!r}")
        if not isinstance(self.use_observer, bool):
            raise ConfigError("controller.use_observer", self.use_observer, "true or false")
        if not isinstance(self.anti_windup, bool):
            raise ConfigError("controller.anti_windup", self.anti_windup, "true or false")
        if self.anti_windup and kind not in (ControllerKind.NSTSTSM, ControllerKind.STSM):
            raise ConfigError("controller.anti_windup", True, "false for a law without the integrator z of (34) "
                              f"({kind.value if isinstance(kind, ControllerKind) else kind.name}: the anti-windup "
                              "holds NSTSTSM's and STSM's)")
        if kind is ControllerKind.GEOMETRIC and self.use_observer:
            raise ConfigError("controller.use_observer", True, "false for the geometric controller (the law as "
                              "published has no disturbance observer)")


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
    p/q = p1/q1``. NSTSTSM: ``ref`` itself. Geometric: its defaults (no structure in common).
    """
    ref = ref or NSTSTSMGains()
    kind = ControllerKind.parse(kind)
    if isinstance(kind, RegisteredLaw):  # its own rule, or its defaults
        return LawGains(kind.name, dict(kind.from_nststsm(ref)) if kind.from_nststsm is not None else {})
    if kind is ControllerKind.NSTSTSM:
        return ref
    if kind is ControllerKind.GEOMETRIC:
        return GeometricGains()
    if kind is ControllerKind.STSM:
        return STSMGains(c=ref.beta, k1=ref.k1, k2=ref.k2)
    if kind is ControllerKind.FNTSM:
        return FNTSMGains(b=tuple(1.0 / b for b in ref.beta), ka=ref.k1,
                          kb=tuple(k * math.sqrt(k3) for k, k3 in zip(ref.k1, ref.k3)),
                          p=ref.p1, q=ref.q1)
    return TSMGains(beta=ref.beta, k=ref.k1, p=ref.p1, q=ref.q1)


def scale_gains(gains: Gains, factor: float) -> Gains:
    """Scale every reaching-law gain (k1, k2 / ka, kb / k) of ``gains`` by ``factor``.

    Used by tuning rules that equalise control effort across methods. The geometric controller's
    position gains ``kx, kv`` (those of the virtual control whose effort the rules match).
    """
    f = positive("scale factor", factor)
    if isinstance(gains, LawGains):
        return gains.scaled(f)
    if isinstance(gains, GeometricGains):
        return GeometricGains(f * gains.kx, f * gains.kv, gains.kR, gains.kOmega)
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
    lam = positive("time_scale", lam)
    return NSTSTSMGains(beta=tuple(b / lam**1.4 for b in gains.beta), k1=tuple(k / lam**2 for k in gains.k1),
                        k2=tuple(k / lam**3 for k in gains.k2), k3=gains.k3, p1=gains.p1, q1=gains.q1)




def rotor_time_scale(motor_time_constant: float) -> tuple[float, float]:
    """The time scale of the NSTSTSM gains and the command filter's natural frequency for rotors
    whose motors lag by ``motor_time_constant`` (s): ``lam = max(1, 32 tau_m)`` to 0.1 (for
    :func:`time_scaled`) and ``wn = min(100, 4.3 / tau_m)`` rad/s to 5 rad/s
    (:class:`formflight.sim.config.CommandFilter`).

    An empirical rule, fitted on the Crazyflie's 72 ms motors (lam = 2.3, wn = 60 rad/s, the middle of
    the range in which both of issue 17's targets hold: the sweep in docs/flying.md); with ideal motors
    it gives the paper's law as it is (lam = 1, wn = 100).

    Returns
    -------
    tuple of float
        ``(lam, wn)``.
    """
    tau = nonnegative("motor_time_constant", motor_time_constant)
    if tau == 0.0:
        return 1.0, 100.0
    return max(1.0, round(32.0 * tau, 1)), min(100.0, 5.0 * round(4.3 / tau / 5.0))


class Controller(Protocol):
    """The small protocol every step-by-step controller follows.

    ``reset()`` clears internal states; ``update(t, state, reference)`` takes the
    time (s), the measured 12-state (see :mod:`formflight.model.dynamics`) and a
    reference, advances the internal states to t and returns the command
    ``[u1, u2, u3, u4]`` to hold until the next call.
    """

    def reset(self) -> None: ...

    def update(self, t: float, state: np.ndarray, reference: object) -> np.ndarray: ...
