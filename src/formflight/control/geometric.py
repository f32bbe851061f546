"""The geometric tracking controller on SE(3) of Lee, Leok and McClamroch (2010), a baseline for flying.

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)", 49th IEEE
Conference on Decision and Control, 2010, doi:10.1109/CDC.2010.5717652, in the z-up frame of (1):
with ``e_x = x - x_d``, ``e_v = v - v_d`` and the gains per unit mass (``k_x, k_v``) and inertia
(``k_R, k_Omega``),

.. math::
    A = -k_x e_x - k_v e_v + g e_3 + \\ddot x_d + (k_d / m) v, \\quad f = m A \\cdot R e_3,

    b_{3d} = A / \\lVert A \\rVert, \\quad b_{2d} = \\frac{b_{3d} \\times b_{1c}}{\\lVert b_{3d} \\times b_{1c} \\rVert},
    \\quad b_{1d} = b_{2d} \\times b_{3d}, \\quad R_d = [b_{1d}, b_{2d}, b_{3d}],
    \\quad b_{1c} = (\\cos\\psi_d, \\sin\\psi_d, 0),

    e_R = \\tfrac12 (R_d^T R - R^T R_d)^\\vee, \\quad e_\\Omega = \\Omega - R^T R_d \\Omega_d, \\quad
    M = -J (k_R e_R + k_\\Omega e_\\Omega) + \\Omega \\times J \\Omega,

``Omega_d`` from the change of ``R_d`` over the control period (``(R_d^T \\dot R_d)^\\vee``, a backward
difference; the paper's ``\\dot\\Omega_d`` term is left out). The attitude R and body rates Omega come
from the measured 12-state (Z-Y-X Euler angles and Euler rates); the command is the paper's
``[u1, u2, u3, u4] = [f, M_x / l, M_y / l, M_z]`` with the limits of the vehicle applied as for the
sliding-mode laws. The model's translational drag ``k_d v`` is compensated, as the sliding-mode
laws' ``-f(x)`` does; there is no disturbance observer (the law as published), and so no compensation
of what the model leaves out.

Default gains: ``k_x = 6, k_v = 4`` (the PD baseline's position gains, :mod:`formflight.control.pd`),
``k_R = 100, k_Omega = 20`` (its attitude gains).
"""

from __future__ import annotations

import math

import numpy as np

from ..core.jit import jit
from ..model import rows as P
from ..model.rigid_body import body_rates
from ..model.rotors import prioritized_inputs
from .laws import saturate


@jit
def euler_rotation(phi, theta, psi, R):
    """``R = R_z(psi) R_y(theta) R_x(phi)`` of (1) into ``R`` (3, 3)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    R[0, 0], R[0, 1], R[0, 2] = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    R[1, 0], R[1, 1], R[1, 2] = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    R[2, 0], R[2, 1], R[2, 2] = -st, ct * sf, ct * cf


@jit
def geometric_command(x, ref, gains, p, limits, h, rd_prev, out, work):
    """The command of the law (module docstring) at the 12-state ``x`` and the reference row ``ref``
    (:data:`formflight.sim.layout.NREF` fields: position, velocity, acceleration, psi_d and its rates).

    Parameters
    ----------
    gains : array (4,)
        ``k_x, k_v, k_R, k_Omega``.
    p : array
        The model's parameter row (:mod:`formflight.model.rows`).
    limits : array (7,)
        ``thrust_min, thrust_max, max |u2| and |u3|, max |u4|, rotor thrust max (inf: none), kappa,
        tilt_max`` (:func:`limits_row`).
    h : float
        The time since the previous call (0: the first; then ``Omega_d`` is taken as 0).
    rd_prev : array (9,)
        R_d of the previous call, row by row (read, then overwritten with this call's).
    out : array (4 + 3 + 3,)
        ``[u1, u2, u3, u4]``, the desired acceleration ``A - g e3`` and the Euler angles of R_d.
    work : array (3, 3, 3)
        Scratch: R, R_d and R_d^T R.
    """
    m, g, arm = p[P.P_M], p[P.P_G], p[P.P_L]
    ix, iy, iz = p[P.P_IX], p[P.P_IY], p[P.P_IZ]
    kx, kv, kr, kw = gains[0], gains[1], gains[2], gains[3]
    R = work[0]
    Rd = work[1]
    E = work[2]
    euler_rotation(x[3], x[4], x[5], R)
    kdm = p[P.P_KDM]  # the model's drag, compensated as the sliding-mode laws' -f(x) does
    ax = -kx * (x[0] - ref[0]) - kv * (x[6] - ref[3]) + ref[6] + kdm * x[6]
    ay = -kx * (x[1] - ref[1]) - kv * (x[7] - ref[4]) + ref[7] + kdm * x[7]
    az = -kx * (x[2] - ref[2]) - kv * (x[8] - ref[5]) + ref[8] + g + kdm * x[8]
    # the tilt limit of (4) on the desired thrust direction
    horiz = math.sqrt(ax * ax + ay * ay)
    tmax = math.tan(limits[6])
    if az <= 0.0:
        az = 1e-3 * g
    if horiz > tmax * az:
        k = tmax * az / horiz
        ax *= k
        ay *= k
    f = m * (ax * R[0, 2] + ay * R[1, 2] + az * R[2, 2])
    na = math.sqrt(ax * ax + ay * ay + az * az)
    b3x, b3y, b3z = ax / na, ay / na, az / na
    c1x, c1y = math.cos(ref[9]), math.sin(ref[9])
    # b2d = b3d x b1c / |.|, b1d = b2d x b3d
    b2x, b2y, b2z = -b3z * c1y, b3z * c1x, b3x * c1y - b3y * c1x
    n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    Rd[0, 0], Rd[1, 0], Rd[2, 0] = b1x, b1y, b1z
    Rd[0, 1], Rd[1, 1], Rd[2, 1] = b2x, b2y, b2z
    Rd[0, 2], Rd[1, 2], Rd[2, 2] = b3x, b3y, b3z
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += Rd[k, i] * R[k, j]
            E[i, j] = s  # Rd^T R
    # e_R = (E - E^T)^vee / 2
    erx = 0.5 * (E[2, 1] - E[1, 2])
    ery = 0.5 * (E[0, 2] - E[2, 0])
    erz = 0.5 * (E[1, 0] - E[0, 1])
    # Omega_d = (Rd^T dRd/dt)^vee, backward difference over h
    wdx = wdy = wdz = 0.0
    if h > 0.0:
        # Rd^T (Rd - Rd_prev) / h = (I - Rd^T Rd_prev) / h
        q01 = q02 = q10 = q12 = q20 = q21 = 0.0
        for k in range(3):
            q01 += Rd[k, 0] * rd_prev[3 * k + 1]
            q02 += Rd[k, 0] * rd_prev[3 * k + 2]
            q10 += Rd[k, 1] * rd_prev[3 * k]
            q12 += Rd[k, 1] * rd_prev[3 * k + 2]
            q20 += Rd[k, 2] * rd_prev[3 * k]
            q21 += Rd[k, 2] * rd_prev[3 * k + 1]
        # the skew part of -(Rd^T Rd_prev) / h
        wdx = 0.5 * (-q21 + q12) / h
        wdy = 0.5 * (-q02 + q20) / h
        wdz = 0.5 * (-q10 + q01) / h
    for k in range(3):
        for j in range(3):
            rd_prev[3 * k + j] = Rd[k, j]
    wx, wy, wz = body_rates(x[3], x[4], x[9], x[10], x[11])
    # R^T Rd Omega_d = E^T Omega_d
    ewx = wx - (E[0, 0] * wdx + E[1, 0] * wdy + E[2, 0] * wdz)
    ewy = wy - (E[0, 1] * wdx + E[1, 1] * wdy + E[2, 1] * wdz)
    ewz = wz - (E[0, 2] * wdx + E[1, 2] * wdy + E[2, 2] * wdz)
    mx = -ix * (kr * erx + kw * ewx) + (iz - iy) * wy * wz
    my = -iy * (kr * ery + kw * ewy) + (ix - iz) * wx * wz
    mz = -iz * (kr * erz + kw * ewz) + (iy - ix) * wx * wy
    u1 = saturate(f, limits[0], limits[1])
    u2 = saturate(mx / arm, -limits[2], limits[2])
    u3 = saturate(my / arm, -limits[2], limits[2])
    u4 = saturate(mz, -limits[3], limits[3])
    if limits[4] < math.inf:
        u1, u2, u3, u4 = prioritized_inputs(u1, u2, u3, u4, limits[4], limits[5])
    out[0], out[1], out[2], out[3] = u1, u2, u3, u4
    out[4], out[5], out[6] = ax, ay, az - g
    out[7] = math.atan2(Rd[2, 1], Rd[2, 2])
    out[8] = -math.asin(min(max(Rd[2, 0], -1.0), 1.0))
    out[9] = math.atan2(Rd[1, 0], Rd[0, 0])


def limits_row(limits) -> np.ndarray:
    """The ``limits`` array :func:`geometric_command` takes, from a :class:`formflight.model.params.Limits`."""
    return np.array([limits.thrust_min, limits.thrust_max, limits.roll_pitch_input_max, limits.yaw_torque_max,
                     limits.rotor_thrust_max, limits.drag_to_thrust, limits.tilt_max])
