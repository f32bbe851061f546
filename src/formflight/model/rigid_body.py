"""The full rigid body: attitude as a quaternion, body rates, rotors with motor lag, rotor drag and
gyroscopic torques; and the sensors' view of it as the paper's 12-state.

The paper's model (1)-(2) takes Euler-angle accelerations to be the torques over the inertia
(a small-angle model). This plant does not: with ``q`` the unit quaternion (body to inertial,
rotation matrix ``R(q)``), ``omega`` the body rates, ``w_i`` the rotor speeds,

.. math::
    \\dot p = v, \\quad m \\dot v = R (T e_3 + F_{rd}) - k_d (v - w) - m g e_3 + m d_{xyz}, \\quad
    \\dot q = \\tfrac12 q \\otimes (0, \\omega),

    J \\dot\\omega = \\tau - \\omega \\times J \\omega - k_\\tau \\omega
        + J_r (\\omega \\times e_3) \\textstyle\\sum_i s_i w_i + J d_{\\phi\\theta\\psi}, \\quad
    \\dot w_i = (w_{i,cmd} - w_i) / \\tau_m,

with ``[T, tau] = M f``, ``f_i = eta_i k_f w_i^2`` (:func:`formflight.model.rotors.mixer_matrix`;
``eta_i`` the rotor's effectiveness, 1 but for a fault) and the rotor drag
``F_rd = -k_rd (sum_i w_i) (v_bx, v_by, 0)`` on the air-relative velocity ``v_b = R^T (v - w)``, w the
wind (:mod:`formflight.model.wind`; the lumped ``k_d`` only for a vehicle without rotor drag).
Without rotors (``B_ROTORS`` 0) the commanded wrench acts as
it is. Disturbances ``d`` are the paper's accelerations; the attitude ones act about the body axes.

The rows: state :data:`formflight.model.rows.F_POS` ..., parameters ``B_*`` of the same module.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.jit import jit, jit_inline
from . import rows as L
from .rotors import mixer_matrix


def rigid_body_row(params) -> np.ndarray:
    """The parameter row (:data:`formflight.model.rows.NB` values) of a
    :class:`formflight.model.params.VehicleParams`; without rotors, the wrench is applied as it is."""
    b = np.zeros(L.NB)
    b[L.B_M], b[L.B_G] = params.mass, params.gravity
    b[L.B_IX:L.B_IZ + 1] = params.inertia
    b[L.B_KT] = params.drag_rotational
    r = params.rotors
    if r is None:
        b[L.B_KD] = params.drag_translational
        b[L.B_MIX:L.B_MIX + 16] = mixer_matrix("+", params.arm_length, 1.0).ravel()
        b[L.B_MINV:L.B_MINV + 16] = np.linalg.inv(b[L.B_MIX:L.B_MIX + 16].reshape(4, 4)).ravel()
        return b
    from .params import CONFIGURATIONS

    b[L.B_KD] = 0.0 if r.rotor_drag > 0 else params.drag_translational
    b[L.B_ROTORS] = 1.0
    b[L.B_KF], b[L.B_KRD], b[L.B_JR], b[L.B_TAU] = r.thrust_coefficient, r.rotor_drag, r.rotor_inertia, \
        r.motor_time_constant
    b[L.B_WMIN], b[L.B_WMAX] = r.speed_min, r.speed_max
    m = mixer_matrix(r.configuration, params.arm_length, r.drag_to_thrust)
    b[L.B_MIX:L.B_MIX + 16] = m.ravel()
    b[L.B_MINV:L.B_MINV + 16] = np.linalg.inv(m).ravel()
    b[L.B_SPIN:L.B_SPIN + 4] = CONFIGURATIONS[r.configuration][1]
    return b


@jit
def rotation_matrix(q0, q1, q2, q3):
    """``R(q)`` of a unit quaternion ``(w, x, y, z)``, as its nine entries row by row."""
    return (1.0 - 2.0 * (q2 * q2 + q3 * q3), 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q1 * q1 + q3 * q3), 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2))


@jit
def quaternion_from_euler(phi, theta, psi):
    """The unit quaternion of the Z-Y-X Euler angles of (1), ``R = R_z(psi) R_y(theta) R_x(phi)``."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


@jit
def euler_from_quaternion(q0, q1, q2, q3):
    """The Z-Y-X Euler angles ``(phi, theta, psi)`` of a unit quaternion (psi in (-pi, pi])."""
    phi = math.atan2(2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    st = 2.0 * (q0 * q2 - q1 * q3)
    theta = math.asin(min(max(st, -1.0), 1.0))
    psi = math.atan2(2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q2 * q2 + q3 * q3))
    return phi, theta, psi


@jit
def euler_rates(phi, theta, p, q, r):
    """The Euler-angle rates of body rates ``(p, q, r)`` at roll phi and pitch theta:

    .. math::
        \\dot\\phi = p + (q \\sin\\phi + r \\cos\\phi) \\tan\\theta, \\quad
        \\dot\\theta = q \\cos\\phi - r \\sin\\phi, \\quad
        \\dot\\psi = (q \\sin\\phi + r \\cos\\phi) / \\cos\\theta.
    """
    sp, cp = math.sin(phi), math.cos(phi)
    a = q * sp + r * cp
    return p + a * math.tan(theta), q * cp - r * sp, a / math.cos(theta)


@jit
def body_rates(phi, theta, dphi, dtheta, dpsi):
    """The body rates of Euler-angle rates, the inverse of :func:`euler_rates`:
    ``p = phi' - sin(theta) psi'``, ``q = cos(phi) theta' + sin(phi) cos(theta) psi'``,
    ``r = -sin(phi) theta' + cos(phi) cos(theta) psi'``."""
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return dphi - st * dpsi, cp * dtheta + sp * ct * dpsi, -sp * dtheta + cp * ct * dpsi


@jit
def measured_state(s, out):
    """The paper's 12-state of the rigid-body state ``s`` into ``out``: position, Z-Y-X Euler angles,
    velocity, Euler-angle rates (what the sensors give the controller, before noise)."""
    phi, theta, psi = euler_from_quaternion(s[L.F_QUAT], s[L.F_QUAT + 1], s[L.F_QUAT + 2], s[L.F_QUAT + 3])
    for a in range(3):
        out[a] = s[L.F_POS + a]
        out[6 + a] = s[L.F_VEL + a]
    out[3], out[4], out[5] = phi, theta, psi
    out[9], out[10], out[11] = euler_rates(phi, theta, s[L.F_RATE], s[L.F_RATE + 1], s[L.F_RATE + 2])


@jit
def initial_rigid_state(x12, b, out):
    """The rigid-body state of the paper's 12-state ``x12``, rotors at the speed that gives hover
    thrust ``m g`` (evenly shared), into ``out``."""
    for a in range(3):
        out[L.F_POS + a] = x12[a]
        out[L.F_VEL + a] = x12[6 + a]
    out[L.F_QUAT], out[L.F_QUAT + 1], out[L.F_QUAT + 2], out[L.F_QUAT + 3] = quaternion_from_euler(
        x12[3], x12[4], x12[5])
    out[L.F_RATE], out[L.F_RATE + 1], out[L.F_RATE + 2] = body_rates(x12[3], x12[4], x12[9], x12[10], x12[11])
    hover = 0.0
    if b[L.B_ROTORS] > 0.0:
        hover = min(max(math.sqrt(0.25 * b[L.B_M] * b[L.B_G] / b[L.B_KF]), b[L.B_WMIN]), b[L.B_WMAX])
    for i in range(4):
        out[L.F_ROTOR + i] = hover


@jit_inline
def rotor_wrench(s, eff, b):
    """The wrench ``(T, tau_x, tau_y, tau_z)`` the rotors of state ``s`` give: ``M f`` with
    ``f_i = eta_i k_f w_i^2`` (``eff`` the effectiveness ``eta``, ``b`` the row of :func:`rigid_body_row`)."""
    kf = b[L.B_KF]
    f0 = eff[0] * kf * s[L.F_ROTOR] ** 2
    f1 = eff[1] * kf * s[L.F_ROTOR + 1] ** 2
    f2 = eff[2] * kf * s[L.F_ROTOR + 2] ** 2
    f3 = eff[3] * kf * s[L.F_ROTOR + 3] ** 2
    m = L.B_MIX
    return (f0 + f1 + f2 + f3,
            b[m + 4] * f0 + b[m + 5] * f1 + b[m + 6] * f2 + b[m + 7] * f3,
            b[m + 8] * f0 + b[m + 9] * f1 + b[m + 10] * f2 + b[m + 11] * f3,
            b[m + 12] * f0 + b[m + 13] * f1 + b[m + 14] * f2 + b[m + 15] * f3)


@jit
def rigid_body_rates(s, command, d, wind, eff, b, out):
    """The rates of the rigid-body state ``s`` (module docstring) into ``out``.

    ``command``: the rotor speed commands (rad/s) for a vehicle with rotors, else the wrench
    ``[T, tau_x, tau_y, tau_z]`` (N, N m); ``d`` the six disturbance accelerations; ``wind`` the wind
    velocity (3, m/s, inertial); ``eff`` the rotors' effectiveness (4); ``b`` the parameter row of
    :func:`rigid_body_row`.
    """
    q0, q1, q2, q3 = s[L.F_QUAT], s[L.F_QUAT + 1], s[L.F_QUAT + 2], s[L.F_QUAT + 3]
    wx, wy, wz = s[L.F_RATE], s[L.F_RATE + 1], s[L.F_RATE + 2]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_matrix(q0, q1, q2, q3)
    vx, vy, vz = s[L.F_VEL] - wind[0], s[L.F_VEL + 1] - wind[1], s[L.F_VEL + 2] - wind[2]  # air-relative
    fbx = 0.0
    fby = 0.0
    spin = 0.0
    if b[L.B_ROTORS] > 0.0:
        thrust, tx, ty, tz = rotor_wrench(s, eff, b)
        wsum = 0.0
        tau_m = b[L.B_TAU]
        for i in range(4):
            w = s[L.F_ROTOR + i]
            wsum += w
            spin += b[L.B_SPIN + i] * w
            out[L.F_ROTOR + i] = (command[i] - w) / tau_m if tau_m > 0.0 else 0.0
        krd = b[L.B_KRD] * wsum
        fbx = -krd * (r00 * vx + r10 * vy + r20 * vz)
        fby = -krd * (r01 * vx + r11 * vy + r21 * vz)
    else:
        thrust, tx, ty, tz = command[0], command[1], command[2], command[3]
        for i in range(4):
            out[L.F_ROTOR + i] = 0.0
    inv_m = 1.0 / b[L.B_M]
    kd = b[L.B_KD]
    fz = thrust
    for a in range(3):
        out[L.F_POS + a] = s[L.F_VEL + a]
    out[L.F_VEL] = inv_m * (r00 * fbx + r01 * fby + r02 * fz - kd * vx) + d[0]
    out[L.F_VEL + 1] = inv_m * (r10 * fbx + r11 * fby + r12 * fz - kd * vy) + d[1]
    out[L.F_VEL + 2] = inv_m * (r20 * fbx + r21 * fby + r22 * fz - kd * vz) - b[L.B_G] + d[2]
    out[L.F_QUAT] = -0.5 * (q1 * wx + q2 * wy + q3 * wz)
    out[L.F_QUAT + 1] = 0.5 * (q0 * wx + q2 * wz - q3 * wy)
    out[L.F_QUAT + 2] = 0.5 * (q0 * wy + q3 * wx - q1 * wz)
    out[L.F_QUAT + 3] = 0.5 * (q0 * wz + q1 * wy - q2 * wx)
    ix, iy, iz = b[L.B_IX], b[L.B_IY], b[L.B_IZ]
    kt = b[L.B_KT]
    jr = b[L.B_JR] * spin
    # the rotors' angular momentum is -J_r sum_i s_i w_i e3 (s_i, the sign of a rotor's drag torque on the
    # body, is opposite to its spin), so their gyroscopic torque -omega x h is +J_r (omega x e3) sum_i s_i w_i,
    # with omega x e3 = (wy, -wx, 0)
    out[L.F_RATE] = (tx + wy * wz * (iy - iz) - kt * wx + jr * wy) / ix + d[3]
    out[L.F_RATE + 1] = (ty + wx * wz * (iz - ix) - kt * wy - jr * wx) / iy + d[4]
    out[L.F_RATE + 2] = (tz + wx * wy * (ix - iy) - kt * wz) / iz + d[5]
