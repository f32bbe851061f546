"""The PD (or PID) cascade baseline for flying, as a law of the registered-law protocol.

Each channel of the cascade (the position rows give the virtual control of (3), then (4) the
attitude command, the attitude rows the torques) takes, with the same model inversion and
observer compensation as the sliding-mode laws (``u = b^-1 (-f + x_1d'' - d_hat + w)``),

.. math::
    w = -k_p e_1 - k_d e_2 - k_i z, \\quad \\dot z = e_1,

and reports the weighted error ``s = e_2 + (k_p / k_d) e_1`` as its "sliding variable" (a
figure for the tables and the chattering measures; nothing acts on it). Default gains: position
``k_p = 6, k_d = 4`` (2.45 rad/s, damping 0.82), attitude ``k_p = 100, k_d = 20`` (10 rad/s,
damping 1), ``k_i = 0``: the position gains of the PD cascade that flew the Crazyflie in issue 17's
trials, its attitude gains (400, 40) lowered until this cascade, with model inversion and the
attitude feed-forward, flies the rotors' 72 ms lag (docs/flying.md). Registered under ``"pd"`` the
first time a scenario or the API names it (:func:`formflight.control.registry.registered`), so that
importing formflight compiles nothing.
"""

from __future__ import annotations

NAME = "pd"
GAINS = ("kp", "kd", "ki")
DEFAULTS = {"kp": (6.0, 6.0, 6.0, 100.0, 100.0, 100.0), "kd": (4.0, 4.0, 4.0, 20.0, 20.0, 20.0), "ki": 0.0}


def pd_term(e1, e2, z1, z2, g):
    """``(w, s)`` of one channel: ``w = -kp e1 - kd e2 - ki z1``, ``s = e2 + (kp/kd) e1``."""
    kp, kd, ki = g[0], g[1], g[2]
    return -kp * e1 - kd * e2 - ki * z1, e2 + kp / kd * e1


def pd_rates(e1, e2, z1, z2, g):
    """The integral of the error, ``z1' = e1`` (used when ``ki`` is not 0)."""
    return e1, 0.0


def register():
    """Register the law (compiling it)."""
    from .registry import register_law

    return register_law(NAME, pd_term, pd_rates, gains=GAINS, states=1, reaching=("kp", "kd"), defaults=DEFAULTS,
                        reference="PD/PID cascade with model inversion (the flying baseline of issue 17)",
                        replace=True)
