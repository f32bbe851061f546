"""The STSM law written as a registered law (formflight.register_law), for `make bench`: its runs
against the built-in STSM's measure what flying a law of your own costs.

The same operations as the built-in ``s = c e1 + e2``, ``w = -c e2 - k1 sig^(1/2)(s) + z``,
``z' = -k2 sign(s)`` (formflight.control.laws), so the two runs agree to the last bit.
"""

import math

import formflight as ff


def stsm_term(e1, e2, z1, z2, g):
    c, k1 = g[0], g[1]
    s = c * e1 + e2
    root = math.sqrt(abs(s))
    return -c * e2 - k1 * (root if s >= 0.0 else -root) + z1, s


def stsm_rates(e1, e2, z1, z2, g):
    s = g[0] * e1 + e2
    return -g[2] * (1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)), 0.0


LAW = ff.register_law("stsm-registered", stsm_term, stsm_rates, gains=("c", "k1", "k2"), states=1,
                      reaching=("k1", "k2"), from_nststsm=lambda g: {"c": g.beta, "k1": g.k1, "k2": g.k2},
                      replace=True)
