"""The batched kernel: a batch's single-vehicle runs advanced several at a time, one per SIMD lane.

:func:`formflight.sim.kernel.run_one` advances one run at a time in scalar code; its 30 ``pow``
and 19 sin/cos calls per vehicle-step are libm calls, and a loop that contains a call is not
vectorised. Here :data:`W` runs of a batch advance together: their states are held as a
structure of arrays (``Z[row, lane]``, one row per state, gain or intermediate value, one column
per run), every piece of the closed loop is a loop over the lanes innermost, and the powers
and the attitude's sines and cosines come from :mod:`formflight.sim.vecmath`, plain arithmetic
that LLVM vectorises. Every equation is the one the scalar kernel evaluates, written once:
each loop body calls the model's and the laws' scalar functions
(:mod:`formflight.model.dynamics`, :mod:`formflight.model.observers`,
:mod:`formflight.control.laws`, :mod:`formflight.control.filters`,
:mod:`formflight.model.trajectories`, :mod:`formflight.model.disturbances`), handing them the
powers, sines and cosines computed by :mod:`formflight.sim.vecmath` where the scalar kernel
takes libm's. What the lanes hold:

* plant (1)-(2) with the true parameters, observer (21) with the model's and the applied
  input, the integrators ``z' = -k2 sign(s)`` of (34) with the scalar kernel's pow-free sign
  test, the linear attitude command filter, an actuator lag when set;
* the NSTSTSM update (33)-(34) on the position rows, attitude extraction (4) (the scalar
  :func:`formflight.model.dynamics.attitude_from_virtual` itself, per lane: libm's asin and atan, see
  below), the attitude rows, the limits;
* RK4 or Euler, the zero-order hold, the online summary, the records, divergence checks.

The time cache (references, disturbances) is computed per lane by the scalar kernel's own
:func:`formflight.sim.kernel.fill_time_cache`, a block of steps at a time. Rare cases where the
scalar kernel takes a different branch (an error between 0 and 1e-100, a sign test within its
margin) are recomputed per lane by the scalar functions themselves.

What differs is round-off: :mod:`formflight.sim.vecmath` is within 1-3 ulp of libm, not equal to
it. ``tests/test_lanes.py`` holds the two kernels to 1e-9 m and 1e-9 rad on the trajectories of
experiment 1 and of a disturbed Monte Carlo over 20 s, and to stated tolerances on their
summaries. The loop is discontinuous, though: a round-off difference that flips one switching
decision moves a run by far more, as a nudge of 1e-15 m to the initial state of the scalar
kernel itself does. Attitude extraction (4) therefore keeps libm's asin and atan, per lane
(docs/performance.md, "the lanes against the scalar kernel").

Which batches qualify: :func:`formflight.sim.engine.lanes_unfit`; the engine falls back to the
scalar kernel for every other batch, and ``simulate_batch(..., lanes=False)`` forces it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..control.filters import linear_filter_rates
from ..control.laws import (
    TINY,
    complementary_power,
    equivalent_control,
    integrator_rate_of_errors,
    law_term,
    nststsm_integrator_shortcut,
    nststsm_surface,
    nststsm_term,
    saturate,
    signed_from_power,
)
from ..core.jit import jit, jit_inline
from ..model.disturbances import add_segment, segment_active
from ..model.dynamics import (
    attitude_from_virtual,
    first_order_actuator,
    plant_acceleration,
    rotational_drift,
    thrust_acceleration,
    thrust_direction_trig,
    torque_acceleration,
    translational_drift,
)
from ..model.observers import DIRECT_BELOW, observer_rates, observer_rates_from_phis, phis_from_power
from ..model.signed_powers import super_twisting
from ..model.trajectories import axis_state
from . import layout as L
from .kernel import locate_divergence, state_ok
from .vecmath import power, prefer_512_bit_vectors, sin_cos

#: Runs per group (:data:`formflight.sim.layout.LANES`).
W = L.LANES
#: Steps per block of the time cache (2 TB + 1 half-step times per block).
TB = 64

# rows of the lane array Z (one column per lane)
Z_S = 0  # state (NS)
Z_KD = Z_S + L.NS  # the rates of the current stage (NS)
Z_ACC = Z_KD + L.NS  # RK4: k1 + 2 k2 + 2 k3 + k4, summed stage by stage (NS)
Z_XS = Z_ACC + L.NS  # stage state (NS)
Z_PP = Z_XS + L.NS  # true parameters (NP)
Z_MP = Z_PP + L.NP  # model parameters (NP)
Z_G = Z_MP + L.NP  # gains (NG)
Z_REP = Z_G + L.NG  # per-lane gains repeated on six rows, so that a loop runs flat over (channel, lane):
R_GD = Z_REP  # 6: the observer's gamma_d
R_P = Z_REP + 6  # 6: NSTSTSM p1
R_Q = Z_REP + 12  # 6: q1
R_PQ = Z_REP + 18  # 6: p1/q1
Z_H = Z_REP + 24  # held outputs (NH)
Z_HS = Z_H + L.NH  # held outputs of an update that is not applied (NH)
Z_A = Z_HS + L.NH  # auxiliary signals of the last update (NA)
Z_M = Z_A + L.NA  # online summary (NM)
Z_C = Z_M + L.NM  # the time cache at the time of the current stage or update (NC)
Z_FIX = Z_C + 18  # 6: 1.0 where a lane's channel is left to the scalar function
Z_T = Z_FIX + 6  # temporaries
T_UA = 0  # 4: delivered inputs
T_R = 4  # 3: thrust direction
T_F = 7  # 6: model drift f, then f + b u
T_B = 13  # 6: model input gains b
T_AR = 19  # NAR: attitude reference
T_E1 = 28  # 6: e1 of the six channels
T_E2 = 34  # 6: e2
T_W = 40  # 3: law terms w
T_SIN = 43  # 3: sin of phi, theta, psi
T_COS = 46  # 3: their cos
NT_ROWS = 49
NZ = Z_T + NT_ROWS
#: time-cache fields of one half-step time: the disturbance (6), then the trajectory reference (NREF_TRAJECTORY)
C_DIST = 0
C_REF = 6
NC = C_REF + L.NREF_TRAJECTORY


class LaneScratch(NamedTuple):
    """The lanes' own work arrays (allocated once per :func:`run_range_lanes` call)."""

    z: np.ndarray  # (NZ * W,): the lane array, row r of lane l at r * W + l
    time_block: np.ndarray  # ((2 TB + 1) * NC * W,): the time cache of a block of steps
    time_params: np.ndarray  # the lanes' disturbance segments and reference axes, one column per lane
    waves: np.ndarray  # int: 1 where some lane has a sine on that segment or axis
    live: np.ndarray  # bool (W,): lanes whose runs have not diverged
    one_state: np.ndarray  # (1, NS): one lane's state, for the scalar kernel's divergence test
    active: np.ndarray  # int (1,): the states that test covers
    lanes: np.ndarray  # int (W,): the batch run of each lane


@jit
def lane_time_block(nl, kb, schedule, sampled, P2, n_seg, waves, TC):
    """The time cache of every lane at the half-step times of steps kb to kb + TB into ``TC``:
    :func:`formflight.sim.kernel.fill_time_cache` for one vehicle without a leader, with the sines
    from :func:`formflight.sim.vecmath.sin_cos` so that each loop over the lanes vectorises.

    Per channel j, the disturbance segments active at t
    (:func:`formflight.model.disturbances.add_segment`) plus the sampled callable (``sampled``,
    the batch's one); per axis, :func:`formflight.model.trajectories.axis_state`. ``P2`` holds
    every lane's parameters; ``waves[r]`` is 0 where no lane has a sine on segment (or axis) r,
    whose sine is then not computed (the scalar kernel skips it too, lane by lane).
    """
    prefer_512_bit_vectors()  # (a function of its own: its loops as wide as run_group's)
    rbase = 6 * n_seg * L.ND
    for h in range(2 * TB + 1):
        kk = kb + h // 2
        c = h % 2
        if 2 * kk + c > 2 * schedule.n_steps:
            break
        t = (kk + 0.5 * c) * schedule.dt
        hidx = 2 * kk + c
        # views whose indices start at 0: with a run-time offset into an array, LLVM could not
        # prove an index non-negative (numba wraps negative ones) and gathered element by element
        tc = TC[h * NC * W:(h + 1) * NC * W]
        for j in range(6):
            for l in range(nl):
                tc[(C_DIST + j) * W + l] = 0.0
            for q in range(n_seg):
                r = (j * n_seg + q) * L.ND
                seg = P2[r * W:(r + L.ND) * W]
                if waves[j * n_seg + q] == 0:  # offsets only
                    for l in range(nl):
                        on = segment_active(t, seg[L.D_T0 * W + l], seg[L.D_T1 * W + l])
                        acc = tc[(C_DIST + j) * W + l]
                        off = seg[L.D_OFF * W + l]  # loaded outside the select: a load under a condition
                        tc[(C_DIST + j) * W + l] = add_segment(acc, on, off, 0.0, 0.0)  # is not vectorised
                    continue
                for l in range(nl):
                    on = segment_active(t, seg[L.D_T0 * W + l], seg[L.D_T1 * W + l])
                    sn, cs = sin_cos(seg[L.D_W * W + l] * t + seg[L.D_PH * W + l])
                    acc = tc[(C_DIST + j) * W + l]
                    off = seg[L.D_OFF * W + l]
                    amp = seg[L.D_AMP * W + l]
                    tc[(C_DIST + j) * W + l] = add_segment(acc, on, off, amp, sn)
            if sampled.shape[0] > 0:
                for l in range(nl):
                    tc[(C_DIST + j) * W + l] += sampled[hidx, 0, j]
        # the four axes one call each, with their slots literal: with the slots of value, rate and
        # acceleration chosen at run time, LLVM could not tell the three stores apart and kept the
        # loop scalar
        lane_axis(nl, t, P2[rbase * W:(rbase + L.NR) * W], waves[6 * n_seg], tc, L.REF_POS, 3)
        lane_axis(nl, t, P2[(rbase + L.NR) * W:(rbase + 2 * L.NR) * W], waves[6 * n_seg + 1], tc, L.REF_POS + 1, 3)
        lane_axis(nl, t, P2[(rbase + 2 * L.NR) * W:(rbase + 3 * L.NR) * W], waves[6 * n_seg + 2], tc, L.REF_POS + 2, 3)
        lane_axis(nl, t, P2[(rbase + 3 * L.NR) * W:(rbase + 4 * L.NR) * W], waves[6 * n_seg + 3], tc, L.REF_PSI, 1)


@jit_inline
def lane_axis(nl, t, ax, wave, tc, k, stride):
    """One reference axis of every lane at time t (:func:`formflight.model.trajectories.axis_state`):
    value, rate and acceleration into reference slots k, k + stride, k + 2 stride in ``tc``."""
    if wave == 0:  # polynomial only
        for l in range(nl):
            p, v, acc = axis_state(t, ax[L.R_C0 * W + l], ax[L.R_C1 * W + l], ax[L.R_C2 * W + l], 0.0, 0.0, 0.0, 0.0)
            tc[(C_REF + k) * W + l] = p + 0.0
            tc[(C_REF + k + stride) * W + l] = v
            tc[(C_REF + k + 2 * stride) * W + l] = acc
        return
    for l in range(nl):
        w = ax[L.R_W * W + l]
        sn, cs = sin_cos(w * t + ax[L.R_PH * W + l])
        p, v, acc = axis_state(t, ax[L.R_C0 * W + l], ax[L.R_C1 * W + l], ax[L.R_C2 * W + l], ax[L.R_A * W + l], w,
                               sn, cs)
        tc[(C_REF + k) * W + l] = p + 0.0
        tc[(C_REF + k + stride) * W + l] = v
        tc[(C_REF + k + 2 * stride) * W + l] = acc


@jit_inline
def lane_drift(Z, xs, P, l):
    """The drift f(x) of (5) of lane l (:func:`formflight.model.dynamics.translational_drift`,
    :func:`formflight.model.dynamics.rotational_drift`), state rows ``xs``, parameter rows ``P``."""
    kdm = Z[(P + L.P_KDM) * W + l]
    r_phi = Z[(xs + L.PHI_RATE) * W + l]
    r_theta = Z[(xs + L.THETA_RATE) * W + l]
    r_psi = Z[(xs + L.PSI_RATE) * W + l]
    return (translational_drift(kdm, Z[(xs + L.VX) * W + l]), translational_drift(kdm, Z[(xs + L.VY) * W + l]),
            translational_drift(kdm, Z[(xs + L.VZ) * W + l]),
            rotational_drift(r_phi, r_theta, r_psi, Z[(P + L.P_CX) * W + l], Z[(P + L.P_KTX) * W + l]),
            rotational_drift(r_theta, r_phi, r_psi, Z[(P + L.P_CY) * W + l], Z[(P + L.P_KTY) * W + l]),
            rotational_drift(r_psi, r_phi, r_theta, Z[(P + L.P_CZ) * W + l], Z[(P + L.P_KTZ) * W + l]))


@jit_inline
def lane_time(Z, nl, TC, hc):
    """Entry ``hc`` of the time-cache block ``TC`` into the rows ``Z_C``: the lane functions then read
    constant rows only."""
    src = TC[hc * NC * W:(hc + 1) * NC * W]  # a view: its indices start at 0 (a run-time offset into TC
    for i in range(NC * W):                  # made LLVM gather element by element)
        Z[Z_C * W + i] = src[i]


@jit
def lane_derivative(Z, nl, obs):
    """Rates ``Z[(ko + s) * W + l]`` of the states ``Z[(xs + s) * W + l]`` of every lane, at the time-cache
    entry in ``Z_C`` with the held outputs: :func:`formflight.sim.kernel.vehicle_derivative` for one
    vehicle without a leader, the NSTSTSM integrators and the linear filter.

    Every row it reads or writes is a constant (the stage state ``Z_XS``, the rates ``Z_KD``),
    so that LLVM sees the distance between any two of them and vectorises each loop over the
    lanes without run-time overlap checks (with a run-time row it did not).
    """
    prefer_512_bit_vectors()  # (a function of its own: its loops as wide as run_group's)
    xs = Z_XS
    ko = Z_KD
    t = Z_T
    for a in range(4):
        for l in range(nl):
            ua, rate = first_order_actuator(Z[(Z_H + L.H_U + a) * W + l], Z[(xs + L.ACT + a) * W + l],
                                            Z[(Z_G + L.G_TAU) * W + l])
            Z[(ko + L.ACT + a) * W + l] = rate
            Z[(t + T_UA + a) * W + l] = ua
    for i in range(3 * W):  # flat over (angle, lane): the rows of phi, theta, psi are contiguous
        sn, cs = sin_cos(Z[(xs + L.PHI) * W + i])
        Z[(t + T_SIN) * W + i] = sn
        Z[(t + T_COS) * W + i] = cs
    for l in range(nl):
        rx, ry, rz = thrust_direction_trig(Z[(t + T_SIN) * W + l], Z[(t + T_COS) * W + l],
                                           Z[(t + T_SIN + 1) * W + l], Z[(t + T_COS + 1) * W + l],
                                           Z[(t + T_SIN + 2) * W + l], Z[(t + T_COS + 2) * W + l])
        Z[(t + T_R) * W + l] = rx
        Z[(t + T_R + 1) * W + l] = ry
        Z[(t + T_R + 2) * W + l] = rz
    for pr in range(2):  # the plant with the true parameters, then the observer's model
        P = Z_PP if pr == 0 else Z_MP
        for l in range(nl):
            f0, f1, f2, f3, f4, f5 = lane_drift(Z, xs, P, l)
            b0, b1, b2 = thrust_acceleration(Z[(t + T_R) * W + l], Z[(t + T_R + 1) * W + l], Z[(t + T_R + 2) * W + l],
                                             Z[(t + T_UA) * W + l], Z[(P + L.P_INVM) * W + l], Z[(P + L.P_G) * W + l])
            b3, b4, b5 = torque_acceleration(Z[(t + T_UA + 1) * W + l], Z[(t + T_UA + 2) * W + l],
                                             Z[(t + T_UA + 3) * W + l], Z[(P + L.P_BX) * W + l],
                                             Z[(P + L.P_BY) * W + l], Z[(P + L.P_BZ) * W + l])
            if pr == 0:
                d = Z_C + C_DIST
                Z[(ko + L.X2) * W + l] = plant_acceleration(f0, b0, Z[d * W + l])
                Z[(ko + L.X2 + 1) * W + l] = plant_acceleration(f1, b1, Z[(d + 1) * W + l])
                Z[(ko + L.X2 + 2) * W + l] = plant_acceleration(f2, b2, Z[(d + 2) * W + l])
                Z[(ko + L.X2 + 3) * W + l] = plant_acceleration(f3, b3, Z[(d + 3) * W + l])
                Z[(ko + L.X2 + 4) * W + l] = plant_acceleration(f4, b4, Z[(d + 4) * W + l])
                Z[(ko + L.X2 + 5) * W + l] = plant_acceleration(f5, b5, Z[(d + 5) * W + l])
            else:
                Z[(t + T_F) * W + l] = f0 + b0
                Z[(t + T_F + 1) * W + l] = f1 + b1
                Z[(t + T_F + 2) * W + l] = f2 + b2
                Z[(t + T_F + 3) * W + l] = f3 + b3
                Z[(t + T_F + 4) * W + l] = f4 + b4
                Z[(t + T_F + 5) * W + l] = f5 + b5
    for j in range(6):
        for l in range(nl):
            Z[(ko + L.X1 + j) * W + l] = Z[(xs + L.X2 + j) * W + l]
    # observer (21), flat over (channel, lane) (a loop over channels around one over lanes is not
    # vectorised: the distance between rows then depends on the channel): phi1, phi2 from one
    # power; lanes with 0 < |e| < DIRECT_BELOW are left to observer_rates itself (``fixes``: whether
    # any is, an integer OR that vectorises, so that the scalar pass over the flags is skipped)
    fixes = 0
    for i in range(6 * W):
        gd = Z[R_GD * W + i]
        e = Z[(xs + L.XHAT) * W + i] - Z[(xs + L.X2) * W + i]
        ae = abs(e)
        tiny = ae < DIRECT_BELOW
        p1, p2 = phis_from_power(e, power(ae, gd), gd)
        p1 = 0.0 + e if tiny else p1  # e = 0: phi1 = phi2 = 0 + e, the direct form
        p2 = 0.0 + e if tiny else p2
        fix = tiny & (ae != 0.0)
        fixes |= int(fix)
        Z[Z_FIX * W + i] = 1.0 if fix else 0.0
        r1, r2 = observer_rates_from_phis(p1, p2, Z[(t + T_F) * W + i], Z[(xs + L.DHAT) * W + i],
                                          Z[(Z_G + L.G_KD1) * W + i], Z[(Z_G + L.G_KD2) * W + i])
        Z[(ko + L.XHAT) * W + i] = r1
        Z[(ko + L.DHAT) * W + i] = r2
    for i in range(6 * W if fixes != 0 else 0):
        if Z[Z_FIX * W + i] != 0.0:
            r1, r2 = observer_rates(Z[(xs + L.XHAT) * W + i], Z[(xs + L.X2) * W + i], Z[(t + T_F) * W + i],
                                    Z[(xs + L.DHAT) * W + i], Z[(Z_G + L.G_KD1) * W + i], Z[(Z_G + L.G_KD2) * W + i],
                                    Z[R_GD * W + i])
            Z[(ko + L.XHAT) * W + i] = r1
            Z[(ko + L.DHAT) * W + i] = r2
    # integrators z' = -k2 sign(s): the pow-free sign test, integrator_rate_of_errors itself where unsure
    lane_errors(Z, nl, xs)
    fixes = 0
    for i in range(6 * W):
        rate, sure = nststsm_integrator_shortcut(Z[(t + T_E1) * W + i], Z[(t + T_E2) * W + i],
                                                 Z[(Z_G + L.G_SURF) * W + i], Z[(Z_G + L.G_K2) * W + i],
                                                 Z[R_P * W + i], Z[R_Q * W + i])
        fixes |= int(not sure)
        Z[Z_FIX * W + i] = 0.0 if sure else 1.0
        Z[(ko + L.ZI) * W + i] = rate
    for i in range(6 * W if fixes != 0 else 0):
        if Z[Z_FIX * W + i] != 0.0:
            Z[(ko + L.ZI) * W + i] = integrator_rate_of_errors(
                L.K_NSTSTSM, Z[(t + T_E1) * W + i], Z[(t + T_E2) * W + i], Z[(Z_G + L.G_SURF) * W + i],
                Z[(Z_G + L.G_K2) * W + i], Z[R_PQ * W + i], Z[R_P * W + i], Z[R_Q * W + i], 0.0, 0.0, 0.0)
    # linear attitude command filter
    for a in range(2):
        base = L.FILT + L.FILT_STRIDE * a
        for l in range(nl):
            r0, r1 = linear_filter_rates(Z[(xs + base + L.FILT_Y0) * W + l], Z[(xs + base + L.FILT_Y1) * W + l],
                                         Z[(Z_H + L.H_ATTCMD + a) * W + l], Z[(Z_G + L.G_FWN) * W + l],
                                         Z[(Z_G + L.G_FZ) * W + l])
            Z[(ko + base + L.FILT_Y0) * W + l] = r0
            Z[(ko + base + L.FILT_Y1) * W + l] = r1
            Z[(ko + base + L.FILT_Y2) * W + l] = 0.0


@jit_inline
def lane_errors(Z, nl, xs):
    """Tracking errors e1, e2 of the six channels (:func:`formflight.sim.kernel.channel_errors`) into
    the temporaries: positions against the reference, roll and pitch against the filter, yaw
    against psi_d."""
    t = Z_T
    ref = Z_C + C_REF
    phi_filter = L.FILT
    theta_filter = L.FILT + L.FILT_STRIDE
    for l in range(nl):
        Z[(t + T_E1) * W + l] = Z[(xs + L.PX) * W + l] - Z[(ref + L.REF_POS) * W + l]
        Z[(t + T_E1 + 1) * W + l] = Z[(xs + L.PY) * W + l] - Z[(ref + L.REF_POS + 1) * W + l]
        Z[(t + T_E1 + 2) * W + l] = Z[(xs + L.PZ) * W + l] - Z[(ref + L.REF_POS + 2) * W + l]
        Z[(t + T_E2) * W + l] = Z[(xs + L.VX) * W + l] - Z[(ref + L.REF_VEL) * W + l]
        Z[(t + T_E2 + 1) * W + l] = Z[(xs + L.VY) * W + l] - Z[(ref + L.REF_VEL + 1) * W + l]
        Z[(t + T_E2 + 2) * W + l] = Z[(xs + L.VZ) * W + l] - Z[(ref + L.REF_VEL + 2) * W + l]
        Z[(t + T_E1 + 3) * W + l] = Z[(xs + L.PHI) * W + l] - Z[(xs + phi_filter + L.FILT_Y0) * W + l]
        Z[(t + T_E2 + 3) * W + l] = Z[(xs + L.PHI_RATE) * W + l] - Z[(xs + phi_filter + L.FILT_Y1) * W + l]
        Z[(t + T_E1 + 4) * W + l] = Z[(xs + L.THETA) * W + l] - Z[(xs + theta_filter + L.FILT_Y0) * W + l]
        Z[(t + T_E2 + 4) * W + l] = Z[(xs + L.THETA_RATE) * W + l] - Z[(xs + theta_filter + L.FILT_Y1) * W + l]
        Z[(t + T_E1 + 5) * W + l] = Z[(xs + L.PSI) * W + l] - Z[(ref + L.REF_PSI) * W + l]
        Z[(t + T_E2 + 5) * W + l] = Z[(xs + L.PSI_RATE) * W + l] - Z[(ref + L.REF_PSI_RATE) * W + l]


@jit_inline
def lane_law_terms(Z, nl, j0, hrow, obs):
    """The NSTSTSM law (33)-(34) on channels j0 to j0 + 2 (:func:`formflight.control.laws.nststsm_surface`,
    :func:`formflight.control.laws.nststsm_term`, one power, no band) and what the update makes of
    it (:func:`formflight.control.laws.equivalent_control`): the virtual control (position rows)
    or the inputs u2-u4 (attitude rows, within their limits), into the held row ``hrow``."""
    t = Z_T
    fixes = 0  # whether any lane's channel is left to law_term (as in lane_derivative)
    for i in range(3 * W):  # flat over (channel j0 + a, lane)
        e1 = Z[(t + T_E1 + j0) * W + i]
        e2 = Z[(t + T_E2 + j0) * W + i]
        c = Z[(Z_G + L.G_SURF + j0) * W + i]
        pq = Z[R_PQ * W + i]
        ae = abs(e2)
        pw = power(ae, pq)
        sg = signed_from_power(e2, pw)
        lin = complementary_power(e2, ae, pw) if ae > TINY else 0.0
        fix = (ae != 0.0) & (ae <= TINY)
        fixes |= int(fix)
        Z[Z_FIX * W + i] = 1.0 if fix else 0.0
        s = nststsm_surface(e1, sg, c)
        st = super_twisting(s, Z[(Z_G + L.G_K3 + j0) * W + i])
        Z[(Z_A + L.A_S + j0) * W + i] = s
        Z[(t + T_W) * W + i] = nststsm_term(lin, st, Z[(Z_S + L.ZI + j0) * W + i], c, Z[(Z_G + L.G_K1 + j0) * W + i],
                                            pq)
    for i in range(3 * W if fixes != 0 else 0):  # 0 < |e2| <= 1e-100: law_term itself
        if Z[Z_FIX * W + i] != 0.0:
            w, s = law_term(L.K_NSTSTSM, Z[(t + T_E1 + j0) * W + i], Z[(t + T_E2 + j0) * W + i],
                            Z[(Z_S + L.ZI + j0) * W + i], Z[(Z_G + L.G_SURF + j0) * W + i],
                            Z[(Z_G + L.G_K1 + j0) * W + i], Z[(Z_G + L.G_K2 + j0) * W + i],
                            Z[(Z_G + L.G_K3 + j0) * W + i], Z[R_PQ * W + i], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            Z[(Z_A + L.A_S + j0) * W + i] = s
            Z[(t + T_W) * W + i] = w
    if j0 == 0:
        for a in range(3):
            for l in range(nl):
                Z[(hrow + L.H_V + a) * W + l] = equivalent_control(
                    Z[(t + T_F + a) * W + l], Z[(Z_C + C_REF + L.REF_ACC + a) * W + l],
                    obs * Z[(Z_S + L.DHAT + a) * W + l], Z[(t + T_W + a) * W + l])
    else:
        for a in range(3):
            j = 3 + a
            for l in range(nl):
                acc = Z[(t + T_AR + L.AR_ACC + a) * W + l] if a < 2 else Z[(Z_C + C_REF + L.REF_PSI_ACC) * W + l]
                u = equivalent_control(Z[(t + T_F + j) * W + l], acc, obs * Z[(Z_S + L.DHAT + j) * W + l],
                                       Z[(t + T_W + a) * W + l]) / Z[(t + T_B + j) * W + l]
                lim = Z[(Z_G + L.G_U23MAX) * W + l] if a < 2 else Z[(Z_G + L.G_U4MAX) * W + l]
                Z[(hrow + L.H_U + 1 + a) * W + l] = saturate(u, -lim, lim)


@jit
def lane_update(Z, nl, obs):
    """The controller update of every lane (:func:`formflight.sim.kernel.vehicle_update` for one vehicle
    without a leader): held outputs into ``Z_H``, auxiliary signals into ``Z_A``."""
    prefer_512_bit_vectors()  # (a function of its own: its loops as wide as run_group's)
    hrow = Z_H
    t = Z_T
    ref = Z_C + C_REF
    for l in range(nl):  # model drift f and input gains b (the update's, from the model parameters)
        f0, f1, f2, f3, f4, f5 = lane_drift(Z, Z_S, Z_MP, l)
        Z[(t + T_F) * W + l] = f0
        Z[(t + T_F + 1) * W + l] = f1
        Z[(t + T_F + 2) * W + l] = f2
        Z[(t + T_F + 3) * W + l] = f3
        Z[(t + T_F + 4) * W + l] = f4
        Z[(t + T_F + 5) * W + l] = f5
        Z[(t + T_B) * W + l] = 1.0
        Z[(t + T_B + 1) * W + l] = 1.0
        Z[(t + T_B + 2) * W + l] = 1.0
        Z[(t + T_B + 3) * W + l] = Z[(Z_MP + L.P_BX) * W + l]
        Z[(t + T_B + 4) * W + l] = Z[(Z_MP + L.P_BY) * W + l]
        Z[(t + T_B + 5) * W + l] = Z[(Z_MP + L.P_BZ) * W + l]
    lane_errors(Z, nl, Z_S)
    lane_law_terms(Z, nl, 0, hrow, obs)
    for l in range(nl):  # attitude extraction (4): the scalar function itself, per lane (libm's asin, atan)
        ux = Z[(hrow + L.H_V) * W + l]
        uy = Z[(hrow + L.H_V + 1) * W + l]
        uz = Z[(hrow + L.H_V + 2) * W + l]
        u1, phd, thd = attitude_from_virtual(ux, uy, uz, Z[(ref + L.REF_PSI) * W + l], Z[(Z_MP + L.P_M) * W + l],
                                             Z[(Z_MP + L.P_G) * W + l], Z[(Z_G + L.G_TILT) * W + l],
                                             Z[(Z_G + L.G_UZF) * W + l])
        Z[(hrow + L.H_U) * W + l] = saturate(u1, Z[(Z_G + L.G_U1MIN) * W + l], Z[(Z_G + L.G_U1MAX) * W + l])
        Z[(hrow + L.H_ATTCMD) * W + l] = phd
        Z[(hrow + L.H_ATTCMD + 1) * W + l] = thd
    for a in range(2):  # the linear filter's reference: its states, and y0'' from the new command
        base = L.FILT + L.FILT_STRIDE * a
        for l in range(nl):
            y1 = Z[(Z_S + base + L.FILT_Y1) * W + l]
            Z[(t + T_AR + L.AR_RATE + a) * W + l] = y1
            Z[(t + T_AR + L.AR_ACC + a) * W + l] = linear_filter_rates(
                Z[(Z_S + base + L.FILT_Y0) * W + l], y1, Z[(hrow + L.H_ATTCMD + a) * W + l],
                Z[(Z_G + L.G_FWN) * W + l], Z[(Z_G + L.G_FZ) * W + l])[1]
    # the attitude rows (their errors against the same filter states and psi_d, computed above)
    for a in range(3):
        for l in range(nl):
            Z[(Z_A + L.A_V + a) * W + l] = Z[(hrow + L.H_V + a) * W + l]
            Z[(Z_A + L.A_RP + a) * W + l] = Z[(ref + L.REF_POS + a) * W + l]
            Z[(Z_A + L.A_RV + a) * W + l] = Z[(ref + L.REF_VEL + a) * W + l]
            Z[(Z_A + L.A_RA + a) * W + l] = Z[(ref + L.REF_ACC + a) * W + l]
    for a in range(2):
        base = L.FILT + L.FILT_STRIDE * a
        for l in range(nl):
            Z[(Z_A + L.A_AR + a) * W + l] = Z[(Z_S + base + L.FILT_Y0) * W + l]
            Z[(Z_A + L.A_ARV + a) * W + l] = Z[(t + T_AR + L.AR_RATE + a) * W + l]
            Z[(Z_A + L.A_ARA + a) * W + l] = Z[(t + T_AR + L.AR_ACC + a) * W + l]
    for l in range(nl):
        Z[(Z_A + L.A_AR + 2) * W + l] = Z[(ref + L.REF_PSI) * W + l]
        Z[(Z_A + L.A_ARV + 2) * W + l] = Z[(ref + L.REF_PSI_RATE) * W + l]
        Z[(Z_A + L.A_ARA + 2) * W + l] = Z[(ref + L.REF_PSI_ACC) * W + l]
    lane_law_terms(Z, nl, 3, hrow, obs)
    for l in range(nl):
        for a in range(4):
            Z[(Z_A + L.A_U + a) * W + l] = Z[(hrow + L.H_U + a) * W + l]
        Z[(Z_A + L.A_ATTCMD) * W + l] = Z[(hrow + L.H_ATTCMD) * W + l]
        Z[(Z_A + L.A_ATTCMD + 1) * W + l] = Z[(hrow + L.H_ATTCMD + 1) * W + l]
        for j in range(6):
            Z[(Z_A + L.A_D + j) * W + l] = Z[(Z_C + C_DIST + j) * W + l]


@jit_inline
def lane_summarise(Z, nl, t, band, t_steady, live):
    """:func:`formflight.sim.kernel.summarise` for every live lane."""
    for l in range(nl):
        if not live[l]:
            continue
        e2 = 0.0
        for a in range(3):
            e = Z[(Z_S + L.PX + a) * W + l] - Z[(Z_A + L.A_RP + a) * W + l]
            e2 += e * e
            if abs(e) > band:
                Z[(Z_M + L.M_TOUT + a) * W + l] = t
        Z[(Z_M + L.M_U1PK) * W + l] = max(Z[(Z_M + L.M_U1PK) * W + l], abs(Z[(Z_A + L.A_U) * W + l]))
        for a in range(3):
            Z[(Z_M + L.M_TQPK + a) * W + l] = max(Z[(Z_M + L.M_TQPK + a) * W + l], abs(Z[(Z_A + L.A_U + 1 + a) * W + l]))
        if t >= t_steady:
            en = math.sqrt(e2)
            Z[(Z_M + L.M_SSMAX) * W + l] = max(Z[(Z_M + L.M_SSMAX) * W + l], en)
            Z[(Z_M + L.M_SSSQ) * W + l] += e2
            Z[(Z_M + L.M_SSN) * W + l] += 1.0
            ea = 0.0
            for a in range(2):
                d = Z[(Z_S + L.PHI + a) * W + l] - Z[(Z_A + L.A_AR + a) * W + l]
                ea += d * d
            Z[(Z_M + L.M_ATTMAX) * W + l] = max(Z[(Z_M + L.M_ATTMAX) * W + l], math.sqrt(ea))


@jit
def lanes_load(nl, state, inputs, scratch):
    """The runs ``scratch.lanes[l]`` into the lane array: state, parameters, gains, held outputs,
    summary, and the time functions' parameters (with ``scratch.waves``)."""
    Z, P2, waves, live, lanes = scratch.z, scratch.time_params, scratch.waves, scratch.live, scratch.lanes
    dist, ref, g = inputs.disturbance, inputs.reference, inputs.gains
    n_seg = dist.shape[3]
    for l in range(nl):
        b = lanes[l]
        live[l] = state.status[b, 0] == L.S_OK
        for j in range(L.NS):
            Z[(Z_S + j) * W + l] = state.x[b, 0, j]
        for j in range(L.NP):
            Z[(Z_PP + j) * W + l] = inputs.true_params[b, 0, j]
            Z[(Z_MP + j) * W + l] = inputs.model_params[b, 0, j]
        for j in range(L.NG):
            Z[(Z_G + j) * W + l] = g[b, 0, j]
        for j in range(6):
            Z[(R_GD + j) * W + l] = g[b, 0, L.G_GD]
            Z[(R_P + j) * W + l] = g[b, 0, L.G_P]
            Z[(R_Q + j) * W + l] = g[b, 0, L.G_Q]
            Z[(R_PQ + j) * W + l] = g[b, 0, L.G_PQ]
        for j in range(L.NH):
            Z[(Z_H + j) * W + l] = state.held[b, 0, j]
        for j in range(L.NM):
            Z[(Z_M + j) * W + l] = state.summary[b, 0, j]
        for j in range(6):  # the time functions' parameters: disturbance segments, reference axes
            for q in range(n_seg):
                for f in range(L.ND):
                    P2[((j * n_seg + q) * L.ND + f) * W + l] = dist[b, 0, j, q, f]
        for a in range(4):
            for f in range(L.NR):
                P2[((6 * n_seg * L.ND) + a * L.NR + f) * W + l] = ref[b, 0, a, f]
    for r in range(6 * n_seg + 4):  # which segments and axes carry a sine in some lane
        waves[r] = 0
        for l in range(nl):
            b = lanes[l]
            amp = dist[b, 0, r // n_seg, r % n_seg, L.D_AMP] if r < 6 * n_seg else ref[b, 0, r - 6 * n_seg, L.R_A]
            if amp != 0.0:
                waves[r] = 1


@jit
def run_group(nl, state, inputs, schedule, recording, scratch):
    """Advance the runs ``scratch.lanes[l]`` of a batch together from global step ``schedule.k0``
    to ``schedule.k1``: what :func:`formflight.sim.kernel.run_one` does for each of them (the
    bundles are :func:`formflight.sim.kernel.run_range`'s; ``scratch`` a :class:`LaneScratch`).

    A lane whose run diverges has its state, status, summary and held outputs written back at
    once, as the scalar kernel leaves them, and computes on without effect.
    """
    prefer_512_bit_vectors()  # this function's loops, 8 doubles a vector where the CPU has AVX-512
    Z, TC, live, lanes = scratch.z, scratch.time_block, scratch.live, scratch.lanes
    ns = L.POSE  # states integrated: a vehicle without a leader has no formation states
    n_seg = inputs.disturbance.shape[3]
    obs = 1.0 if inputs.settings[0, L.I_OBS] == 1 else 0.0
    lanes_load(nl, state, inputs, scratch)
    dt = schedule.dt
    nsteps = schedule.n_steps
    n_stage = 4 if schedule.method == 0 else 1
    kb = -1  # first step of the time-cache block
    for k in range(schedule.k0, schedule.k1 + 1):
        if k == schedule.k1 and schedule.k1 != nsteps:
            break
        if kb < 0 or k >= kb + TB:  # the next block of the time cache: every half-step time, every lane
            kb = k
            lane_time_block(nl, kb, schedule, inputs.sampled, scratch.time_params, n_seg, scratch.waves, TC)
        h0 = 2 * (k - kb)
        t = k * dt
        control = k % schedule.control_every == 0
        record = k % schedule.record_every == 0
        if control or record:
            if not control:  # a recording between updates: evaluate the law, then restore the held outputs
                for j in range(L.NH):
                    for l in range(nl):
                        Z[(Z_HS + j) * W + l] = Z[(Z_H + j) * W + l]
            lane_time(Z, nl, TC, h0)
            lane_update(Z, nl, obs)
            if not control:
                for j in range(L.NH):
                    for l in range(nl):
                        Z[(Z_H + j) * W + l] = Z[(Z_HS + j) * W + l]
            if control:
                lane_summarise(Z, nl, t, schedule.band, schedule.t_steady, live)
            if record:
                if not control:
                    for l in range(nl):
                        for a in range(4):
                            Z[(Z_A + L.A_U + a) * W + l] = Z[(Z_H + L.H_U + a) * W + l]
                        for a in range(3):
                            Z[(Z_A + L.A_V + a) * W + l] = Z[(Z_H + L.H_V + a) * W + l]
                            Z[(Z_A + L.A_UM + a) * W + l] = Z[(Z_H + L.H_UM + a) * W + l]
                        Z[(Z_A + L.A_ATTCMD) * W + l] = Z[(Z_H + L.H_ATTCMD) * W + l]
                        Z[(Z_A + L.A_ATTCMD + 1) * W + l] = Z[(Z_H + L.H_ATTCMD + 1) * W + l]
                ir = k // schedule.record_every
                for l in range(nl):
                    if live[l]:
                        b = lanes[l]
                        for j in range(L.NS):
                            recording.state[b, 0, j, ir] = Z[(Z_S + j) * W + l]
                        for j in range(L.NA):
                            recording.aux[b, 0, j, ir] = Z[(Z_A + j) * W + l]
        if k == nsteps:
            break
        # RK4 as kernel.run_one computes it, with the sum k1 + 2 k2 + 2 k3 + k4 built stage by stage in
        # the same order (2 k is exact), so that every stage writes the same constant rows
        for i in range(ns * W):  # the first stage's state is the step's
            Z[Z_XS * W + i] = Z[Z_S * W + i]
        for st in range(n_stage):
            lane_time(Z, nl, TC, h0 + (0 if st == 0 else (2 if st == 3 else 1)))
            lane_derivative(Z, nl, obs)
            # (each block of rows is contiguous: one flat loop over ns x W values)
            if schedule.method != 0:
                for i in range(ns * W):
                    Z[Z_S * W + i] += dt * Z[Z_KD * W + i]
            elif st == 0:
                for i in range(ns * W):
                    kd = Z[Z_KD * W + i]
                    Z[Z_ACC * W + i] = kd
                    Z[Z_XS * W + i] = Z[Z_S * W + i] + 0.5 * dt * kd
            elif st < 3:
                hs = dt if st == 2 else 0.5 * dt
                for i in range(ns * W):
                    kd = Z[Z_KD * W + i]
                    Z[Z_ACC * W + i] = Z[Z_ACC * W + i] + 2.0 * kd
                    Z[Z_XS * W + i] = Z[Z_S * W + i] + hs * kd
            else:
                for i in range(ns * W):
                    Z[Z_S * W + i] += dt / 6.0 * (Z[Z_ACC * W + i] + Z[Z_KD * W + i])
        # divergence: every integrated state finite and within the bound, first over the whole group
        # in one flat count (an integer sum vectorises), then, only where that finds a state out,
        # lane by lane with kernel.state_ok
        n_out = 0
        bound = schedule.bound
        for i in range(ns * W):
            v = Z[Z_S * W + i]
            n_out += 0 if (abs(v) <= bound) & ((v - v) == 0.0) else 1
        if n_out == 0:
            continue
        any_live = False
        xb = scratch.one_state
        for l in range(nl):
            if live[l]:
                for j in range(L.NS):
                    xb[0, j] = Z[(Z_S + j) * W + l]
                if not state_ok(xb, bound, scratch.active):  # the scalar kernel's test, and its message
                    locate_divergence(xb, bound, k + 1, state.status[lanes[l]])
                    lane_write_back(Z, l, lanes[l], state)
                    live[l] = False
            any_live = any_live or live[l]
        if not any_live:
            break
    for l in range(nl):
        if live[l]:
            lane_write_back(Z, l, lanes[l], state)


@jit_inline
def lane_write_back(Z, l, b, state):
    """Lane l's state, held outputs and online summary back into run b's arrays."""
    for j in range(L.NS):
        state.x[b, 0, j] = Z[(Z_S + j) * W + l]
    for j in range(L.NH):
        state.held[b, 0, j] = Z[(Z_H + j) * W + l]
    for j in range(L.NM):
        state.summary[b, 0, j] = Z[(Z_M + j) * W + l]


@jit
def run_range_lanes(b0, b1, state, inputs, schedule, recording):
    """Advance runs b0 to b1 - 1 of a batch, :data:`W` at a time (:func:`run_group`); the last group
    is filled up with copies of its last run, computed without effect. The bundles are
    :func:`formflight.sim.kernel.run_range`'s without its scratch and split: the lanes allocate
    their own, and run every vehicle."""
    n_seg = inputs.disturbance.shape[3]
    scratch = LaneScratch(np.zeros(NZ * W), np.zeros((2 * TB + 1) * NC * W),
                          np.zeros((6 * n_seg * L.ND + 4 * L.NR) * W), np.zeros(6 * n_seg + 4, dtype=np.int64),
                          np.zeros(W, dtype=np.bool_), np.zeros((1, L.NS)), np.full(1, L.POSE, dtype=np.int64),
                          np.zeros(W, dtype=np.int64))
    # the padding repeats a run of the group: it is written back only while live, and a
    # duplicate's values are the very ones of the run it copies
    for g0 in range(b0, b1, W):
        n = min(W, b1 - g0)
        for l in range(W):
            scratch.lanes[l] = g0 + min(l, n - 1)
        run_group(W, state, inputs, schedule, recording, scratch)
