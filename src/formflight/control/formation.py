"""The modified super-twisting formation law (54)-(55), its gains and a follower's place.

The follower's error model (10)-(11), ``e_m' = F_m + G_m u_m`` with ``u_m = [v_Fx, v_Fy, w_F]``,
is in :mod:`formflight.model.formation`. **[choice]** (equations.md) u_m drives the follower's
*reference* pose through (6); lam is formed from the leader's measured pose and this reference
pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..core.errors import ConfigError
from ..core.jit import jit
from ..core.validation import finite, nonnegative, vector, whole_periods
from ..model.signed_powers import sign_band, st_term


@jit
def formation_law(e, ie, zm, f_m, e_psi, cm, km1, km3, band, u_out, s_out):
    """The formation controller (54)-(55).

    .. math::
        s_m = e_m + c_m \\int e_m\\,dt, \\quad
        u_m = G_m^{-1}[-F_m - c_m e_m - k_{m1}\\sqrt{s_m^2 + k_{m3}|s_m|}\\,\\mathrm{sign}(s_m) + z_m],
        \\quad \\dot z_m = -k_{m2}\\,\\mathrm{sign}(s_m)

    ``G_m^{-1}`` is written out: the planar block of G_m is minus a rotation by
    e_psi, so its inverse is minus the transposed rotation. ``band`` (0: as written)
    replaces the square-root term near ``s_m = 0`` as in :func:`formflight.model.signed_powers.st_term`.
    Writes u_m into ``u_out[0:3]`` and s_m into ``s_out[0:3]``.
    """
    r0 = 0.0
    r1 = 0.0
    for j in range(3):
        sm = e[j] + cm[j] * ie[j]
        s_out[j] = sm
        rj = -f_m[j] - cm[j] * e[j] - km1[j] * st_term(sm, km3[j], band) + zm[j]
        if j == 0:
            r0 = rj
        elif j == 1:
            r1 = rj
        else:
            u_out[2] = rj
    c = math.cos(e_psi)
    s = math.sin(e_psi)
    u_out[0] = -c * r0 - s * r1
    u_out[1] = s * r0 - c * r1


@jit
def formation_integrator_rate(sm, km2, band):
    """``z_m' = -k_m2 sign(s_m)`` of (55) (band as in :func:`formflight.model.signed_powers.sign_band`)."""
    return -km2 * sign_band(sm, band)


@dataclass(frozen=True)
class FormationGains:
    """Gains of the formation law (54)-(55), channels (lam_x, lam_y, psi).

    Paper values: ``c_m = 1, k_m1 = 2, k_m2 = 0.1, k_m3 = 0.01``. ``band`` on s_m is
    0 (as written) by default; equations.md recommends about 1e-3 against chatter.
    """

    c_m: tuple[float, float, float] = (1.0, 1.0, 1.0)
    k_m1: tuple[float, float, float] = (2.0, 2.0, 2.0)
    k_m2: tuple[float, float, float] = (0.1, 0.1, 0.1)
    k_m3: tuple[float, float, float] = (0.01, 0.01, 0.01)
    band: float = 0.0

    def __post_init__(self) -> None:
        for n in ("c_m", "k_m1", "k_m2", "k_m3"):
            object.__setattr__(self, n, vector(f"formation.{n}", getattr(self, n), 3))
        object.__setattr__(self, "band", nonnegative("formation.band", self.band))


@dataclass(frozen=True)
class Link:
    """What a follower receives of its leader's state (in place of the paper's Assumption 2: the leader's
    state known at every instant). On the rigid-body plant only, where the controllers are sampled.

    Attributes
    ----------
    latency : float
        Age of every packet on arrival, s: a whole number of control periods.
    loss : float
        Probability that a packet is lost, each control period (0 <= loss < 1; seeded by the scenario's
        seed); a lost packet leaves the last one received in use.
    """

    latency: float = 0.0
    loss: float = 0.0

    def __post_init__(self) -> None:
        nonnegative("follower.link.latency", self.latency)
        if not 0.0 <= finite("follower.link.loss", self.loss) < 1.0:
            raise ConfigError("follower.link.loss", self.loss, "a probability from 0 to below 1")

    @property
    def perfect(self) -> bool:
        return self.latency == 0.0 and self.loss == 0.0

    def latency_updates(self, control_period: float) -> int:
        """The latency in control periods; a ConfigError unless it is a whole number of them."""
        return whole_periods("follower.link.latency", self.latency, control_period)


@dataclass(frozen=True)
class FollowerSpec:
    """A follower's place in the formation.

    Attributes
    ----------
    leader : str
        Name of the vehicle it follows (a leader or another follower: chains and trees).
    lam_x, lam_y : float
        Desired offset (7), m, on the leader's body axes.
    psi_rel : float
        Desired relative heading ``psi_F - psi_L``, rad.
    dz : float
        Altitude offset relative to the formation root's z_d, m (0 in the paper).
    gains : FormationGains
    link : Link
        What it receives of its leader (default: everything, at once, as the paper assumes).
    """

    leader: str
    lam_x: float
    lam_y: float
    psi_rel: float = 0.0
    dz: float = 0.0
    gains: FormationGains = field(default_factory=FormationGains)
    link: Link = field(default_factory=Link)

    def __post_init__(self) -> None:
        if not isinstance(self.leader, str) or not self.leader:
            raise ConfigError("follower.leader", self.leader, "the name of another vehicle")
        for n in ("lam_x", "lam_y", "psi_rel", "dz"):
            object.__setattr__(self, n, finite(f"follower.{n}", getattr(self, n)))
        if not isinstance(self.link, Link):
            raise ConfigError("follower.link", self.link, "a Link")
