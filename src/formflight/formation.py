"""Leader-follower formation: geometry (6)-(11) and the modified super-twisting law (54)-(55).

Planar kinematics (6) of vehicle i with body-frame velocities ``v_ix, v_iy`` and yaw rate
``w_i``: ``X' = v_x cos psi - v_y sin psi``, ``Y' = v_x sin psi + v_y cos psi``,
``psi' = w``. The relative position (7) is the leader-minus-follower offset
projected on the leader's body axes (equations.md: the sign that makes the
paper's triangle come out). The error model (10)-(11) is
``e_m' = F_m + G_m u_m`` with ``u_m = [v_Fx, v_Fy, w_F]``.

**[choice]** (equations.md) u_m drives the follower's *reference* pose through (6);
lam is formed from the leader's measured pose and this reference pose; the
follower's altitude reference is its root leader's z_d plus an optional offset
(which makes 3-D formations possible).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._jit import jit
from .errors import ConfigError
from .mathfn import sign_band, st_term
from .validation import finite, nonnegative, vector


@jit
def relative_position(x_l, y_l, psi_l, x_f, y_f):
    """Eq (7): the leader-minus-follower offset on the leader's body axes.

    .. math::
        \\lambda_x = (X_L - X_F)\\cos\\psi_L + (Y_L - Y_F)\\sin\\psi_L, \\quad
        \\lambda_y = -(X_L - X_F)\\sin\\psi_L + (Y_L - Y_F)\\cos\\psi_L
    """
    dx = x_l - x_f
    dy = y_l - y_f
    c = math.cos(psi_l)
    s = math.sin(psi_l)
    return (dx * c + dy * s, -dx * s + dy * c)


@jit
def relative_rates(lam_x, lam_y, e_psi, v_lx, v_ly, w_l, v_fx, v_fy, w_f):
    """Eqs (8)-(9): rates of (lam_x, lam_y, e_psi) with ``e_psi = psi_F - psi_L``.

    .. math::
        \\dot\\lambda_x = w_L \\lambda_y + v_{Lx} - (v_{Fx}\\cos e_\\psi - v_{Fy}\\sin e_\\psi), \\\\
        \\dot\\lambda_y = -w_L \\lambda_x + v_{Ly} - (v_{Fx}\\sin e_\\psi + v_{Fy}\\cos e_\\psi), \\quad
        \\dot e_\\psi = w_F - w_L
    """
    c = math.cos(e_psi)
    s = math.sin(e_psi)
    return (w_l * lam_y + v_lx - (v_fx * c - v_fy * s),
            -w_l * lam_x + v_ly - (v_fx * s + v_fy * c),
            w_f - w_l)


def formation_drift(lam_x: float, lam_y: float, v_lx: float, v_ly: float, w_l: float) -> np.ndarray:
    """F_m of (11): ``[w_L lam_y + v_Lx, -w_L lam_x + v_Ly, -w_L]``."""
    return np.array([w_l * lam_y + v_lx, -w_l * lam_x + v_ly, -w_l])


def formation_input_matrix(e_psi: float) -> np.ndarray:
    """G_m of (11): ``[[-cos e, sin e, 0], [-sin e, -cos e, 0], [0, 0, 1]]`` (det 1)."""
    c, s = math.cos(e_psi), math.sin(e_psi)
    return np.array([[-c, s, 0.0], [-s, -c, 0.0], [0.0, 0.0, 1.0]])


@jit
def formation_law(e, ie, zm, f_m, e_psi, cm, km1, km3, band, u_out, s_out):
    """The formation controller (54)-(55).

    .. math::
        s_m = e_m + c_m \\int e_m\\,dt, \\quad
        u_m = G_m^{-1}[-F_m - c_m e_m - k_{m1}\\sqrt{s_m^2 + k_{m3}|s_m|}\\,\\mathrm{sign}(s_m) + z_m],
        \\quad \\dot z_m = -k_{m2}\\,\\mathrm{sign}(s_m)

    ``G_m^{-1}`` is written out: the planar block of G_m is minus a rotation by
    e_psi, so its inverse is minus the transposed rotation. ``band`` (0: as written)
    replaces the square-root term near ``s_m = 0`` as in :func:`formflight.mathfn.st_term`.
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
    """``z_m' = -k_m2 sign(s_m)`` of (55) (band as in :func:`formflight.mathfn.sign_band`)."""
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
    """

    leader: str
    lam_x: float
    lam_y: float
    psi_rel: float = 0.0
    dz: float = 0.0
    gains: FormationGains = field(default_factory=FormationGains)

    def __post_init__(self) -> None:
        if not isinstance(self.leader, str) or not self.leader:
            raise ConfigError("follower.leader", self.leader, "the name of another vehicle")
        for n in ("lam_x", "lam_y", "psi_rel", "dz"):
            object.__setattr__(self, n, finite(f"follower.{n}", getattr(self, n)))
