"""Wind: a mean wind, a discrete 1-cosine gust and Dryden turbulence (MIL-F-8785C), acting through the
drag model on the air-relative velocity.

The full rigid body (:mod:`formflight.model.rigid_body`) takes the wind velocity ``w(t)`` (inertial, m/s)
and drags on ``v - w``: its rotor drag ``-k_rd (sum w_i) (v - w)_b`` in the rotor plane, or the lumped
``-k_d (v - w)``. Neither has a torque from the wind (the drag acts at the centre of mass).

**Turbulence** (MIL-F-8785C, the low-altitude Dryden model; the same as MIL-HDBK-1797's): with h the
altitude in ft (taken at least 10 ft, where the model starts) and W20 the wind speed at 20 ft (6 m),

.. math::
    L_w = h, \\quad L_u = L_v = \\frac{h}{(0.177 + 0.000823 h)^{1.2}}, \\quad
    \\sigma_w = 0.1 W_{20}, \\quad \\sigma_u = \\sigma_v = \\frac{\\sigma_w}{(0.177 + 0.000823 h)^{0.4}},

and the components along the mean wind (u), across it (v) and vertical (w) have the spectra of the
filters, with V the speed at which the frozen field passes the vehicle (here the mean wind speed, at
least :data:`MIN_ADVECTION` m/s),

.. math::
    H_u(s) = \\sigma_u \\sqrt{\\frac{2 L_u}{\\pi V}} \\frac{1}{1 + \\frac{L_u}{V} s}, \\quad
    H_{v,w}(s) = \\sigma \\sqrt{\\frac{L}{\\pi V}} \\frac{1 + \\sqrt3 \\frac{L}{V} s}{(1 + \\frac{L}{V} s)^2},

driven by unit white noise: one-sided spectra ``Phi(omega) = |H(j omega)|^2`` over ``omega >= 0`` whose
integral is ``sigma^2``. They are generated, seeded, on the simulation's half-step grid by the
filters' state equations (Euler-Maruyama at dt/2, with the time constants L/V of seconds: an error far
below the spectra's own scatter).

**Gust**: the 1-cosine shape of MIL-F-8785C's discrete gust, ``w = (A/2)(1 - cos(pi (t - t0)/t_r))``
rising over ``t_r``, held at ``A`` for ``hold`` seconds, then falling the same way (``hold = 0``: the
full 1-cosine pulse).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import ConfigError
from ..core.jit import jit
from ..core.validation import finite, nonnegative, positive, vector3

FT = 0.3048  # m per ft
MIN_ALTITUDE_FT = 10.0  # the low-altitude model's floor
MIN_ADVECTION = 0.5  # m/s: the slowest speed at which the turbulence field is taken to pass the vehicle
WIND_VECTOR = "three numbers (m/s, inertial x, y, z)"


@dataclass(frozen=True)
class Gust:
    """A discrete 1-cosine gust (module docstring): ``amplitude`` (3, m/s, inertial) from ``start`` (s),
    rising over ``rise`` (s), held ``hold`` (s), then falling over ``rise``."""

    start: float
    rise: float
    amplitude: tuple[float, float, float]
    hold: float = 0.0

    def __post_init__(self) -> None:
        finite("wind.gust.start", self.start)
        positive("wind.gust.rise", self.rise)
        nonnegative("wind.gust.hold", self.hold)
        object.__setattr__(self, "amplitude", vector3("wind.gust.amplitude", self.amplitude, WIND_VECTOR))

    def shape(self, t: np.ndarray) -> np.ndarray:
        """The gust's fraction of its amplitude at times ``t`` (0 to 1)."""
        t = np.asarray(t, dtype=float) - self.start
        up = 0.5 * (1.0 - np.cos(np.pi * np.clip(t, 0.0, self.rise) / self.rise))
        down = 0.5 * (1.0 - np.cos(np.pi * np.clip(t - self.rise - self.hold, 0.0, self.rise) / self.rise))
        return np.where(t < 0.0, 0.0, up - down)


@dataclass(frozen=True)
class Wind:
    """The wind a vehicle flies in (the rigid-body plant).

    Attributes
    ----------
    mean : 3 floats
        The mean wind, m/s (inertial x, y, z).
    turbulence : bool
        Dryden turbulence (module docstring), its intensity from ``speed_at_6m``.
    speed_at_6m : float or None
        W20, the wind speed at 20 ft (m/s) that sets the intensities (default: the mean wind's speed).
    altitude : float
        The altitude (m) that sets the length scales (default 1 m; the model takes at least 10 ft).
    gust : Gust or None
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: bool = False
    speed_at_6m: float | None = None
    altitude: float = 1.0
    gust: Gust | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", vector3("wind.mean", self.mean, WIND_VECTOR))
        if not isinstance(self.turbulence, bool):
            raise ConfigError("wind.turbulence", self.turbulence, "true or false")
        if self.speed_at_6m is not None:
            nonnegative("wind.speed_at_6m", self.speed_at_6m)
        positive("wind.altitude", self.altitude)
        if self.gust is not None and not isinstance(self.gust, Gust):
            raise ConfigError("wind.gust", self.gust, "a Gust")

    @property
    def calm(self) -> bool:
        return not any(self.mean) and not self.turbulence and self.gust is None

    def dryden(self) -> dict[str, float]:
        """The turbulence's intensities (m/s), length scales (m) and advection speed V (m/s)."""
        h = max(self.altitude / FT, MIN_ALTITUDE_FT)
        w20 = float(np.hypot(*self.mean[:2])) if self.speed_at_6m is None else float(self.speed_at_6m)
        k = 0.177 + 0.000823 * h
        sigma_w = 0.1 * w20
        return {"sigma_u": sigma_w / k ** 0.4, "sigma_v": sigma_w / k ** 0.4, "sigma_w": sigma_w,
                "L_u": h / k ** 1.2 * FT, "L_v": h / k ** 1.2 * FT, "L_w": h * FT,
                "V": max(float(np.linalg.norm(self.mean)), MIN_ADVECTION)}

    def series(self, n_half: int, h: float, seed) -> np.ndarray:
        """The wind velocity on the half-step grid ``t = k h`` (``n_half`` points), shape (n_half, 3)."""
        t = np.arange(n_half) * h
        out = np.tile(np.array(self.mean), (n_half, 1))
        if self.gust is not None:
            out += self.gust.shape(t)[:, None] * np.array(self.gust.amplitude)
        if self.turbulence:
            p = self.dryden()
            noise = np.random.default_rng(seed).standard_normal((n_half, 3))
            uvw = np.empty((n_half, 3))
            dryden_filters(noise, h, p["V"], p["L_u"], p["L_v"], p["L_w"], p["sigma_u"], p["sigma_v"], p["sigma_w"],
                           uvw)
            # u along the mean wind (horizontal), v across it, w vertical
            heading = math.atan2(self.mean[1], self.mean[0]) if any(self.mean[:2]) else 0.0
            c, s = math.cos(heading), math.sin(heading)
            out[:, 0] += c * uvw[:, 0] - s * uvw[:, 1]
            out[:, 1] += s * uvw[:, 0] + c * uvw[:, 1]
            out[:, 2] += uvw[:, 2]
        return out


@jit
def dryden_filters(noise, h, V, Lu, Lv, Lw, su, sv, sw, out):
    """The Dryden filters (module docstring) driven by white noise, into ``out`` (n, 3).

    ``noise`` holds standard normal samples at step h; the white noise n(t) is their value times
    ``sqrt(pi / h)``, of intensity pi: the one whose one-sided spectrum over omega >= 0 is 1, so that
    each output's spectrum is ``|H(j omega)|^2`` and its variance sigma^2. u: ``T x' = -x + g_u n``,
    ``y = x``, with ``T = L_u / V``, ``g_u = sigma_u sqrt(2 L_u / (pi V))``. v, w:
    ``(1 + sqrt3 T s)/(1 + T s)^2`` as ``T a' = -a + g n``, ``T b' = -b + a``, ``y = b + sqrt3 T b'``,
    ``g = sigma sqrt(L / (pi V))``.
    """
    n = noise.shape[0]
    scale = math.sqrt(math.pi / h)
    Tu, Tv, Tw = Lu / V, Lv / V, Lw / V
    gu = su * math.sqrt(2.0 * Lu / (math.pi * V))
    gv = sv * math.sqrt(Lv / (math.pi * V))
    gw = sw * math.sqrt(Lw / (math.pi * V))
    # start in the stationary state of u (variance sigma_u^2) and at rest for v, w (they settle in T)
    xu = su * noise[0, 0]
    av = bv = aw = bw = 0.0
    for k in range(n):
        out[k, 0] = xu
        dv = (av - bv) / Tv
        dw = (aw - bw) / Tw
        out[k, 1] = bv + math.sqrt(3.0) * Tv * dv
        out[k, 2] = bw + math.sqrt(3.0) * Tw * dw
        wu = noise[k, 0] * scale
        wv = noise[k, 1] * scale
        ww = noise[k, 2] * scale
        xu += h * (-xu + gu * wu) / Tu
        av += h * (-av + gv * wv) / Tv
        bv += h * dv
        aw += h * (-aw + gw * ww) / Tw
        bw += h * dw
