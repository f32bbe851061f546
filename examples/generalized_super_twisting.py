"""A law of your own, flown by formflight: the generalized super-twisting algorithm (GSTA).

J. A. Moreno, "A linear framework for the robust stability analysis of a generalized
super-twisting algorithm", 6th Int. Conf. on Electrical Engineering, Computing Science and
Automatic Control (CCE), 2009, doi:10.1109/ICEEE.2009.5393477; strict Lyapunov functions for it in
J. A. Moreno and M. Osorio, IEEE Trans. Automatic Control 57(4), 1035-1040, 2012.

On each channel, with the linear surface ``s = c e1 + e2`` of the classic super-twisting law,

.. math::
    w = -c e_2 - k_1 \\phi_1(s) + z, \\qquad z' = -k_2 \\phi_2(s),

    \\phi_1(s) = |s|^{1/2} \\mathrm{sign}(s) + k_3 s, \\qquad
    \\phi_2(s) = \\tfrac12 \\mathrm{sign}(s) + \\tfrac32 k_3 |s|^{1/2} \\mathrm{sign}(s) + k_3^2 s

(``phi_2 = phi_1' phi_1``): the super-twisting law plus linear terms that act far from the
surface, where the square root alone is slow. ``k3 = 0`` gives the classic super-twisting law.

Use it from the command line::

    formflight run examples/gsta-circle.toml --law examples/generalized_super_twisting.py --out out/gsta

or from Python: importing this module registers the law as ``"gsta"``.

The "equal gains" rule of a comparison (:func:`from_nststsm`) maps NSTSTSM's gains so that both
ends of the reaching term agree: near the surface NSTSTSM's ``k1 sqrt(s^2 + k3 |s|)`` is
``k1 sqrt(k3) |s|^(1/2)`` and far from it ``k1 |s|``; the GSTA's ``k1 phi_1`` is ``k1 |s|^(1/2)``
and ``k1 k3 |s|``. So ``k1 = k1' sqrt(k3')``, ``k3 = 1 / sqrt(k3')`` (primes: NSTSTSM's), ``c =
beta`` as for STSM, and ``k2 = 2 k2'`` so that the switching part of ``z'`` is NSTSTSM's ``-k2'
sign(s)``. The effort-matching rules scale k1 and k2.
"""

import math

import formflight as ff


def gsta_term(e1, e2, z1, z2, g):
    """The law term ``w = -c e2 - k1 phi_1(s) + z`` and the surface ``s = c e1 + e2``; ``g = (c, k1, k2, k3)``."""
    c, k1, k3 = g[0], g[1], g[3]
    s = c * e1 + e2
    sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)  # sign(s)
    phi1 = math.sqrt(abs(s)) * sg + k3 * s
    return -c * e2 - k1 * phi1 + z1, s


def gsta_rates(e1, e2, z1, z2, g):
    """The rate of the integrator, ``z' = -k2 phi_2(s)`` (the law keeps one state a channel)."""
    c, k2, k3 = g[0], g[2], g[3]
    s = c * e1 + e2
    sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    phi2 = 0.5 * sg + 1.5 * k3 * math.sqrt(abs(s)) * sg + k3 * k3 * s
    return -k2 * phi2, 0.0


def from_nststsm(g):
    """The equal-gains rule: NSTSTSM gains (beta, k1, k2, k3) to the GSTA's (module docstring)."""
    return {"c": g.beta, "k1": [k * math.sqrt(k3) for k, k3 in zip(g.k1, g.k3)], "k2": [2.0 * k for k in g.k2],
            "k3": [1.0 / math.sqrt(k3) for k3 in g.k3]}


GSTA = ff.register_law(
    "gsta", gsta_term, gsta_rates, gains=("c", "k1", "k2", "k3"), states=1, reaching=("k1", "k2"),
    defaults=from_nststsm(ff.paper_gains("circle")), from_nststsm=from_nststsm, replace=True,
    reference="Moreno (2009), generalized super-twisting algorithm, doi:10.1109/ICEEE.2009.5393477")
