"""Four rotors in the plus configuration: the inputs of (1) as rotor thrusts, and the inputs the
rotors can deliver, roll and pitch first.

The inputs of (1) are ``u1`` (total thrust, N), ``u2, u3`` (roll and pitch inputs, N: the torques are
``l u2``, ``l u3``) and ``u4`` (yaw torque, N m). Four rotors of thrusts ``f1 ... f4`` on the arms
+x, +y, -x, -y (rotors 1 and 3 spinning one way, 2 and 4 the other) give

.. math::
    u_1 = f_1 + f_2 + f_3 + f_4, \\quad u_2 = f_4 - f_2, \\quad u_3 = f_3 - f_1, \\quad
    u_4 = \\kappa (f_1 - f_2 + f_3 - f_4),

with ``kappa`` the propellers' drag-torque to thrust ratio (m). Each rotor gives ``0 <= f_i <= F``.
Inverting: with ``a = f1 + f3 = (u1 + u4/kappa)/2`` and ``b = f2 + f4 = (u1 - u4/kappa)/2``,
``f1 = (a - u3)/2``, ``f3 = (a + u3)/2``, ``f2 = (b - u2)/2``, ``f4 = (b + u2)/2``; so the rotors are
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
    return 0.5 * (a - u3), 0.5 * (b - u2), 0.5 * (a + u3), 0.5 * (b + u2)


@jit_inline
def inputs_from_thrusts(f1, f2, f3, f4, kappa):
    """The inputs ``(u1, u2, u3, u4)`` of the rotor thrusts ``f1 ... f4`` (module docstring)."""
    return f1 + f2 + f3 + f4, f4 - f2, f3 - f1, kappa * (f1 - f2 + f3 - f4)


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

    Priority, each step in closed form: with ``f = thrust a + r + tau_z c`` (``a, c`` the first
    and last columns of ``minv``, ``r`` the roll and pitch torques' share):

    1. roll and pitch: when the spread ``max r - min r`` exceeds ``f_hi - f_lo``, both torques are
       scaled down together (the torque's direction kept) until it fits;
    2. collective thrust: clipped to the range in which every ``thrust a_i + r_i`` is in bounds;
    3. yaw: ``tau_z`` clipped to the range in which every rotor stays in bounds (it holds 0).
    """
    r0 = minv[0, 1] * tau_x + minv[0, 2] * tau_y
    r1 = minv[1, 1] * tau_x + minv[1, 2] * tau_y
    r2 = minv[2, 1] * tau_x + minv[2, 2] * tau_y
    r3 = minv[3, 1] * tau_x + minv[3, 2] * tau_y
    spread = max(max(r0, r1), max(r2, r3)) - min(min(r0, r1), min(r2, r3))
    span = f_hi - f_lo
    limited = False
    if spread > span:
        k = span / spread
        r0 *= k
        r1 *= k
        r2 *= k
        r3 *= k
        limited = True
    t_lo = -math.inf
    t_hi = math.inf
    for i in range(4):
        ri = r0 if i == 0 else (r1 if i == 1 else (r2 if i == 2 else r3))
        a = minv[i, 0]
        t_lo = max(t_lo, (f_lo - ri) / a)
        t_hi = min(t_hi, (f_hi - ri) / a)
    t = thrust
    if t < t_lo or t > t_hi:
        t = min(max(t, t_lo), t_hi)
        limited = True
    y_lo = -math.inf
    y_hi = math.inf
    for i in range(4):
        ri = r0 if i == 0 else (r1 if i == 1 else (r2 if i == 2 else r3))
        base = t * minv[i, 0] + ri
        out[i] = base
        c = minv[i, 3]
        if c > 0.0:
            y_lo = max(y_lo, (f_lo - base) / c)
            y_hi = min(y_hi, (f_hi - base) / c)
        elif c < 0.0:
            y_lo = max(y_lo, (f_hi - base) / c)
            y_hi = min(y_hi, (f_lo - base) / c)
    y = tau_z
    if y < y_lo or y > y_hi:
        y = min(max(y, y_lo), y_hi)
        limited = True
    for i in range(4):
        out[i] = min(max(out[i] + y * minv[i, 3], f_lo), f_hi)  # the clip only absorbs round-off
    return limited
