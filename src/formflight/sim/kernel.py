"""The compiled closed loop: one vehicle's controller update and state derivative, and the drivers.

Everything here works on the packed arrays of :mod:`formflight.sim.layout`; the
engine (:mod:`formflight.sim.engine`) builds them from the configuration objects and
turns the recordings into a :class:`formflight.sim.result.SimResult`.

Timing model. The controller outputs (thrust, torques, the command filter's
input phi_d/theta_d from (4), and the formation output u_m of (55)) are computed
at update instants and held (zero-order hold) until the next update. Between
updates every continuous state (plant (1)-(2), observers (21), the integrators
z of (34) and z_m, integral of e_m of (54)-(55), command filters, follower
reference poses (6)) advances together with fixed-step RK4 (or explicit Euler),
the integrator rates being evaluated at every stage.
"""

from __future__ import annotations

import math

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from ..control.filters import levant_rates, linear_filter_rates
from ..control.formation import formation_channel, formation_integrator_rate, formation_law, slot_centre
from ..control.laws import equivalent_control, integrator_rate_of_errors, law_term, saturate
from ..core.jit import OPTIONS, jit, jit_inline, materialize
from ..model.disturbances import disturbance_eval
from ..model.dynamics import (
    attitude_from_virtual,
    drift,
    first_order_actuator,
    input_acceleration,
    input_gain,
    plant_acceleration,
    thrust_direction,
)
from ..model.formation import (
    formation_drift_terms,
    offset_blend,
    relative_position,
    to_body_frame,
    to_inertial_frame,
)
from ..model.observers import observer_rates
from ..model.rotors import prioritized_inputs
from ..model.trajectories import axis_eval
from . import layout as L
from .bundles import Inputs, Recording, RunState, Scratch

# This module is numba's: from here on every function it defines or calls is a dispatcher
# (the names imported above included: see formflight.core.jit.Deferred).
materialize()


@jit_inline
def fill_time_cache(t, hidx, inputs, dc, rc, role):
    """Everything that depends on time only, once per distinct time: disturbances ``dc`` (V, 6) and
    references ``rc`` (V, NREF) for the vehicles simulated in this call (``role``): a vehicle with a
    trajectory, its reference; a follower, its desired offsets DES at t and their rates (before, during
    and after a shape change, :func:`formflight.model.formation.offset_blend`) and its altitude entries,
    the root's z_d plus its offset from the root."""
    ci = inputs.settings
    for i in range(ci.shape[0]):
        if role[i] != L.R_RUN:
            continue
        for j in range(6):
            dc[i, j] = true_disturbance(t, hidx, i, inputs.disturbance, inputs.sampled, j)
        own = ci[i, L.I_LEADER] < 0
        gi = inputs.gains[i]
        dz = 0.0
        dz1 = 0.0
        dz2 = 0.0
        changing = False
        if own:
            for a in range(4):
                rc[i, L.REF_DES + a] = 0.0
                rc[i, L.REF_DES_RATE + a] = 0.0
        elif t > gi[L.G_CHANGE_AT]:
            changing = True
            b, b1, b2 = offset_blend(t, gi[L.G_CHANGE_AT], gi[L.G_CHANGE_FOR])
            for a in range(4):
                d = gi[L.G_DES_TO + a] - gi[L.G_DES + a]
                rc[i, L.REF_DES + a] = gi[L.G_DES + a] + d * b
                rc[i, L.REF_DES_RATE + a] = d * b1
            dz = rc[i, L.REF_DES + 2]
            dz1 = rc[i, L.REF_DES_RATE + 2]
            dz2 = (gi[L.G_DES_TO + 2] - gi[L.G_DES + 2]) * b2
        else:
            for a in range(4):
                rc[i, L.REF_DES + a] = gi[L.G_DES + a]
                rc[i, L.REF_DES_RATE + a] = 0.0
            dz = gi[L.G_DES + 2]
        # one call site with a run-time axis: literal axes would compile one axis_eval each
        src = i if own else ci[i, L.I_ROOT]  # a follower: only the root's altitude, plus its offset
        for a in range(4):
            if own or a == 2:
                p, v, acc = axis_eval(inputs.reference, src, a, t)
                # slots of value, rate and acceleration: (pos, vel, acc)[a] or psi and its rates
                k, stride = (L.REF_POS + a, L.REF_VEL - L.REF_POS) if a < 3 else (L.REF_PSI, 1)
                rc[i, k] = p + dz
                if changing:
                    v += dz1
                    acc += dz2
                rc[i, k + stride] = v
                rc[i, k + 2 * stride] = acc


@jit
def reference_at(i, x, settings, held, rc, r):
    """Reference of vehicle i (state ``x``) into ``r`` (:data:`formflight.sim.layout.NREF` fields).

    A vehicle without a leader follows its own trajectory (from the time cache ``rc``).
    A follower's horizontal reference is its reference pose (6) driven by the held u_m:
    the velocity is exact, the acceleration uses the formation output filter's rate;
    its altitude is the root's z_d plus its offset, or (altitude channel on) its reference altitude
    driven by the held w_z in the same way.
    """
    if settings[i, L.I_LEADER] < 0:
        for a in range(L.NREF):
            r[a] = rc[i, a]
        return
    psr = x[L.POSE + 2]
    c = math.cos(psr)
    s = math.sin(psr)
    vx = held[i, L.H_UM]
    vy = held[i, L.H_UM + 1]
    w = held[i, L.H_UM + 2]
    dvx = x[L.UMF + L.FILT_Y1]
    dvy = x[L.UMF + L.UMF_STRIDE + L.FILT_Y1]
    dw = x[L.UMF + 2 * L.UMF_STRIDE + L.FILT_Y1]
    r[L.REF_POS] = x[L.POSE]
    r[L.REF_POS + 1] = x[L.POSE + 1]
    r[L.REF_VEL], r[L.REF_VEL + 1] = to_inertial_frame(vx, vy, c, s)
    r[L.REF_ACC] = c * dvx - s * dvy + w * (-s * vx - c * vy)
    r[L.REF_ACC + 1] = s * dvx + c * dvy + w * (c * vx - s * vy)
    if settings[i, L.I_ALT] == 1:  # the altitude channel's reference altitude, driven by the held w_z
        r[L.REF_POS + 2] = x[L.ALT + L.ALT_ZR]
        r[L.REF_VEL + 2] = held[i, L.H_WZ]
        r[L.REF_ACC + 2] = x[L.ALT + L.ALT_Y1]
    else:
        r[L.REF_POS + 2] = rc[i, L.REF_POS + 2]
        r[L.REF_VEL + 2] = rc[i, L.REF_VEL + 2]
        r[L.REF_ACC + 2] = rc[i, L.REF_ACC + 2]
    r[L.REF_PSI] = psr
    r[L.REF_PSI_RATE] = w
    r[L.REF_PSI_ACC] = dw


@jit
def channel_errors(x, r, j):
    """Tracking errors ``(e1, e2)`` of channel j of state ``x`` against the reference ``r`` of
    :func:`reference_at`: position rows against the trajectory, roll and pitch against the
    command filter's output (its states in ``x``), yaw against psi_d."""
    if j < 3:
        return x[L.X1 + j] - r[L.REF_POS + j], x[L.X2 + j] - r[L.REF_VEL + j]
    if j < 5:
        base = L.FILT + L.FILT_STRIDE * (j - 3)
        return x[L.X1 + j] - x[base + L.FILT_Y0], x[L.X2 + j] - x[base + L.FILT_Y1]
    return x[L.PSI] - r[L.REF_PSI], x[L.PSI_RATE] - r[L.REF_PSI_RATE]


@jit
def formation_errors(i, x, xl, ci, g, rc, out):
    """lam_x, lam_y, e_psi (7) and e_m (10) of follower i (state ``x``, its leader's ``xl``) into
    ``out`` (fields ``FE_LAM``, ``FE_EM`` of :mod:`formflight.sim.layout`), against the desired offsets of
    the time cache ``rc``: a leader-follower follower's own, a consensus follower's slot's from its
    leader's (``o_L - o_i``, the formation's axes being its leader's)."""
    lx, ly = relative_position(xl[L.PX], xl[L.PY], xl[L.PSI], x[L.POSE], x[L.POSE + 1])
    epsi = x[L.POSE + 2] - xl[L.PSI]
    out[L.FE_LAM] = lx
    out[L.FE_LAM + 1] = ly
    out[L.FE_LAM + 2] = epsi
    lxd = rc[i, L.REF_DES]
    lyd = rc[i, L.REF_DES + 1]
    if ci[i, L.I_FLAW] == 1:
        lead = ci[i, L.I_LEADER]
        lxd = rc[lead, L.REF_DES] - lxd
        lyd = rc[lead, L.REF_DES + 1] - lyd
    out[L.FE_EM] = lx - lxd
    out[L.FE_EM + 1] = ly - lyd
    out[L.FE_EM + 2] = epsi - g[i, L.G_PSIRD]


@jit
def attitude_reference(x, gi, fkind, cmd_phi, cmd_theta, r, ar):
    """Attitude reference (value, rate, acceleration) for phi, theta (command filter) and psi (r)
    into ``ar`` (fields ``AR_*`` of :mod:`formflight.sim.layout`).

    Linear filter: its two states, and ``y0''`` from :func:`formflight.control.filters.linear_filter_rates`
    with the new command; Levant: its three states.
    """
    wn = gi[L.G_FWN]
    zt = gi[L.G_FZ]
    for a in range(2):
        base = L.FILT + L.FILT_STRIDE * a
        cmd = cmd_phi if a == 0 else cmd_theta
        ar[L.AR_ANG + a] = x[base + L.FILT_Y0]
        ar[L.AR_RATE + a] = x[base + L.FILT_Y1]
        if fkind == L.F_LINEAR:
            ar[L.AR_ACC + a] = linear_filter_rates(x[base + L.FILT_Y0], x[base + L.FILT_Y1], cmd, wn, zt)[1]
        else:
            ar[L.AR_ACC + a] = x[base + L.FILT_Y2]
    ar[L.AR_ANG + 2] = r[L.REF_PSI]
    ar[L.AR_RATE + 2] = r[L.REF_PSI_RATE]
    ar[L.AR_ACC + 2] = r[L.REF_PSI_ACC]


@jit
def true_disturbance(t, hidx, i, dist, sampled, j):
    """The disturbance acting on channel j of vehicle i: the segments ``dist`` plus the sampled
    callable (``sampled``, on the half-step grid, index ``hidx``)."""
    d = disturbance_eval(dist, i, j, t)
    if sampled.shape[0] > 0:
        d += sampled[hidx, i, j]
    return d


@jit_inline
def channel_law(kind, x, r, j, gi):
    """Law term and sliding variable ``(w, s)`` of channel j (:func:`formflight.control.laws.law_term`
    with the vehicle's gain row ``gi``)."""
    e1, e2 = channel_errors(x, r, j)
    return law_term(kind, e1, e2, x[L.ZI + j], gi[L.G_SURF + j], gi[L.G_K1 + j], gi[L.G_K2 + j], gi[L.G_K3 + j],
                    gi[L.G_PQ], gi[L.G_A], gi[L.G_G1], gi[L.G_R], gi[L.G_EPS], gi[L.G_BE + j], gi[L.G_BS + j])


def channel_output(law, kind, x, r, j, gi):
    """Law term and sliding variable ``(w, s)`` of channel j: :func:`channel_law` for the built-in
    laws; for a registered law (``kind`` = ``K_REGISTERED``), its compiled ``term(e1, e2, z1, z2, g)``
    (``law = (term, rates)``, :mod:`formflight.control.registry`) with the channel's states and gains.
    ``law`` None (no registered law in the call) compiles to :func:`channel_law` alone."""


def channel_state_rates(law, kind, x, r, j, gi, dx):
    """The rates of channel j's law states into ``dx``: the built-in integrator ``z' = -k2 sign(s)``
    (:func:`formflight.control.laws.integrator_rate_of_errors`) or a registered law's
    ``rates(e1, e2, z1, z2, g)``; ``law`` None compiles to the built-in one alone."""


#: The options the two functions above compile with (inlined in their callers, as the law terms are).
_OVERLOAD_OPTIONS = {k: v for k, v in OPTIONS.items() if k in ("error_model", "fastmath", "nogil")}


@overload(channel_output, inline="always", jit_options=_OVERLOAD_OPTIONS)
def _channel_output(law, kind, x, r, j, gi):
    if isinstance(law, types.NoneType):
        def built_in(law, kind, x, r, j, gi):
            return channel_law(kind, x, r, j, gi)
        return built_in

    def with_registered(law, kind, x, r, j, gi):
        if kind == L.K_REGISTERED:
            e1, e2 = channel_errors(x, r, j)
            base = L.G_LAW + L.MAX_GAINS * j
            return law[0](e1, e2, x[L.ZI + j], x[L.ZJ + j], gi[base:base + L.MAX_GAINS])
        return channel_law(kind, x, r, j, gi)
    return with_registered


@overload(channel_state_rates, inline="always", jit_options=_OVERLOAD_OPTIONS)
def _channel_state_rates(law, kind, x, r, j, gi, dx):
    if isinstance(law, types.NoneType):
        def built_in(law, kind, x, r, j, gi, dx):
            e1, e2 = channel_errors(x, r, j)
            dx[L.ZI + j] = integrator_rate_of_errors(kind, e1, e2, gi[L.G_SURF + j], gi[L.G_K2 + j], gi[L.G_PQ],
                                                     gi[L.G_P], gi[L.G_Q], gi[L.G_A], gi[L.G_G1], gi[L.G_BS + j])
        return built_in

    def with_registered(law, kind, x, r, j, gi, dx):
        e1, e2 = channel_errors(x, r, j)
        if kind == L.K_REGISTERED:
            base = L.G_LAW + L.MAX_GAINS * j
            dx[L.ZI + j], dx[L.ZJ + j] = law[1](e1, e2, x[L.ZI + j], x[L.ZJ + j], gi[base:base + L.MAX_GAINS])
        else:
            dx[L.ZI + j] = integrator_rate_of_errors(kind, e1, e2, gi[L.G_SURF + j], gi[L.G_K2 + j], gi[L.G_PQ],
                                                     gi[L.G_P], gi[L.G_Q], gi[L.G_A], gi[L.G_G1], gi[L.G_BS + j])
            dx[L.ZJ + j] = 0.0
    return with_registered


@jit_inline
def follower_update(i, X, settings, g, rc, hi, ai, wk):
    """The formation law of follower i: leader-follower (54)-(55) or consensus
    (:func:`consensus_update`), u_m into ``hi`` and its signals into ``ai``; then its altitude channel."""
    x = X[i]
    gi = g[i]
    fe = wk[L.WK_FORM:L.WK_FORM + L.NFE]
    xl = X[settings[i, L.I_LEADER]]
    formation_errors(i, x, xl, settings, g, rc, fe)
    if settings[i, L.I_FLAW] == 1:
        consensus_update(i, X, settings, g, rc, hi, ai)
    else:
        vlx, vly = to_body_frame(xl[L.VX], xl[L.VY], math.cos(xl[L.PSI]), math.sin(xl[L.PSI]))
        fm = wk[L.WK_FM:L.WK_FM + 3]
        fm[0], fm[1], fm[2] = formation_drift_terms(fe[L.FE_LAM], fe[L.FE_LAM + 1], vlx, vly, xl[L.PSI_RATE])
        # a moving desired offset: e_m' = F_m - lam_d' + G_m u_m
        fm[0] -= rc[i, L.REF_DES_RATE]
        fm[1] -= rc[i, L.REF_DES_RATE + 1]
        formation_law(fe[L.FE_EM:L.FE_EM + 3], x[L.IEM:L.IEM + 3], x[L.ZM:L.ZM + 3], fm, fe[L.FE_LAM + 2],
                      gi[L.G_CM:L.G_CM + 3], gi[L.G_KM1:L.G_KM1 + 3], gi[L.G_KM3:L.G_KM3 + 3], gi[L.G_BM],
                      hi[L.H_UM:L.H_UM + 3], ai[L.A_SM:L.A_SM + 3])
        if settings[i, L.I_ALT] == 1:
            # the altitude channel, (54)-(55) on lam_z = z_L - z_r: lam_z' = z_L' - w_z, G = -1
            ez = altitude_error(i, x, xl, rc)
            r, sz = formation_channel(ez, x[L.ALT + L.ALT_IE], x[L.ALT + L.ALT_ZM],
                                      xl[L.VZ] + rc[i, L.REF_DES_RATE + 3], gi[L.G_CZ], gi[L.G_KZ1], gi[L.G_KZ3],
                                      gi[L.G_BM])
            hi[L.H_WZ] = -r
            ai[L.A_ALT] = xl[L.PZ] - x[L.ALT + L.ALT_ZR]
            ai[L.A_ALT + 1] = ez
            ai[L.A_ALT + 2] = sz
            ai[L.A_ALT + 3] = -r
    for a in range(3):
        ai[L.A_LAM + a] = fe[L.FE_LAM + a]
        ai[L.A_EM + a] = fe[L.FE_EM + a]
        ai[L.A_UM + a] = hi[L.H_UM + a]


@jit_inline
def altitude_error(i, x, xl, rc):
    """e_z of follower i's altitude channel: ``lam_z - lam_zd`` with ``lam_z = z_L - z_r`` and
    ``lam_zd = -dz`` (its desired height above its leader, the fourth desired offset)."""
    return xl[L.PZ] - x[L.ALT + L.ALT_ZR] + rc[i, L.REF_DES + 3]


@jit
def filtered_output(x, base, lead):
    """The formation output a filter channel at ``base`` (y0, y1) was driven by, to first order:
    ``y0 + (2 zeta / wn) y1`` (``lead = 2 zeta / wn``; the linear filter's input is
    ``y0 + (2 zeta / wn) y1 + y0'' / wn^2``)."""
    return x[base + L.FILT_Y0] + lead * x[base + L.FILT_Y1]


@jit
def neighbour_state(j, X, ci, g):
    """What a consensus follower receives of neighbour j: ``(x, y, x', y', psi, psi', z, z')``. A vehicle
    without a leader (the root) sends its measured state; a follower its reference pose (6) and its rates,
    the held outputs that drive it as its formation output filter reconstructs them
    (:func:`filtered_output`: states, so that the order of the updates does not matter), and its
    reference altitude and rate where its altitude channel is on (else its measured ones)."""
    x = X[j]
    if ci[j, L.I_LEADER] < 0:
        return x[L.PX], x[L.PY], x[L.VX], x[L.VY], x[L.PSI], x[L.PSI_RATE], x[L.PZ], x[L.VZ]
    lead = 2.0 * g[j, L.G_MZ] / g[j, L.G_MWN]
    psj = x[L.POSE + 2]
    vx, vy = to_inertial_frame(filtered_output(x, L.UMF, lead), filtered_output(x, L.UMF + L.UMF_STRIDE, lead),
                               math.cos(psj), math.sin(psj))
    w = filtered_output(x, L.UMF + 2 * L.UMF_STRIDE, lead)
    if ci[j, L.I_ALT] == 1:
        return x[L.POSE], x[L.POSE + 1], vx, vy, psj, w, x[L.ALT + L.ALT_ZR], filtered_output(x, L.ALT + L.ALT_Y0,
                                                                                                lead)
    return x[L.POSE], x[L.POSE + 1], vx, vy, psj, w, x[L.PZ], x[L.VZ]


@jit
def consensus_update(i, X, ci, g, rc, hi, ai):
    """The consensus formation law of follower i over its neighbours N_i (``I_NBR``), n_i of them.

    .. math::
        w_i = \\frac{1}{n_i}\\sum_{j \\in N_i} [\\dot\\psi_j + c_\\psi(\\psi_j - \\psi_i)], \\quad
        \\dot p_i = \\frac{1}{n_i}\\sum_{j \\in N_i} [\\dot\\xi_j + c(\\xi_j - \\xi_i)]
        + \\frac{d}{dt}(R(\\psi_i) o_i), \\quad \\xi_j = p_j - R(\\psi_j) o_j

    (:func:`formflight.control.formation.slot_centre`): each vehicle's estimate of the formation's centre,
    from its slot o_j (the root's is 0); p_i, psi_i are follower i's reference pose, a neighbour's what
    :func:`neighbour_state` gives (the consensus runs on the reference poses, pinned to the root's
    measured state). ``c = c_m[0], c_m[1]``, ``c_psi = c_m[2]``. The output u_m is p_i' on the reference
    pose's axes and w_i; with the altitude channel on,
    ``w_z = (1/n_i) sum_j [z_j' - oz_j' + c_z((z_j - oz_j) - (z_i - oz_i))] + oz_i'``.
    The signals recorded as s_m are the mean disagreements ``(1/n_i) sum_j (xi_j - xi_i)`` and
    ``(1/n_i) sum_j (psi_j - psi_i)``.
    """
    gi = g[i]
    x = X[i]
    psr = x[L.POSE + 2]
    c = math.cos(psr)
    s = math.sin(psr)
    rox, roy = to_inertial_frame(rc[i, L.REF_DES], rc[i, L.REF_DES + 1], c, s)  # R(psi_i) o_i
    xi_x = x[L.POSE] - rox
    xi_y = x[L.POSE + 1] - roy
    zi = x[L.ALT + L.ALT_ZR] - rc[i, L.REF_DES + 2]
    n = 0
    sw = 0.0
    dpsi = 0.0
    svx = 0.0
    svy = 0.0
    dx = 0.0
    dy = 0.0
    svz = 0.0
    for q in range(L.MAX_NEIGHBOURS):
        j = ci[i, L.I_NBR + q]
        if j < 0:
            break
        n += 1
        pjx, pjy, vjx, vjy, psj, wj, pjz, vjz = neighbour_state(j, X, ci, g)
        dpsi += psj - psr
        sw += wj + gi[L.G_CM + 2] * (psj - psr)
        px, py, vx, vy = slot_centre(pjx, pjy, vjx, vjy, wj, math.cos(psj), math.sin(psj), rc[j, L.REF_DES],
                                     rc[j, L.REF_DES + 1], rc[j, L.REF_DES_RATE], rc[j, L.REF_DES_RATE + 1])
        dx += px - xi_x
        dy += py - xi_y
        svx += vx + gi[L.G_CM] * (px - xi_x)
        svy += vy + gi[L.G_CM + 1] * (py - xi_y)
        svz += vjz - rc[j, L.REF_DES_RATE + 2] + gi[L.G_CZ] * (pjz - rc[j, L.REF_DES + 2] - zi)
    w = sw / n
    # d/dt (R(psi_i) o_i) = w J R o_i + R o_i'
    dox, doy = to_inertial_frame(rc[i, L.REF_DES_RATE], rc[i, L.REF_DES_RATE + 1], c, s)
    hi[L.H_UM], hi[L.H_UM + 1] = to_body_frame(svx / n - w * roy + dox, svy / n + w * rox + doy, c, s)
    hi[L.H_UM + 2] = w
    ai[L.A_SM] = dx / n
    ai[L.A_SM + 1] = dy / n
    ai[L.A_SM + 2] = dpsi / n
    if ci[i, L.I_ALT] == 1:
        wz = svz / n + rc[i, L.REF_DES_RATE + 2]
        hi[L.H_WZ] = wz
        lead = ci[i, L.I_LEADER]
        ai[L.A_ALT] = X[lead, L.PZ] - x[L.ALT + L.ALT_ZR]
        ai[L.A_ALT + 1] = ai[L.A_ALT] + rc[i, L.REF_DES + 2] - rc[lead, L.REF_DES + 2]
        ai[L.A_ALT + 2] = 0.0
        ai[L.A_ALT + 3] = wz


@jit_inline
def vehicle_update(law, i, X, inputs, dc, rc, held, aux, wk):
    """Controller update of vehicle i at time t: writes ``held[i]`` and ``aux[i]`` (``law``: the
    registered law's compiled functions, or None).

    Order: the formation law (54)-(55) (followers), the reference, the position
    rows of (34) (or a baseline) giving ``[ux, uy, uz]``, attitude extraction (4),
    the attitude rows giving ``u2, u3, u4``; limits applied last (the bounds of each input, then, with
    rotors, the inputs they can give: :func:`formflight.model.rotors.prioritized_inputs`).
    """
    x = X[i]
    p = inputs.model_params[i]
    ci = inputs.settings
    gi = inputs.gains[i]
    ai = aux[i]
    hi = held[i]
    if ci[i, L.I_LEADER] >= 0:
        follower_update(i, X, ci, inputs.gains, rc, hi, ai, wk)
    r = wk[L.WK_REF:L.WK_REF + L.NREF]
    reference_at(i, x, ci, held, rc, r)
    f = wk[L.WK_F:L.WK_F + 6]
    b = wk[L.WK_B:L.WK_B + 6]
    drift(x, p, f)
    input_gain(p, b)
    obs = 1.0 if ci[i, L.I_OBS] == 1 else 0.0
    kind = ci[i, L.I_KIND]
    for j in range(3):
        w, s = channel_output(law, kind, x, r, j, gi)
        hi[L.H_V + j] = equivalent_control(f[j], r[L.REF_ACC + j], obs * x[L.DHAT + j], w)
        ai[L.A_S + j] = s
    u1, phd, thd = attitude_from_virtual(hi[L.H_V], hi[L.H_V + 1], hi[L.H_V + 2], r[L.REF_PSI], p[L.P_M], p[L.P_G],
                                         gi[L.G_TILT], gi[L.G_UZF])
    aw = gi[L.G_AW] > 0.0
    raw = wk[L.WK_UA:L.WK_UA + 4]  # the commands before the limits (for the anti-windup)
    if aw:
        raw[0] = u1
    u1 = saturate(u1, gi[L.G_U1MIN], gi[L.G_U1MAX])
    hi[L.H_ATTCMD] = phd
    hi[L.H_ATTCMD + 1] = thd
    ar = wk[L.WK_AR:L.WK_AR + L.NAR]
    attitude_reference(x, gi, ci[i, L.I_FILT], phd, thd, r, ar)
    hi[L.H_U] = u1
    for a in range(3):
        j = 3 + a
        w, s = channel_output(law, kind, x, r, j, gi)  # errors against ar[a], ar[3 + a]: the same filter states and psi_d
        u = equivalent_control(f[j], ar[L.AR_ACC + a], obs * x[L.DHAT + j], w) / b[j]
        if aw:
            raw[1 + a] = u
        lim = gi[L.G_U23MAX] if a < 2 else gi[L.G_U4MAX]
        hi[L.H_U + 1 + a] = saturate(u, -lim, lim)
        ai[L.A_S + j] = s
    if gi[L.G_FMAX] < math.inf:  # four rotors: what they can give, roll and pitch first
        hi[L.H_U], hi[L.H_U + 1], hi[L.H_U + 2], hi[L.H_U + 3] = prioritized_inputs(
            hi[L.H_U], hi[L.H_U + 1], hi[L.H_U + 2], hi[L.H_U + 3], gi[L.G_FMAX], gi[L.G_KAPPA])
    if aw:
        for a in range(4):
            d = raw[a] - hi[L.H_U + a]
            hi[L.H_SAT + a] = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else 0.0)
    for a in range(4):
        ai[L.A_U + a] = hi[L.H_U + a]
    for a in range(3):
        ai[L.A_V + a] = hi[L.H_V + a]
        ai[L.A_RP + a] = r[L.REF_POS + a]
        ai[L.A_RV + a] = r[L.REF_VEL + a]
        ai[L.A_RA + a] = r[L.REF_ACC + a]
        ai[L.A_AR + a] = ar[L.AR_ANG + a]
        ai[L.A_ARV + a] = ar[L.AR_RATE + a]
        ai[L.A_ARA + a] = ar[L.AR_ACC + a]
    ai[L.A_ATTCMD] = phd
    ai[L.A_ATTCMD + 1] = thd
    for j in range(6):
        ai[L.A_D + j] = dc[i, j]


@jit_inline
def follower_rates(i, X, settings, g, rc, held, dx, wk):
    """Rates of follower i's formation states: reference pose (6), integral of e_m, z_m of (55),
    the output filter; its altitude channel's (all zero where it is off)."""
    x = X[i]
    gi = g[i]
    vx = held[i, L.H_UM]
    vy = held[i, L.H_UM + 1]
    w = held[i, L.H_UM + 2]
    psr = x[L.POSE + 2]
    dx[L.POSE], dx[L.POSE + 1] = to_inertial_frame(vx, vy, math.cos(psr), math.sin(psr))
    dx[L.POSE + 2] = w
    mwn = gi[L.G_MWN]
    mz = gi[L.G_MZ]
    xl = X[settings[i, L.I_LEADER]]
    consensus = settings[i, L.I_FLAW] == 1
    if consensus:  # no integrators
        for a in range(3):
            dx[L.IEM + a] = 0.0
            dx[L.ZM + a] = 0.0
    else:
        fe = wk[L.WK_FORM:L.WK_FORM + L.NFE]
        formation_errors(i, x, xl, settings, g, rc, fe)
        for a in range(3):
            dx[L.IEM + a] = fe[L.FE_EM + a]
            sm = fe[L.FE_EM + a] + gi[L.G_CM + a] * x[L.IEM + a]
            dx[L.ZM + a] = formation_integrator_rate(sm, gi[L.G_KM2 + a], gi[L.G_BM])
    for a in range(3):
        base = L.UMF + L.UMF_STRIDE * a
        dx[base + L.FILT_Y0], dx[base + L.FILT_Y1] = linear_filter_rates(
            x[base + L.FILT_Y0], x[base + L.FILT_Y1], held[i, L.H_UM + a], mwn, mz)
    if settings[i, L.I_ALT] == 1:
        wz = held[i, L.H_WZ]
        dx[L.ALT + L.ALT_ZR] = wz
        if consensus:
            dx[L.ALT + L.ALT_IE] = 0.0
            dx[L.ALT + L.ALT_ZM] = 0.0
        else:
            ez = altitude_error(i, x, xl, rc)
            dx[L.ALT + L.ALT_IE] = ez
            dx[L.ALT + L.ALT_ZM] = formation_integrator_rate(ez + gi[L.G_CZ] * x[L.ALT + L.ALT_IE], gi[L.G_KZ2],
                                                             gi[L.G_BM])
        dx[L.ALT + L.ALT_Y0], dx[L.ALT + L.ALT_Y1] = linear_filter_rates(
            x[L.ALT + L.ALT_Y0], x[L.ALT + L.ALT_Y1], wz, mwn, mz)
    else:
        for a in range(5):
            dx[L.ALT + a] = 0.0


@jit_inline
def vehicle_derivative(law, i, X, inputs, dc, rc, held, dX, wk):
    """Rates of vehicle i's closed-loop state with the held outputs and the time cache: writes ``dX[i]``
    (``law``: the registered law's compiled functions, or None)."""
    x = X[i]
    dx = dX[i]
    gi = inputs.gains[i]
    ci = inputs.settings
    # the inputs the rotors deliver: the held command, or a first-order lag behind it
    tau = gi[L.G_TAU]
    ua = wk[L.WK_UA:L.WK_UA + 4]
    for a in range(4):
        if tau > 0.0:
            ua[a], dx[L.ACT + a] = first_order_actuator(held[i, L.H_U + a], x[L.ACT + a], tau)
        else:  # ideal actuators (first_order_actuator's tau = 0 case, without evaluating the lag)
            ua[a] = held[i, L.H_U + a]
            dx[L.ACT + a] = 0.0
    f = wk[L.WK_F:L.WK_F + 6]
    # thrust direction at the measured attitude: shared by the plant (3) and the observer's applied input
    rx, ry, rz = thrust_direction(x[L.PHI], x[L.THETA], x[L.PSI])
    # plant (1)-(2) with the true parameters
    bu = wk[L.WK_B:L.WK_B + 6]
    pp = inputs.true_params[i]
    drift(x, pp, f)
    input_acceleration(rx, ry, rz, ua, pp, bu)
    for j in range(6):
        dx[L.X1 + j] = x[L.X2 + j]
        dx[L.X2 + j] = plant_acceleration(f[j], bu[j], dc[i, j])
    # observer (21) with the model parameters and the same delivered input
    mpi = inputs.model_params[i]
    drift(x, mpi, f)
    input_acceleration(rx, ry, rz, ua, mpi, bu)
    gd = gi[L.G_GD]
    for j in range(6):
        a, b = observer_rates(x[L.XHAT + j], x[L.X2 + j], f[j] + bu[j], x[L.DHAT + j], gi[L.G_KD1 + j],
                              gi[L.G_KD2 + j], gd)
        dx[L.XHAT + j] = a
        dx[L.DHAT + j] = b
    # reference and controller integrators z' = -k2 sign(s)
    r = wk[L.WK_REF:L.WK_REF + L.NREF]
    reference_at(i, x, ci, held, rc, r)
    kind = ci[i, L.I_KIND]
    for j in range(6):
        channel_state_rates(law, kind, x, r, j, gi, dx)
    if gi[L.G_AW] > 0.0 and (kind == L.K_NSTSTSM or kind == L.K_STSM):
        # conditional integration: z (which adds to the input of rows z, phi, theta, psi) holds still
        # where the limits cut that input and z' would push it further out
        for a in range(4):
            if held[i, L.H_SAT + a] * dx[L.ZI + 2 + a] > 0.0:
                dx[L.ZI + 2 + a] = 0.0
    # attitude command filter
    for a in range(2):
        base = L.FILT + L.FILT_STRIDE * a
        cmd = held[i, L.H_ATTCMD + a]
        if ci[i, L.I_FILT] == L.F_LINEAR:
            dx[base + L.FILT_Y0], dx[base + L.FILT_Y1] = linear_filter_rates(
                x[base + L.FILT_Y0], x[base + L.FILT_Y1], cmd, gi[L.G_FWN], gi[L.G_FZ])
            dx[base + L.FILT_Y2] = 0.0
        else:
            dx[base + L.FILT_Y0], dx[base + L.FILT_Y1], dx[base + L.FILT_Y2] = levant_rates(
                x[base + L.FILT_Y0], x[base + L.FILT_Y1], x[base + L.FILT_Y2], cmd, gi[L.G_FL])
    if ci[i, L.I_LEADER] >= 0:
        follower_rates(i, X, ci, inputs.gains, rc, held, dx, wk)
    # a leader's formation states (POSE onwards) are not integrated (see ``active`` in run_one)


@jit
def copy2(src, dst):
    """``dst[:, :] = src`` as a plain loop (numba's generic slice assignment costs seconds to compile)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@jit
def stage_rows(src, dst, role):
    """``dst[i, :] = src[i, :]`` for the vehicles this call simulates (role R_RUN): the rows
    :func:`flush_records` writes out. (A split run's groups each staged every vehicle's
    rows before, three times the copying of the paper's formation.)"""
    for i in range(src.shape[0]):
        if role[i] == L.R_RUN:
            for j in range(src.shape[1]):
                dst[i, j] = src[i, j]


#: Signals written together by :func:`flush_records` (the best of 4, 8, 16, 32, 64: docs/performance.md).
FLUSH_BAND = 16


@jit
def flush_records(stage, dst, ir0, n, role):
    """``dst[:, :, ir0 + r] = stage[r]`` for the ``n`` staged records ``r < n``.

    The recordings are column-major, (V, width, time), so each recorded signal is one
    contiguous series (exports and metrics read them without copying). Writing one
    record straight into them touches a cache line and a page per signal (over 100 a
    step). Records are staged row-major in a small block and written out a block at a
    time, ``n`` contiguous values per signal (docs/performance.md, "recordings").

    The copy runs over bands of :data:`FLUSH_BAND` signals: within a band, record by record,
    each record's values read contiguously and each signal's series written in sequence, so
    16 output streams are open at a time, where reading a signal down the stage would read one
    cache line of the stage per value.
    """
    nw = dst.shape[1]
    for i in range(dst.shape[0]):
        if role[i] != L.R_RUN:  # another call records it (and may be writing its rows now)
            continue
        for j0 in range(0, nw, FLUSH_BAND):
            j1 = min(nw, j0 + FLUSH_BAND)
            for r in range(n):
                for j in range(j0, j1):
                    dst[i, j, ir0 + r] = stage[r, i, j]


@jit
def summarise(t, X, aux, summ, band, t_steady, role):
    """Update the online summary (:data:`formflight.sim.layout.M_TOUT` ...) after a controller update."""
    for i in range(X.shape[0]):
        if role[i] != L.R_RUN:
            continue
        e2 = 0.0
        for a in range(3):
            e = X[i, L.PX + a] - aux[i, L.A_RP + a]
            e2 += e * e
            if abs(e) > band:
                summ[i, L.M_TOUT + a] = t
        summ[i, L.M_U1PK] = max(summ[i, L.M_U1PK], abs(aux[i, L.A_U]))
        for a in range(3):
            summ[i, L.M_TQPK + a] = max(summ[i, L.M_TQPK + a], abs(aux[i, L.A_U + 1 + a]))
        if t >= t_steady:
            en = math.sqrt(e2)
            summ[i, L.M_SSMAX] = max(summ[i, L.M_SSMAX], en)
            summ[i, L.M_SSSQ] += e2
            summ[i, L.M_SSN] += 1.0
            ea = 0.0
            for a in range(2):
                d = X[i, L.PHI + a] - aux[i, L.A_AR + a]
                ea += d * d
            summ[i, L.M_ATTMAX] = max(summ[i, L.M_ATTMAX], math.sqrt(ea))


@jit
def state_ok(X, bound, active):
    """True when every integrated state is finite and within the bound (a branch-free scan)."""
    nan_probe = 0.0
    peak = 0.0
    for i in range(X.shape[0]):
        for j in range(active[i]):
            v = X[i, j]
            nan_probe += v * 0.0  # NaN if any state is inf or NaN
            peak = max(peak, abs(v))
    return nan_probe == 0.0 and peak <= bound


@jit
def locate_divergence(X, bound, step, status):
    """Record the first offending (vehicle, state) and why, in ``status``."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            v = X[i, j]
            if not math.isfinite(v) or abs(v) > bound:
                status[0] = L.S_NONFINITE if not math.isfinite(v) else L.S_BOUND
                status[1] = step
                status[2] = i
                status[3] = j
                return


@jit
def tape_exchange(k, st, Y, role, tslot, tape):
    """The leader-facing states at step k, RK4 stage st (``Y``: the state X at st = 0, the stage
    state after): a vehicle simulated here with a tape slot writes them to row ``k % rows`` of
    the tape (a ring; the engine keeps writers and readers within it), slot ``tslot[i]``, stage
    st; a replayed leader has them read back into ``Y`` (see :func:`run_one`)."""
    row = k % tape.shape[0]
    for i in range(Y.shape[0]):
        slot = tslot[i]
        if slot >= 0:
            if role[i] == L.R_RUN:
                for q in range(L.NT):
                    tape[row, st, slot, q] = Y[i, L.TAPE_STATES[q]]
            elif role[i] == L.R_REPLAY:
                for q in range(L.NT):
                    Y[i, L.TAPE_STATES[q]] = tape[row, st, slot, q]


@intrinsic
def borrow(typingctx, arr):
    """A view of ``arr`` without a reference count (its meminfo and parent left null).

    Array slices taken in a compiled loop carry the parent's meminfo, and every view the
    inlined kernel takes of them then costs an atomic reference-count update (about half the
    step's time: docs/performance.md, "reference counts"); numba's parallel loops hand slices
    without. Valid
    while the caller holds ``arr``, as every caller of :func:`run_one` does for the whole call.
    """

    def codegen(context, builder, signature, args):
        src = context.make_array(signature.args[0])(context, builder, value=args[0])
        out = context.make_array(signature.return_type)(context, builder)
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        out.parent = cgutils.get_null_value(out.parent.type)
        out.nitems = src.nitems
        out.itemsize = src.itemsize
        out.data = src.data
        out.shape = src.shape
        out.strides = src.strides
        return out._getvalue()

    return arr(arr), codegen


@jit_inline
def borrowed_inputs(inputs):
    """``inputs`` with every array re-viewed through :func:`borrow`."""
    return Inputs(borrow(inputs.true_params), borrow(inputs.model_params), borrow(inputs.settings),
                  borrow(inputs.gains), borrow(inputs.reference), borrow(inputs.disturbance), borrow(inputs.sampled))


@jit
def run_one(state, inputs, schedule, recording, scratch, split):
    """:func:`run_one_law` for runs whose vehicles fly built-in laws only (the ahead-of-time module's entry)."""
    run_one_law(None, state, inputs, schedule, recording, scratch, split)


@jit
def run_one_law(law, state, inputs, schedule, recording, scratch, split):
    """Advance one run (bundles of :mod:`formflight.sim.bundles`) from global step ``schedule.k0``
    to ``schedule.k1`` (records at multiples of ``record_every``, k1 included if final).

    Each inlined piece (time cache, controller update, derivative) has a single call site,
    inside a loop over RK4 stages, which keeps the compiled code (and compile time) small.
    The scratch arrays come from the caller: slices of arrays handed in by the threaded
    driver carry no reference counts, arrays allocated here would. ``split.active[i]`` is
    the number of states vehicle i integrates (followers carry the formation states, leaders
    do not).

    Every array is first re-viewed through :func:`borrow`, so that the views the inlined
    pieces take of them carry no reference counts, whether the caller is Python (single
    runs, one call per run) or :func:`run_range` (a batch's per-run slices). One compiled
    function serves both.

    ``split.role[i]`` (:data:`formflight.sim.layout.R_RUN` ...) says whether vehicle i is
    simulated in this call; a follower reads nothing of its leader but the leader-facing
    states (:data:`formflight.sim.layout.TAPE_STATES`), so a formation run can be split by
    level: a call that simulates the leaders writes those states at every step and stage to
    the tape (slot ``split.tape_slot[i]`` >= 0), a later call simulates their followers with
    the leaders replayed from it. Every value a vehicle computes is then the one the whole
    run computes. A batch passes every role R_RUN, every slot -1 and an empty tape.

    ``law`` is the registered law's ``(term, rates)`` as compiled C callbacks
    (:meth:`formflight.control.registry.RegisteredLaw.compiled`) where a vehicle flies one, else
    None: numba compiles one version for None (the built-in laws only, exactly the code without
    this argument) and one for any pair of callbacks, which every registered law shares.
    """
    X, held, status, summ = borrow(state.x), borrow(state.held), borrow(state.status), borrow(state.summary)
    inputs = borrowed_inputs(inputs)
    rec_state, rec_aux = borrow(recording.state), borrow(recording.aux)
    wk, aux, held_scratch, kk, xs = borrow(scratch.work), borrow(scratch.aux), borrow(scratch.held), \
        borrow(scratch.rates), borrow(scratch.stage)
    dc, rc, stage_state, stage_aux = borrow(scratch.disturbance), borrow(scratch.reference), \
        borrow(scratch.staged_state), borrow(scratch.staged_aux)
    active, role, tslot, tape = borrow(split.active), borrow(split.role), borrow(split.tape_slot), borrow(split.tape)
    dt = schedule.dt
    k0, k1, nsteps = schedule.k0, schedule.k1, schedule.n_steps
    ctrl_every, rec_every = schedule.control_every, schedule.record_every
    taped = tape.shape[0] > 0
    nv = X.shape[0]
    rk4 = schedule.method == 0
    n_stage = 4 if rk4 else 1
    n_times = 3 if rk4 else 1
    have_now = False  # RK4: the previous step's t + dt entry serves as this step's t
    pending = 0  # records staged in stage_state / stage_aux, the first of them record ir0
    ir0 = 0
    for k in range(k0, k1 + 1):
        if k == k1 and k1 != nsteps:
            break
        t = k * dt
        hidx = 2 * k
        if taped:
            tape_exchange(k, 0, X, role, tslot, tape)
        for c in range(1 if have_now else 0, n_times):  # t, t + dt/2, t + dt
            # (k + c/2) dt, not t + c dt/2: the t + dt entry reused at the next step is then exactly
            # that step's t, so where a call's chunk of steps begins changes no bit of the run
            fill_time_cache((k + 0.5 * c) * dt, hidx + c, inputs, dc[c], rc[c], role)
        control = k % ctrl_every == 0
        record = k % rec_every == 0
        if control or record:
            if not control:  # a recording between updates: evaluate the law without applying it
                copy2(held, held_scratch)
            target = held if control else held_scratch
            for i in range(nv):
                if role[i] == L.R_RUN:
                    vehicle_update(law, i, X, inputs, dc[0], rc[0], target, aux, wk)
            if control:
                summarise(t, X, aux, summ, schedule.band, schedule.t_steady, role)
            if record:
                if not control:
                    record_held(held, aux)
                if pending == 0:
                    ir0 = k // rec_every
                stage_rows(X, stage_state[pending], role)
                stage_rows(aux, stage_aux[pending], role)
                pending += 1
                if pending == stage_state.shape[0]:
                    flush_records(stage_state, rec_state, ir0, pending, role)
                    flush_records(stage_aux, rec_aux, ir0, pending, role)
                    pending = 0
        if k == nsteps:
            break
        for st in range(n_stage):
            if st == 0:
                copy2(X, xs)
                tc = 0
            else:
                h = dt if st == 3 else 0.5 * dt
                tc = 2 if st == 3 else 1
                for i in range(nv):
                    for j in range(active[i]):
                        xs[i, j] = X[i, j] + h * kk[st - 1, i, j]
                if taped:
                    tape_exchange(k, st, xs, role, tslot, tape)
            dX = kk[st]
            dct = dc[tc]
            rct = rc[tc]
            for i in range(nv):
                if role[i] == L.R_RUN:
                    vehicle_derivative(law, i, xs, inputs, dct, rct, held, dX, wk)
        if rk4:
            for i in range(nv):
                for j in range(active[i]):
                    X[i, j] += dt / 6.0 * (kk[0, i, j] + 2.0 * kk[1, i, j] + 2.0 * kk[2, i, j] + kk[3, i, j])
            copy2(dc[2], dc[0])
            copy2(rc[2], rc[0])
            have_now = True
        else:
            for i in range(nv):
                for j in range(active[i]):
                    X[i, j] += dt * kk[0, i, j]
        if not state_ok(X, schedule.bound, active):
            locate_divergence(X, schedule.bound, k + 1, status)
            break
    if pending > 0:  # the records still staged (end of the call, or a divergence)
        flush_records(stage_state, rec_state, ir0, pending, role)
        flush_records(stage_aux, rec_aux, ir0, pending, role)


@jit
def record_held(held, aux):
    """A record between updates shows the outputs applied (held), not the law evaluated for it."""
    for i in range(held.shape[0]):
        for a in range(4):
            aux[i, L.A_U + a] = held[i, L.H_U + a]
        for a in range(3):
            aux[i, L.A_V + a] = held[i, L.H_V + a]
            aux[i, L.A_UM + a] = held[i, L.H_UM + a]
        aux[i, L.A_ATTCMD] = held[i, L.H_ATTCMD]
        aux[i, L.A_ATTCMD + 1] = held[i, L.H_ATTCMD + 1]


@jit
def tracking_step(t_ref, h, vehicle, inputs):
    """:func:`tracking_step_law` for a vehicle flying a built-in law (the ahead-of-time module's entry)."""
    tracking_step_law(None, t_ref, h, vehicle, inputs)


@jit
def tracking_step_law(law, t_ref, h, vehicle, inputs):
    """One call of :meth:`formflight.sim.stepwise.TrackingController.update` on its one vehicle.

    ``vehicle`` is a :class:`formflight.sim.bundles.Stepwise`, ``inputs`` the vehicle's
    :class:`formflight.sim.bundles.Inputs` (its model parameters as the true ones). The time cache
    at ``t_ref``, then :func:`vehicle_step_law` on vehicle 0. A plain compiled function (not
    inlined), so that the ahead-of-time module (:mod:`formflight.build`) exports it with the
    project's options.
    """
    fill_time_cache(t_ref, 0, inputs, vehicle.disturbance, vehicle.reference, vehicle.role)
    vehicle_step_law(law, 0, h, vehicle, inputs)


@jit
def vehicle_step_law(law, i, h, vehicle, inputs):
    """The sampled controller's update of vehicle i of ``vehicle`` (a :class:`formflight.sim.bundles.Stepwise`
    whose time cache is filled): for ``h > 0``, the internal states (observer (21), integrators z of
    (34), command filter, actuator, and a follower's formation states of (54)-(55)) advanced by
    forward Euler over h, ``X[i, 12:] += h * X'[i, 12:]``, with the measured plant states already in
    ``X[:, :12]`` and the command held since the previous call; then the controller update
    (33)-(34), (4) (a follower's formation law (54)-(55) first, against its leader's row of X),
    whose outputs land in ``held[i]``."""
    X, dX, wk = vehicle.x, vehicle.rates, vehicle.work
    if h > 0.0:
        for j in range(dX.shape[1]):
            dX[i, j] = 0.0
        vehicle_derivative(law, i, X, inputs, vehicle.disturbance, vehicle.reference, vehicle.held, dX, wk)
        for j in range(L.NPLANT, X.shape[1]):
            X[i, j] += h * dX[i, j]
    vehicle_update(law, i, X, inputs, vehicle.disturbance, vehicle.reference, vehicle.held, vehicle.aux, wk)


@jit
def run_range(b0, b1, state, inputs, schedule, recording, scratch, split):
    """:func:`run_range_law` for batches of built-in laws only (the ahead-of-time module's entry)."""
    run_range_law(None, b0, b1, state, inputs, schedule, recording, scratch, split)


@jit
def run_range_law(law, b0, b1, state, inputs, schedule, recording, scratch, split):
    """Advance runs b0 to b1 - 1 of a batch, one after another, on the calling thread; runs that
    diverged are left as they are.

    The bundles are :func:`run_one`'s, the per-run arrays with a leading run axis. The engine
    shares a batch's runs out over Python threads, one range each (the kernel releases the
    GIL), with no parallel compilation; the same function serves the ahead-of-time build
    (:mod:`formflight.build`), which cannot hold a ``prange``.
    """
    for b in range(b0, b1):
        if state.status[b, 0] == L.S_OK:
            run_one_law(law, RunState(state.x[b], state.held[b], state.status[b], state.summary[b]),
                    Inputs(inputs.true_params[b], inputs.model_params[b], inputs.settings, inputs.gains[b],
                           inputs.reference[b], inputs.disturbance[b], inputs.sampled),
                    schedule, Recording(recording.state[b], recording.aux[b]),
                    Scratch(scratch.work[b], scratch.aux[b], scratch.held[b], scratch.rates[b], scratch.stage[b],
                            scratch.disturbance[b], scratch.reference[b], scratch.staged_state[b],
                            scratch.staged_aux[b]),
                    split)
