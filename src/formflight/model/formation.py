"""Leader-follower formation geometry (6)-(11); the formation law (54)-(55) is in
:mod:`formflight.control.formation`.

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

import numpy as np

from ..core.jit import jit, jit_inline


@jit_inline
def to_body_frame(x, y, c, s):
    """A planar vector from the inertial frame to a body's, whose heading has cosine c and sine s:
    ``(x c + y s, -x s + y c)`` (the rotation of (7), and the leader's body-frame velocity)."""
    return (x * c + y * s, -x * s + y * c)


@jit_inline
def to_inertial_frame(x, y, c, s):
    """A planar vector from a body's frame to the inertial one: ``(c x - s y, s x + c y)``, the
    kinematics (6) ``X' = v_x cos psi - v_y sin psi, Y' = v_x sin psi + v_y cos psi``."""
    return (c * x - s * y, s * x + c * y)


@jit_inline
def formation_drift_terms(lam_x, lam_y, v_lx, v_ly, w_l):
    """F_m of (11): ``(w_L lam_y + v_Lx, -w_L lam_x + v_Ly, -w_L)``."""
    return (w_l * lam_y + v_lx, -w_l * lam_x + v_ly, -w_l)


@jit
def relative_position(x_l, y_l, psi_l, x_f, y_f):
    """Eq (7): the leader-minus-follower offset on the leader's body axes.

    .. math::
        \\lambda_x = (X_L - X_F)\\cos\\psi_L + (Y_L - Y_F)\\sin\\psi_L, \\quad
        \\lambda_y = -(X_L - X_F)\\sin\\psi_L + (Y_L - Y_F)\\cos\\psi_L
    """
    return to_body_frame(x_l - x_f, y_l - y_f, math.cos(psi_l), math.sin(psi_l))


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


@jit_inline
def offset_blend(t, t0, duration):
    """The share ``b`` of a shape change made by time t and its two rates: the quintic
    ``b = 10 u^3 - 15 u^4 + 6 u^5`` of ``u = (t - t0) / duration`` on [0, 1] (0 before, 1 after), whose
    rate and acceleration are zero at both ends, so the desired offsets
    ``lam_d(t) = lam_A + (lam_B - lam_A) b`` move from one shape to the next without a jump in the
    follower's reference velocity or acceleration. Returns ``(b, b', b'')``."""
    if t <= t0:
        return 0.0, 0.0, 0.0
    if t >= t0 + duration:
        return 1.0, 0.0, 0.0
    u = (t - t0) / duration
    return (u * u * u * (10.0 + u * (-15.0 + 6.0 * u)), 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (duration * duration))


def blended_offsets(start, end, at: float, duration: float, t) -> np.ndarray:
    """Desired offsets at time(s) ``t`` through a shape change from ``start`` to ``end`` (same length k)
    from ``at`` over ``duration`` (:func:`offset_blend`, evaluated in Python; ``at = inf``: no change);
    shape ``t.shape + (k,)``."""
    t = np.asarray(t, dtype=float)
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    if not math.isfinite(at):  # no change: the start, at every time
        return np.broadcast_to(a, t.shape + a.shape).copy()
    share = np.vectorize(lambda x: offset_blend.__wrapped__(x, at, duration)[0], otypes=[float])(t)
    return a + (b - a) * share[..., None]


def formation_drift(lam_x: float, lam_y: float, v_lx: float, v_ly: float, w_l: float) -> np.ndarray:
    """F_m of (11) as an array (:func:`formation_drift_terms`, evaluated in Python)."""
    return np.array(formation_drift_terms.__wrapped__(lam_x, lam_y, v_lx, v_ly, w_l))


def formation_input_matrix(e_psi: float) -> np.ndarray:
    """G_m of (11): ``[[-cos e, sin e, 0], [-sin e, -cos e, 0], [0, 0, 1]]`` (det 1)."""
    c, s = math.cos(e_psi), math.sin(e_psi)
    return np.array([[-c, s, 0.0], [-s, -c, 0.0], [0.0, 0.0, 1.0]])
