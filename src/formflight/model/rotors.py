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
