"""Sliding-mode trajectory controllers: NSTSTSM (33)-(34) and the baselines.

Every law acts channel by channel on the compact form (5),
``x2' = f(x) + b u + d``, with tracking errors ``e1 = x1 - x1d``, ``e2 = x2 - x1d'``.
Each returns a "law term" w and the control is

.. math::
    u = b^{-1} [-f(x) + \\ddot x_{1d} - \\hat d + w],

with ``d_hat`` from the observer (21) when compensation is on (0 otherwise).
The position rows give the virtual control ``[ux, uy, uz]`` that (4) turns into
thrust and attitude references; the attitude rows give ``u2, u3, u4``.

Laws (``sig^a(x) = |x|^a sign(x)``; bands as in :mod:`formflight.model.signed_powers`):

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

import math

from ..core.jit import jit, jit_inline
from ..model.signed_powers import sig, sig_band, sign_band, st_term
from .codes import K_FNTSM, K_NSTSTSM, K_STSM

# --------------------------------------------------------------------------- laws

#: Below this magnitude a power is taken directly rather than derived from a shared one
#: (whose square or higher power could underflow).
TINY = 1e-100


@jit
def sliding_variable(kind, e1, e2, c, pq, a, g1):
    """The sliding variable s of one channel for controller ``kind`` (see module docstring)."""
    if kind == K_NSTSTSM:
        return e1 + sig(e2, pq) / c
    if kind == K_STSM:
        return c * e1 + e2
    if kind == K_FNTSM:
        return e1 + a * sig(e1, g1) + c * sig(e2, pq)
    return e2 + c * sig(e1, 1.0 / pq)


@jit_inline
def signed_from_power(x, pw):
    """``sig^a(x)`` from ``pw = |x|^a``: ``pw`` for ``x >= 0``, else ``-pw``."""
    return pw if x >= 0.0 else -pw


@jit_inline
def complementary_power(x, ax, pw):
    """``sig^(2 - a)(x) = x |x| / |x|^a`` from ``ax = |x|`` and ``pw = |x|^a`` (``|x| >`` :data:`TINY`):
    the power of e2 in (34) from the one of the surface (33)."""
    return x * ax / pw


@jit_inline
def nststsm_surface(e1, sg, beta):
    """The NSTSTSM sliding variable (33) from ``sg = sig^(p1/q1)(e2)``: ``s = e1 + sg / beta``."""
    return e1 + sg / beta


@jit_inline
def nststsm_term(lin, st, z, beta, k1, pq):
    """The NSTSTSM law term of (34).

    .. math::
        w = -\\beta \\frac{q_1}{p_1} \\mathrm{sig}^{2 - p_1/q_1}(e_2)
            - k_1 \\sqrt{s^2 + k_3 |s|}\\,\\mathrm{sign}(s) + z

    from ``lin = sig^(2 - p1/q1)(e2)``, ``st = sqrt(s^2 + k3 |s|) sign(s)`` and the integrator z.
    """
    return -beta / pq * lin - k1 * st + z


@jit_inline
def equivalent_control(f, reference_acceleration, d_hat, w):
    """The control of one channel before the input gain: ``-f(x) + x_1d'' - d_hat + w``, so that
    ``u = b^-1 (-f + x_1d'' - d_hat + w)`` (module docstring; ``d_hat`` 0 without compensation)."""
    return -f + reference_acceleration - d_hat + w


@jit_inline
def saturate(x, lo, hi):
    """``x`` clipped to ``[lo, hi]``."""
    return min(max(x, lo), hi)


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
    if kind == K_NSTSTSM or kind == K_FNTSM:
        # one power serves the surface and the law: |e2|^(2 - p/q) = e2^2 / |e2|^(p/q)
        ae = abs(e2)
        pw = ae**pq if ae > 0.0 else 0.0
        sg = signed_from_power(e2, pw)  # sig^(p/q)(e2)
        if be > 0.0 and ae < be:
            lin = e2 * be ** (1.0 - pq)  # the band's straight line
        elif ae > TINY:
            lin = complementary_power(e2, ae, pw)  # sig^(2 - p/q)(e2)
        else:  # |e2|^(p/q) would underflow: take the power directly
            lin = sig(e2, 2.0 - pq)
        if kind == K_NSTSTSM:
            s = nststsm_surface(e1, sg, c)
            w = nststsm_term(lin, st_term(s, k3, bs), z, c, k1, pq)
        else:
            s = e1 + a * sig(e1, g1) + c * sg
            w = -(1.0 + a * g1 * abs(e1) ** (g1 - 1.0)) / (c * pq) * lin - k1 * s - k2 * sig_band(s, r, bs)
        return (w, s)
    s = sliding_variable(kind, e1, e2, c, pq, a, g1)
    if kind == K_STSM:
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
    if kind == K_NSTSTSM or kind == K_STSM:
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
    if kind != K_NSTSTSM and kind != K_STSM:
        return 0.0
    if kind == K_NSTSTSM and bs == 0.0 and 0.0 < q < p <= MAX_INT_POWER:
        lo, hi = INT_POWER_RANGE
        if lo < abs(e2) < hi and lo < c * abs(e1) < hi:  # (the powers only where the test can hold)
            rate, sure = nststsm_integrator_shortcut(e1, e2, c, k2, p, q)
            if sure:
                return rate
    return integrator_rate(kind, sliding_variable(kind, e1, e2, c, pq, a, g1), k2, bs)


@jit_inline
def nststsm_integrator_shortcut(e1, e2, c, k2, p, q):
    """``(z', sure)``: the NSTSTSM integrator rate ``-k2 sign(s)`` of (34) from integer powers, and
    whether that sign is certain (see :func:`integrator_rate_of_errors`, which takes the full
    evaluation where it is not). Branch-free, so that the batched kernel vectorises it."""
    lo, hi = INT_POWER_RANGE
    ae2 = abs(e2)
    ce = c * abs(e1)
    cq = int_power(ce, q)
    ap = int_power(ae2, p)
    # e1, e2 are nonzero where sure: copysign is sign, without branches
    sure = (lo < ae2) & (ae2 < hi) & (lo < ce) & (ce < hi) & (abs(cq - ap) > 1e-10 * ap)
    return (-k2 * math.copysign(1.0, e1 if cq > ap else e2), sure)
