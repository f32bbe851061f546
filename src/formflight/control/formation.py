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
from ..core.jit import jit, jit_inline
from ..core.validation import finite, nonnegative, positive, vector, whole_periods
from ..model.formation import blended_offsets
from ..model.signed_powers import sign_band, st_term


@jit_inline
def formation_channel(e, ie, zm, f, c, k1, k3, band):
    """One channel of (54): ``s = e + c int e`` and the bracket ``-F - c e - k1 sqrt(s^2 + k3 |s|) sign(s) + z``
    that G_m^{-1} turns into the output. Returns ``(bracket, s)``."""
    sm = e + c * ie
    return -f - c * e - k1 * st_term(sm, k3, band) + zm, sm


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
        rj, s_out[j] = formation_channel(e[j], ie[j], zm[j], f_m[j], cm[j], km1[j], km3[j], band)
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


@jit_inline
def slot_centre(p_x, p_y, v_x, v_y, w, c, s, o_x, o_y, do_x, do_y):
    """What vehicle j tells of the formation's centre in the consensus law: ``xi_j = p_j - R(psi_j) o_j``
    and its rate ``xi_j' = v_j - psi_j' J R(psi_j) o_j - R(psi_j) o_j'`` (``J = [[0, -1], [1, 0]]``), from its
    position p_j, velocity v_j (inertial), yaw rate w = psi_j', the cosine c and sine s of psi_j, and its
    slot o_j(t) (on the formation's axes, from the root) with its rate. Returns
    ``(xi_x, xi_y, xi_x', xi_y')``."""
    rox = c * o_x - s * o_y
    roy = s * o_x + c * o_y
    return (p_x - rox, p_y - roy, v_x + w * roy - (c * do_x - s * do_y), v_y - w * rox - (s * do_x + c * do_y))


@dataclass(frozen=True)
class FormationGains:
    """Gains of the formation law (54)-(55), channels (lam_x, lam_y, psi).

    Paper values: ``c_m = 1, k_m1 = 2, k_m2 = 0.1, k_m3 = 0.01``. ``band`` on s_m is
    0 (as written) by default; equations.md recommends about 1e-3 against chatter. ``c_z, k_z1, k_z2,
    k_z3``: the same law's gains on the altitude channel (``FollowerSpec.altitude = 'formation'``),
    by default the paper's planar ones. The consensus law uses ``c_m`` (x, y, heading) and ``c_z`` as
    its consensus gains, 1/s.
    """

    c_m: tuple[float, float, float] = (1.0, 1.0, 1.0)
    k_m1: tuple[float, float, float] = (2.0, 2.0, 2.0)
    k_m2: tuple[float, float, float] = (0.1, 0.1, 0.1)
    k_m3: tuple[float, float, float] = (0.01, 0.01, 0.01)
    band: float = 0.0
    c_z: float = 1.0
    k_z1: float = 2.0
    k_z2: float = 0.1
    k_z3: float = 0.01

    def __post_init__(self) -> None:
        for n in ("c_m", "k_m1", "k_m2", "k_m3"):
            object.__setattr__(self, n, vector(f"formation.{n}", getattr(self, n), 3))
        object.__setattr__(self, "band", nonnegative("formation.band", self.band))
        for n in ("c_z", "k_z1", "k_z2", "k_z3"):
            object.__setattr__(self, n, positive(f"formation.{n}", getattr(self, n)))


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
class ShapeChange:
    """A follower's move to a new place in the formation: from ``at`` over ``duration`` its desired
    offsets go from the follower's (lam_x, lam_y, dz) to these along the quintic of
    :func:`formflight.model.formation.offset_blend` (rate and acceleration zero at both ends). Every
    change in one scenario shares ``at`` and ``duration``: the formation changes shape as one.

    Attributes
    ----------
    at, duration : float
        Start (s, >= 0) and length (s, > 0) of the change.
    lam_x, lam_y, dz : float
        The desired offset (7) on the leader's axes and the altitude offset from the leader, after it, m.
    """

    at: float
    duration: float
    lam_x: float
    lam_y: float
    dz: float = 0.0

    def __post_init__(self) -> None:
        nonnegative("follower.change.at", self.at)
        if not finite("follower.change.duration", self.duration) > 0.0:
            raise ConfigError("follower.change.duration", self.duration, "a time > 0 s")
        for n in ("lam_x", "lam_y", "dz"):
            object.__setattr__(self, n, finite(f"follower.change.{n}", getattr(self, n)))


#: A follower's formation laws: the paper's leader-follower law (54)-(55), or consensus over neighbours.
FORMATION_LAWS = ("leader-follower", "consensus")
#: How a follower holds its altitude: the root's z_d plus its offset, or the formation law on lam_z.
ALTITUDE_MODES = ("reference", "formation")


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
        Desired height above its leader, m (0 in the paper): offsets add down a chain, so the follower's
        altitude reference is the root's z_d plus the offsets of its chain.
    gains : FormationGains
    link : Link
        What it receives of its leader (default: everything, at once, as the paper assumes).
    altitude : str
        ``'reference'`` (default): the altitude reference is the root's z_d plus the chain's offsets, as a
        trajectory; ``'formation'``: the formation law drives it from the leader's measured altitude
        (the altitude relation ``lam_z = z_L - z_F`` under (54)-(55), or consensus).
    law : str
        ``'leader-follower'`` (default): the paper's (54)-(55) on its leader; ``'consensus'``: the
        distributed consensus law over ``neighbours`` (the kernel's ``consensus_update``), its place in the
        shape being its slot (the offsets of its chain from the root, on the root's axes).
    neighbours : tuple of str
        Consensus: the vehicles whose states it receives (default: its leader and the vehicles that name
        it as their leader).
    change : ShapeChange or None
        A move to a new place at a given time (a shape change).
    """

    leader: str
    lam_x: float
    lam_y: float
    psi_rel: float = 0.0
    dz: float = 0.0
    gains: FormationGains = field(default_factory=FormationGains)
    link: Link = field(default_factory=Link)
    altitude: str = "reference"
    law: str = "leader-follower"
    neighbours: tuple[str, ...] = ()
    change: ShapeChange | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.leader, str) or not self.leader:
            raise ConfigError("follower.leader", self.leader, "the name of another vehicle")
        for n in ("lam_x", "lam_y", "psi_rel", "dz"):
            object.__setattr__(self, n, finite(f"follower.{n}", getattr(self, n)))
        if not isinstance(self.link, Link):
            raise ConfigError("follower.link", self.link, "a Link")
        if self.altitude not in ALTITUDE_MODES:
            raise ConfigError("follower.altitude", self.altitude, f"one of {list(ALTITUDE_MODES)}")
        if self.law not in FORMATION_LAWS:
            raise ConfigError("follower.law", self.law, f"one of {list(FORMATION_LAWS)}")
        object.__setattr__(self, "neighbours", tuple(self.neighbours))
        if any(not isinstance(n, str) or not n for n in self.neighbours):
            raise ConfigError("follower.neighbours", list(self.neighbours), "names of other vehicles")
        if self.neighbours and self.law != "consensus":
            raise ConfigError("follower.neighbours", list(self.neighbours), "none: only a consensus follower "
                              "(law = 'consensus') listens to neighbours")
        if self.law == "consensus":
            if self.psi_rel != 0.0:
                raise ConfigError("follower.psi_rel", self.psi_rel, "0 for a consensus follower (its heading "
                                  "agrees with its neighbours')")
            if not self.link.perfect:
                raise ConfigError("follower.link", {"latency": self.link.latency, "loss": self.link.loss},
                                  "a perfect link for a consensus follower (a lossy, late link is modelled "
                                  "for the leader-follower law)")
        if self.change is not None and not isinstance(self.change, ShapeChange):
            raise ConfigError("follower.change", self.change, "a ShapeChange")

    def desired(self, t):
        """The desired (lam_x, lam_y, dz) at time(s) ``t`` through its shape change, shape ``t.shape + (3,)``."""
        a = (self.lam_x, self.lam_y, self.dz)
        c = self.change
        if c is None:
            return blended_offsets(a, a, math.inf, 1.0, t)
        return blended_offsets(a, (c.lam_x, c.lam_y, c.dz), c.at, c.duration, t)
