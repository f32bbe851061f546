"""Four rotors in the plus configuration: the inputs of (1) as rotor thrusts, and the inputs the
rotors can deliver, roll and pitch first.

The inputs of (1) are ``u1`` (total thrust, N), ``u2, u3`` (roll and pitch inputs, N: the torques are
``l u2``, ``l u3``) and ``u4`` (yaw torque, N m). Four rotors of thrusts ``f1 ... f4`` on the arms
+x, +y, -x, -y (rotors 1 and 3 spinning one way, 2 and 4 the other) give

.. math::
    u_1 = f_1 + f_2 + f_3 + f_4, \\quad u_2 = f_2 - f_4, \\quad u_3 = f_3 - f_1, \\quad
    u_4 = \\kappa (f_1 - f_2 + f_3 - f_4),

with ``kappa`` the propellers' drag-torque to thrust ratio (m). Each rotor gives ``0 <= f_i <= F``.
Inverting: with ``a = f1 + f3 = (u1 + u4/kappa)/2`` and ``b = f2 + f4 = (u1 - u4/kappa)/2``,
``f1 = (a - u3)/2``, ``f3 = (a + u3)/2``, ``f2 = (b + u2)/2``, ``f4 = (b - u2)/2``; so the rotors are
within their range exactly when ``|u3| <= a <= 2F - |u3|`` and ``|u2| <= b <= 2F - |u2|``.

:func:`prioritized_inputs` chooses, for a command the rotors cannot give, the inputs they can give,
in order of priority (the attitude first, as a flight controller's mixer does): roll and pitch
(each within one rotor's range, ``|u2|, |u3| <= F``), then the thrust nearest the command with
which they stay possible (for some yaw torque), then the yaw torque nearest the command with which
all of that stays possible. Every step has a closed form (no iteration), and the result is always inside the range.
"""

from __future__ import annotations

import math

from ..core.jit import jit_inline


@jit_inline
def rotor_thrusts(u1, u2, u3, u4, kappa):
    """The rotor thrusts ``(f1, f2, f3, f4)`` (N) that give the inputs ``u1 ... u4`` (module docstring)."""
    yaw = u4 / kappa
    a = 0.5 * (u1 + yaw)
    b = 0.5 * (u1 - yaw)
    return 0.5 * (a - u3), 0.5 * (b + u2), 0.5 * (a + u3), 0.5 * (b - u2)


@jit_inline
def inputs_from_thrusts(f1, f2, f3, f4, kappa):
    """The inputs ``(u1, u2, u3, u4)`` of the rotor thrusts ``f1 ... f4`` (module docstring)."""
    return f1 + f2 + f3 + f4, f2 - f4, f3 - f1, kappa * (f1 - f2 + f3 - f4)


@jit_inline
def prioritized_inputs(u1, u2, u3, u4, f_max, kappa):
    """The inputs closest to ``(u1, u2, u3, u4)`` that four rotors of at most ``f_max`` each deliver,
    kept in order: roll and pitch, then thrust, then yaw (module docstring).

    .. math::
        u_{2,3} \\leftarrow \\mathrm{clip}(u_{2,3}, -F, F), \\quad m = |u_2| + |u_3|, \\quad
        u_1 \\leftarrow \\mathrm{clip}(u_1, m, 4F - m),

        u_4 / \\kappa \\leftarrow \\mathrm{clip}(u_4 / \\kappa, \\max(2|u_3| - u_1, u_1 - 4F + 2|u_2|),
        \\min(4F - 2|u_3| - u_1, u_1 - 2|u_2|)).

    The thrust's range is where some yaw torque keeps every rotor in range, so the yaw range is
    never empty; a command the rotors can give is returned as it is.
    """
    r = min(max(u2, -f_max), f_max)
    p = min(max(u3, -f_max), f_max)
    m = abs(r) + abs(p)
    t = min(max(u1, m), 4.0 * f_max - m)
    lo = max(2.0 * abs(p) - t, t - 4.0 * f_max + 2.0 * abs(r))
    hi = min(4.0 * f_max - 2.0 * abs(p) - t, t - 2.0 * abs(r))
    yaw = u4 / kappa
    if lo <= yaw <= hi:
        return t, r, p, u4
    return t, r, p, kappa * min(max(yaw, lo), hi)


def mixer_matrix(configuration: str, arm_length: float, drag_to_thrust: float):
    """The matrix M of four rotors' thrusts to the body wrench, ``[T, tau_x, tau_y, tau_z] = M f``.

    Rotor i sits at ``l (cos a_i, sin a_i, 0)`` in the body frame (z up) and pushes ``f_i`` along
    body z, so that

    .. math::
        T = \\sum_i f_i, \\quad \\tau_x = l \\sum_i f_i \\sin a_i, \\quad
        \\tau_y = -l \\sum_i f_i \\cos a_i, \\quad \\tau_z = \\kappa \\sum_i s_i f_i,

    with the angles ``a_i`` and drag-torque signs ``s_i`` of the layout
    (:data:`formflight.model.params.CONFIGURATIONS`, ``"x"`` or ``"+"``) and kappa = k_m / k_f.

    Returns
    -------
    ndarray (4, 4)
    """
    import numpy as np

    from .params import CONFIGURATIONS

    angles, spins = CONFIGURATIONS[configuration]
    return np.array([[1.0] * 4,
                     [arm_length * np.sin(a) for a in angles],
                     [-arm_length * np.cos(a) for a in angles],
                     [drag_to_thrust * s for s in spins]])


@jit_inline
def prioritized_rotor_thrusts(thrust, tau_x, tau_y, tau_z, minv, f_lo, f_hi, out):
    """Rotor thrusts within ``[f_lo, f_hi]`` for the wrench ``(thrust, tau_x, tau_y, tau_z)`` through
    the inverse mixer ``minv`` (the inverse of :func:`mixer_matrix`), into ``out`` (4,); returns
    True when the wrench had to give way.

    For layouts whose rotors share the thrust equally (``minv[i, 0] = a``) and the yaw torque with
    equal and opposite shares (``minv[i, 3] = +c`` for the rotors P, ``-c`` for the others N), as the
    X and + layouts do: with ``r_i`` the roll and pitch torques' share of rotor i,
    ``f_i = a T + r_i + c_i tau_z``. Writing ``A = a T + c tau_z`` (rotors P) and ``B = a T - c tau_z``
    (rotors N), each must lie in ``[f_lo - min r, f_hi - max r]`` over its rotors. Priority, each step
    in closed form:

    1. roll and pitch: when the spread ``max r - min r`` over P or over N exceeds ``f_hi - f_lo``,
       both torques are scaled down together (the torque's direction kept) until they fit;
    2. collective thrust: the nearest to the command for which some yaw torque keeps every rotor in
       range, ``2 a T in [A_lo + B_lo, A_hi + B_hi]``;
    3. yaw: the nearest to the command within what is left,
       ``c tau_z in [max(A_lo - a T, a T - B_hi), min(A_hi - a T, a T - B_lo)]``.

    A wrench the rotors can give is returned as it is (and not reported as limited when it is outside
    by no more than ``1e-12 (f_hi - f_lo)``, round-off of the mixer).
    """
    a = minv[0, 0]
    c = abs(minv[0, 3])
    span = f_hi - f_lo
    p_hi = -math.inf
    p_lo = math.inf
    n_hi = -math.inf
    n_lo = math.inf
    for i in range(4):
        ri = minv[i, 1] * tau_x + minv[i, 2] * tau_y
        out[i] = ri
        if minv[i, 3] > 0.0:
            p_hi = max(p_hi, ri)
            p_lo = min(p_lo, ri)
        else:
            n_hi = max(n_hi, ri)
            n_lo = min(n_lo, ri)
    spread = max(p_hi - p_lo, n_hi - n_lo)
    slack = 1e-12 * span
    limited = False
    k = 1.0
    if spread > span:
        k = span / spread
        limited = spread > span + slack
    a_lo = f_lo - k * p_lo
    a_hi = f_hi - k * p_hi
    b_lo = f_lo - k * n_lo
    b_hi = f_hi - k * n_hi
    at = a * thrust
    if 2.0 * at < a_lo + b_lo or 2.0 * at > a_hi + b_hi:
        limited = limited or 2.0 * at < a_lo + b_lo - slack or 2.0 * at > a_hi + b_hi + slack
        at = 0.5 * min(max(2.0 * at, a_lo + b_lo), a_hi + b_hi)
    cy = c * tau_z
    y_lo = max(a_lo - at, at - b_hi)
    y_hi = min(a_hi - at, at - b_lo)
    if cy < y_lo or cy > y_hi:
        limited = limited or cy < y_lo - slack or cy > y_hi + slack
        cy = min(max(cy, y_lo), y_hi)
    for i in range(4):
        share = cy if minv[i, 3] > 0.0 else -cy
        out[i] = min(max(at + k * out[i] + share, f_lo), f_hi)  # the clip only absorbs round-off
    return limited
