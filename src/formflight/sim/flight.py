"""Flying a scenario on the full rigid body: rotors, motor lag, sensors with noise and delay, the
controller at its own rate.

Where the engine (:mod:`formflight.sim.kernel`) integrates the paper's plant (1)-(2) together with
the controller's states, here the controller is a sampled one, as on a vehicle: every control
period the sensors read the rigid body (:mod:`formflight.model.rigid_body`) as the paper's
12-state (Z-Y-X Euler angles, Euler-angle rates from the body rates), seeded Gaussian noise is
added, a delay of whole control periods applied, and the step-by-step controller's update runs
(:func:`formflight.sim.kernel.tracking_step_law`, the one :class:`formflight.sim.stepwise.TrackingController`
calls: its internal states advance by forward Euler over the control period). Its command
``[u1, u2, u3, u4]`` becomes the wrench ``(u1, l u2, l u3, u4)`` (l the controller's model's arm),
the rotors' thrusts through the inverse mixer with roll and pitch first, then thrust, then yaw
(:func:`formflight.model.rotors.prioritized_rotor_thrusts`), and the rotor speed commands, held
until the next update. The rigid body advances with fixed-step RK4 at ``sim.dt`` (its quaternion
renormalised after each step).

The result is a :class:`formflight.sim.result.SimResult` like the engine's: its plant rows are
the true state as the paper's 12-state, its controller rows the controller's internal states,
its ``applied_inputs`` the wrench the rotors deliver (as u1 ... u4), and ``rotor_speeds`` the
rotor speeds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..control.gains import ControllerKind
from ..control.geometric import geometric_command, limits_row
from ..core.jit import jit, jit_inline
from ..model import rows as R
from ..model.faults import fault_arrays
from ..model.rigid_body import (
    initial_rigid_state,
    measured_state,
    rigid_body_rates,
    rigid_body_row,
    rotor_wrench,
)
from ..model.rotors import prioritized_rotor_thrusts
from . import layout as L
from .bundles import Inputs, Stepwise
from .kernel import fill_time_cache, flush_records, summarise, true_disturbance, vehicle_step_law


class Flight(NamedTuple):
    """The vehicles of a flight: their rigid bodies, sensors and what is recorded (see :func:`fly`);
    vehicle first on every per-vehicle array."""

    body: np.ndarray  # (V, NF) rigid-body states
    row: np.ndarray  # (V, NB) rigid-body parameters
    rates: np.ndarray  # (4, NF) work: RK4 stage rates (one vehicle at a time)
    stage: np.ndarray  # (NF,) work: an RK4 stage's state
    command: np.ndarray  # (V, 4) rotor speed commands, or the wrench without rotors
    thrusts: np.ndarray  # (V, 4) rotor thrusts of the last update
    disturbance: np.ndarray  # (V, 3, 6) the plant's disturbances at t, t + dt/2, t + dt
    noise: np.ndarray  # (V, updates, 12) measurement noise per update (scaled)
    ring: np.ndarray  # (V, longest delay + 1, 12) measurements waiting out the delay
    ring_length: np.ndarray  # (V,) int: each vehicle's delay + 1
    measured: np.ndarray  # (V, 12) work: the true 12-states
    summary: np.ndarray  # (V, NM) online figures of merit
    status: np.ndarray  # (V, 5) int: status, step, vehicle, state, saturated updates
    rec_state: np.ndarray  # (V, NS, records)
    rec_aux: np.ndarray  # (V, NA, records)
    rec_rotor: np.ndarray  # (V, 4, records)
    plant_dist: np.ndarray  # (V, 6, segments, ND): the disturbance segments
    sampled: np.ndarray  # (2 n + 1, V, 6): sampled user functions, or (0, V, 6)
    geo_gains: np.ndarray  # (V, 4) the geometric controller's kx, kv, kR, kOmega
    geo_limits: np.ndarray  # (V, 7) its limits (formflight.control.geometric.limits_row)
    geo_rd: np.ndarray  # (V, 9) its R_d of the previous update
    geo_out: np.ndarray  # (V, 10) its command, desired acceleration and R_d's Euler angles
    geo_work: np.ndarray  # (3, 3, 3) its scratch
    wind: np.ndarray  # (V, 2 n + 1, 3) the wind on the half-step grid, or (V, 0, 3) for none
    windy: np.ndarray  # (V,) int: 1 where the vehicle has wind
    fault_time: np.ndarray  # (V, 4) when each rotor loses effectiveness (inf: never)
    fault_eff: np.ndarray  # (V, 4) its effectiveness from then on
    stuck_time: np.ndarray  # (V, 4) when each rotor sticks (inf: never)
    stuck_speed: np.ndarray  # (V, 4) at which speed (rad/s)
    eff: np.ndarray  # (4,) work: the effectiveness at a stage's time
    psi_turns: np.ndarray  # (V,) work: whole turns added to each sensor's yaw
    psi_last: np.ndarray  # (V,) work: each vehicle's last unwrapped yaw
    link_leader: np.ndarray  # (F,) int: the vehicle whose state link k carries (row V + k of ctrl.x receives it)
    link_ring: np.ndarray  # (F, longest latency + 1, 12): the packets in flight
    link_length: np.ndarray  # (F,) int: each link's latency + 1, in control periods
    link_lost: np.ndarray  # (F, updates) uint8: 1 where that update's packet is lost
    body1: np.ndarray  # (NF,) work: one vehicle's rigid-body state (copied in and out: views cost reference counts)
    measured1: np.ndarray  # (12,) work: one vehicle's measurement
    command1: np.ndarray  # (4,) work: one vehicle's rotor speed commands
    disturbance1: np.ndarray  # (1, 3, 6) work: one vehicle's disturbances at t, t + dt/2, t + dt
    wind1: np.ndarray  # (3,) work: one vehicle's wind at a stage
    staged_state: np.ndarray  # (B, V, NS) records staged row-major, written out B at a time
    staged_aux: np.ndarray  # (B, V, NA)
    staged_rotor: np.ndarray  # (B, V, 4)
    every_vehicle: np.ndarray  # (V,) int: R_RUN each (kernel.flush_records writes every vehicle's rows)


class FlightSchedule(NamedTuple):
    dt: float
    n_steps: int
    control_every: int
    record_every: int
    bound: float
    band: float
    t_steady: float
    together: bool  # a formation: the first divergence stops every vehicle (else each stops alone)


@jit_inline
def _plant_disturbance(t, hidx, i, dist, sampled, out, a, c):
    """The six disturbance accelerations acting on vehicle i's plant at t (half-step index ``hidx``) into
    ``out[a, c]``."""
    for j in range(6):
        out[a, c, j] = true_disturbance(t, hidx, i, dist, sampled, j)


@jit_inline
def _sense(k, i, flight):
    """Vehicle i's true 12-state at step k into ``flight.measured[i]``, its yaw unwrapped: whole turns added
    to the sensor's (-pi, pi] so that it moves by less than pi a step."""
    meas = flight.measured1
    for j in range(R.NF):
        flight.body1[j] = flight.body[i, j]
    measured_state(flight.body1, meas)
    if k > 0:
        dpsi = meas[5] + flight.psi_turns[i] - flight.psi_last[i]
        if dpsi > math.pi:
            flight.psi_turns[i] -= 2.0 * math.pi
        elif dpsi < -math.pi:
            flight.psi_turns[i] += 2.0 * math.pi
    meas[5] += flight.psi_turns[i]
    flight.psi_last[i] = meas[5]
    for j in range(12):
        flight.measured[i, j] = meas[j]


@jit_inline
def _rotor_commands(t, i, flight, held, arm):
    """Vehicle i's held command ``[u1, u2, u3, u4]`` as the wrench ``(u1, l u2, l u3, u4)``, the rotors'
    thrusts with roll and pitch first and their speeds into ``flight.command[i]`` (the wrench itself
    without rotors). Counts an update the rotors could not give in ``flight.status[i, 4]``."""
    b = flight.row[i]
    s = flight.body[i]
    cmd = flight.command[i]
    f = flight.thrusts[i]
    thrust = held[L.H_U]
    tx = arm * held[L.H_U + 1]
    ty = arm * held[L.H_U + 2]
    tz = held[L.H_U + 3]
    if b[R.B_ROTORS] > 0.0:
        kf = b[R.B_KF]
        minv = b[R.B_MINV:R.B_MINV + 16].reshape((4, 4))
        if prioritized_rotor_thrusts(thrust, tx, ty, tz, minv, kf * b[R.B_WMIN] ** 2, kf * b[R.B_WMAX] ** 2, f):
            flight.status[i, 4] += 1
        for r in range(4):
            cmd[r] = math.sqrt(f[r] / kf)
            if t >= flight.stuck_time[i, r]:
                cmd[r] = flight.stuck_speed[i, r]
            if b[R.B_TAU] <= 0.0:
                s[R.F_ROTOR + r] = cmd[r]
    else:
        cmd[0], cmd[1], cmd[2], cmd[3] = thrust, tx, ty, tz


@jit_inline
def _record(t, p, i, flight, ctrl, arm):
    """Vehicle i's record into the staged slot p (``flight.staged_*[p, i]``): its true 12-state, the
    controller's states and signals, the delivered wrench (as u1 ... u4) and the rotor speeds."""
    out = flight.staged_state[p, i]
    for j in range(L.NPLANT):
        out[j] = flight.measured[i, j]
    for j in range(L.NPLANT, L.NS):
        out[j] = ctrl.x[i, j]
    if flight.row[i, R.B_ROTORS] > 0.0:
        for q in range(4):
            flight.eff[q] = flight.fault_eff[i, q] if t >= flight.fault_time[i, q] else 1.0
        for j in range(R.NF):
            flight.body1[j] = flight.body[i, j]
        thrust, tx, ty, tz = rotor_wrench(flight.body1, flight.eff, flight.row[i])
    else:
        thrust, tx, ty, tz = (flight.command[i, 0], flight.command[i, 1], flight.command[i, 2],
                              flight.command[i, 3])
    out[L.ACT] = thrust
    out[L.ACT + 1] = tx / arm[i]
    out[L.ACT + 2] = ty / arm[i]
    out[L.ACT + 3] = tz
    for j in range(L.NA):
        flight.staged_aux[p, i, j] = ctrl.aux[i, j]
    for q in range(4):
        flight.staged_rotor[p, i, q] = flight.body[i, R.F_ROTOR + q]


@jit
def _flush(flight, ir0, n):
    """The ``n`` staged records into the recordings from record ``ir0`` on (:func:`formflight.sim.kernel.flush_records`:
    one record straight into the column-major recordings touched a cache line and a page per signal). Every
    vehicle's rows are written; a stopped vehicle's, stale, land after its last record, which
    :func:`simulate_flight` fills with NaN."""
    flush_records(flight.staged_state, flight.rec_state, ir0, n, flight.every_vehicle)
    flush_records(flight.staged_aux, flight.rec_aux, ir0, n, flight.every_vehicle)
    flush_records(flight.staged_rotor, flight.rec_rotor, ir0, n, flight.every_vehicle)


@jit_inline
def _advance(k, t, i, flight, dt, bound):
    """One RK4 step of vehicle i's rigid body (its quaternion renormalised); False where a state left
    ``bound`` or is not finite (then ``flight.status[i]`` says which, and when). Works on copies of the
    vehicle's rows (``flight.body1``, ...) and writes its state back."""
    s, kk, st = flight.body1, flight.rates, flight.stage
    b = flight.row[i]
    dc = flight.disturbance1
    cmd = flight.command1
    w = flight.wind1
    for j in range(R.NF):
        s[j] = flight.body[i, j]
    for q in range(4):
        cmd[q] = flight.command[i, q]
    for j in range(6):
        dc[0, 0, j] = flight.disturbance[i, 0, j]
    _plant_disturbance(t + 0.5 * dt, 2 * k + 1, i, flight.plant_dist, flight.sampled, dc, 0, 1)
    _plant_disturbance(t + dt, 2 * k + 2, i, flight.plant_dist, flight.sampled, dc, 0, 2)
    for stg in range(4):
        if stg == 0:
            for j in range(R.NF):
                st[j] = s[j]
        else:
            h = dt if stg == 3 else 0.5 * dt
            for j in range(R.NF):
                st[j] = s[j] + h * kk[stg - 1, j]
        tc = 0 if stg == 0 else (2 if stg == 3 else 1)  # the stage's time: t, t + dt/2, t + dt
        ts = t + 0.5 * tc * dt
        for q in range(4):
            flight.eff[q] = flight.fault_eff[i, q] if ts >= flight.fault_time[i, q] else 1.0
        windy = flight.windy[i] != 0
        for c in range(3):
            w[c] = flight.wind[i, 2 * k + tc, c] if windy else 0.0
        rigid_body_rates(st, cmd, dc[0, tc], w, flight.eff, b, kk[stg])
    for j in range(R.NF):
        s[j] += dt / 6.0 * (kk[0, j] + 2.0 * kk[1, j] + 2.0 * kk[2, j] + kk[3, j])
    qn = math.sqrt(s[R.F_QUAT] ** 2 + s[R.F_QUAT + 1] ** 2 + s[R.F_QUAT + 2] ** 2 + s[R.F_QUAT + 3] ** 2)
    bad = -1
    for j in range(R.NF):
        if not (abs(s[j]) <= bound):  # NaN fails too
            bad = j
            break
    ok = bad < 0 and qn > 0.0
    if ok:
        for j in range(4):
            s[R.F_QUAT + j] /= qn
    else:
        flight.status[i, 0] = L.S_NONFINITE if not math.isfinite(s[max(bad, 0)]) else L.S_BOUND
        flight.status[i, 1] = k + 1
        flight.status[i, 2] = i
        flight.status[i, 3] = max(bad, 0)
    for j in range(R.NF):
        flight.body[i, j] = s[j]
    return ok


@jit_inline
def _deliver(q, u, nv, flight, X):
    """Link q at update u: the leader's measured state enters the link, and the packet sent the latency
    earlier arrives in row ``nv + q`` of X, unless it is lost (then the row keeps the last one received;
    the first packet always arrives)."""
    src = flight.link_leader[q]
    nd = flight.link_length[q]
    ring = flight.link_ring[q]
    slot = u % nd
    for j in range(L.NPLANT):
        ring[slot, j] = X[src, j]
    if u == 0:
        for r in range(1, nd):
            for j in range(L.NPLANT):
                ring[r, j] = ring[0, j]
    if u == 0 or flight.link_lost[q, u] == 0:
        arrived = (u + 1) % nd  # the oldest packet in flight: sent nd - 1 updates ago
        for j in range(L.NPLANT):
            X[nv + q, j] = ring[arrived, j]


@jit
def fly(law, flight, ctrl, inputs, sched, arm):
    """Fly the vehicles for the whole run, in step (module docstring): ``flight`` a :class:`Flight`,
    ``ctrl`` the controller's :class:`formflight.sim.bundles.Stepwise` (every vehicle), ``inputs`` its
    :class:`formflight.sim.bundles.Inputs` (its model parameters), ``sched`` a :class:`FlightSchedule`,
    ``arm`` (V,) each controller's model arm (u2, u3 to torques); ``law`` a registered law's compiled
    functions, or :func:`formflight.control.registry.unused_law` where the vehicles fly built-in laws
    only (so that one compiled loop serves both; None would compile a second one).

    A follower's formation law reads its leader's row of ``ctrl.x``: the leader's measured state
    (its sensors' noise and delay included), as a link from the leader would carry it; a follower with
    an imperfect link (:class:`formflight.control.formation.Link`) reads row V + k instead, where link k
    delivers that state its latency later, holding the last packet where one is lost. A vehicle that
    diverges stops there, and with it every vehicle of a formation (``sched.together``); the others
    fly on (``ctrl.role`` marks the stopped ones R_SKIP).
    """
    X = ctrl.x
    dt = sched.dt
    n = sched.n_steps
    ce, re = sched.control_every, sched.record_every
    nv = flight.body.shape[0]  # the vehicles; rows nv + k of X are what link k delivers
    role = ctrl.role
    for i in range(nv):  # the first of the whole turns those of the initial yaw
        measured_state(flight.body[i], flight.measured[i])
        flight.psi_turns[i] = 2.0 * math.pi * round((X[i, L.PSI] - flight.measured[i, 5]) / (2.0 * math.pi))
        flight.psi_last[i] = 0.0
    pending = 0  # records staged, the first of them record ir0
    ir0 = 0
    for k in range(n + 1):
        t = k * dt
        for i in range(nv):
            if role[i] != L.R_RUN:
                continue
            _plant_disturbance(t, 2 * k, i, flight.plant_dist, flight.sampled, flight.disturbance, i, 0)
            if flight.row[i, R.B_ROTORS] > 0.0:  # a stuck rotor turns at its speed whatever it is told
                for q in range(4):
                    if t >= flight.stuck_time[i, q]:
                        flight.body[i, R.F_ROTOR + q] = flight.stuck_speed[i, q]
            _sense(k, i, flight)
        if k % ce == 0:
            u = k // ce
            for i in range(nv):
                if role[i] != L.R_RUN:
                    continue
                nd = flight.ring_length[i]
                ring = flight.ring[i]
                slot = u % nd
                for j in range(12):
                    ring[slot, j] = flight.measured[i, j] + flight.noise[i, u, j]
                if u == 0:
                    for q in range(1, nd):
                        for j in range(12):
                            ring[q, j] = ring[0, j]
                used = (u + 1) % nd  # the oldest measurement held: taken nd - 1 updates ago
                for j in range(L.NPLANT):
                    X[i, j] = ring[used, j]
            for q in range(flight.link_leader.shape[0]):  # the links: a leader's state sent now arrives later
                _deliver(q, u, nv, flight, X)
            # every measurement first: a follower's law reads its leader's
            h = 0.0 if u == 0 else ce * dt
            fill_time_cache(t, 0, inputs, ctrl.disturbance, ctrl.reference, role)
            for i in range(nv):
                if role[i] != L.R_RUN:
                    continue
                if inputs.settings[i, L.I_KIND] == L.K_GEOMETRIC:
                    geometric_update(i, h, flight, ctrl, inputs)
                else:
                    vehicle_step_law(law, i, h, ctrl, inputs)
            for i in range(nv):
                if role[i] != L.R_RUN:
                    continue
                _rotor_commands(t, i, flight, ctrl.held[i], arm[i])
                for j in range(6):
                    ctrl.aux[i, L.A_D + j] = flight.disturbance[i, 0, j]
                # the figures of merit against the true state (the controller saw the measured one)
                for j in range(L.NPLANT):
                    X[i, j] = flight.measured[i, j]
            summarise(t, X, ctrl.aux, flight.summary, sched.band, sched.t_steady, role)
        if k % re == 0:
            if pending == 0:
                ir0 = k // re
            for i in range(nv):
                if role[i] == L.R_RUN:
                    _record(t, pending, i, flight, ctrl, arm)
            pending += 1
            if pending == flight.staged_state.shape[0]:
                _flush(flight, ir0, pending)
                pending = 0
        if k == n:
            break
        stop = False
        for i in range(nv):
            if role[i] != L.R_RUN:
                continue
            if not _advance(k, t, i, flight, dt, sched.bound):
                role[i] = L.R_SKIP
                stop = sched.together
        if stop:
            break
    if pending > 0:  # the records still staged (the end, or a stop)
        _flush(flight, ir0, pending)


@jit
def geometric_update(i, h, flight, ctrl, inputs):
    """The geometric controller's update (:func:`formflight.control.geometric.geometric_command`) of vehicle
    i at its measured state in ``ctrl.x[i, :12]`` (the time cache filled): its command into ``ctrl.held[i]``,
    its signals into ``ctrl.aux[i]``."""
    r = ctrl.reference[i]
    out = flight.geo_out[i]
    geometric_command(ctrl.x[i], r, flight.geo_gains[i], inputs.model_params[i], flight.geo_limits[i], h,
                      flight.geo_rd[i], out, flight.geo_work)
    hi = ctrl.held[i]
    ai = ctrl.aux[i]
    for a in range(4):
        hi[L.H_U + a] = out[a]
        ai[L.A_U + a] = out[a]
    for a in range(3):
        hi[L.H_V + a] = out[4 + a]
        ai[L.A_V + a] = out[4 + a]
        ai[L.A_RP + a] = r[L.REF_POS + a]
        ai[L.A_RV + a] = r[L.REF_VEL + a]
        ai[L.A_RA + a] = r[L.REF_ACC + a]
        ai[L.A_AR + a] = out[7 + a]
        ai[L.A_ARV + a] = 0.0
        ai[L.A_ARA + a] = 0.0
    ai[L.A_ATTCMD] = out[7]
    ai[L.A_ATTCMD + 1] = out[8]


#: Names of the rigid body's states, for a divergence message.
BODY_STATE_NAMES = (["position.x", "position.y", "position.z", "velocity.x", "velocity.y", "velocity.z",
                     "quaternion.w", "quaternion.x", "quaternion.y", "quaternion.z", "body_rate.p",
                     "body_rate.q", "body_rate.r"] + [f"rotor_speed.{i + 1}" for i in range(4)])


def simulate_flight(scenario):
    """Fly a scenario whose vehicles fly the full rigid body (``VehicleSpec.plant = "rigid-body"``), all in
    step: followers fly the formation law (54)-(55) against their leader's measured state.

    Returns
    -------
    SimResult
        As :func:`formflight.sim.engine.simulate`, plus ``rotor_speeds`` and, in ``summary``, each
        vehicle's ``saturated_updates`` (control updates whose wrench the rotors could not give).
    """
    from ..core.errors import ConfigError
    from .config import resolved_config
    from .memory import check_size
    from .packing import pack
    from .result import STATUS_TEXT, SimResult, online_summary

    for v in scenario.vehicles:
        if v.plant != "rigid-body":
            raise ConfigError(f"vehicle.{v.name}.plant", v.plant, "'rigid-body' like the scenario's other vehicles "
                              "(one plant per scenario)")
    sim = scenario.sim
    check_size(1, len(scenario.vehicles), sim)
    packed = pack([scenario])
    n = sim.n_steps
    nrec = n // sim.record_every + 1
    n_upd = n // sim.control_every + 1
    nv = len(scenario.vehicles)
    vehicles = scenario.vehicles
    for v in vehicles:
        if v.follower is not None and v.controller.kind is ControllerKind.GEOMETRIC:
            raise ConfigError(f"vehicle.{v.name}.controller.kind", "geometric", "a law with the formation law for "
                              "a follower (the geometric controller flies its own reference)")
    seeds = np.random.SeedSequence(scenario.seed).spawn(3 * nv)  # each vehicle's noise, its wind, its link
    from ..control.registry import quiet_first_class_functions, unused_law

    quiet_first_class_functions()
    # numba's JIT, handed the registered law's compiled functions, or a pair no vehicle calls: one
    # compiled loop for both (a loop for None would compile apart, as long again)
    law = packed.law.compiled() if packed.law is not None else unused_law()
    rows = [rigid_body_row(v.params) for v in vehicles]
    bodies = np.zeros((nv, R.NF))
    for i, v in enumerate(vehicles):
        initial_rigid_state(np.concatenate([v.position, v.attitude, v.velocity, v.rates]), rows[i], bodies[i])
    noise = np.empty((nv, n_upd, 12))
    delays = np.empty(nv, dtype=np.int64)
    for i, v in enumerate(vehicles):
        sensors = v.sensors
        sigma = np.repeat([sensors.position_noise, sensors.angle_noise, sensors.velocity_noise,
                           sensors.rate_noise], 3)
        noise[i] = np.random.default_rng(seeds[i]).standard_normal((n_upd, 12)) * sigma
        delays[i] = sensors.delay_updates(sim.control_period)
    windy = np.array([0 if v.wind is None or v.wind.calm else 1 for v in vehicles], dtype=np.int64)
    wind = np.zeros((nv, 2 * n + 1 if windy.any() else 0, 3))
    for i, v in enumerate(vehicles):
        if windy[i]:
            wind[i] = v.wind.series(2 * n + 1, sim.dt / 2, seeds[nv + i])
    faults = [np.stack(f) for f in zip(*(fault_arrays(v.faults, v.params.rotors.speed_max if v.params.rotors
                                                      is not None else np.inf) for v in vehicles))]
    n_stage = min(L.STAGE_RECORDS, nrec)
    rec_state = np.empty((nv, L.NS, nrec))
    rec_aux = np.empty((nv, L.NA, nrec))
    rec_rotor = np.zeros((nv, 4, nrec))
    summ = np.zeros((nv, L.NM))
    summ[:, L.M_TOUT:L.M_TOUT + 3] = -1.0
    settings = packed.ci.copy()
    linked = [i for i, v in enumerate(vehicles) if v.follower is not None and not v.follower.link.perfect]
    nl = len(linked)
    latency = np.array([vehicles[i].follower.link.latency_updates(sim.control_period) for i in linked], dtype=np.int64)
    lost = np.zeros((nl, n_upd), dtype=np.uint8)
    for q, i in enumerate(linked):
        lost[q] = np.random.default_rng(seeds[2 * nv + i]).random(n_upd) < vehicles[i].follower.link.loss
        settings[i, L.I_LEADER] = nv + q  # its law reads what its link delivers
    flight = Flight(bodies, np.stack(rows), np.zeros((4, R.NF)), np.zeros(R.NF), np.zeros((nv, 4)),
                    np.zeros((nv, 4)), np.zeros((nv, 3, 6)), noise, np.zeros((nv, int(delays.max()) + 1, 12)),
                    delays + 1, np.zeros((nv, 12)), summ, np.zeros((nv, 5), dtype=np.int64), rec_state, rec_aux,
                    rec_rotor, packed.dist[0], np.ascontiguousarray(packed.dsamp), packed.g[0, :, L.G_K1:L.G_K1 + 4].copy(),
                    np.stack([limits_row(v.limits) for v in vehicles]), np.zeros((nv, 9)), np.zeros((nv, 10)),
                    np.zeros((3, 3, 3)), wind, windy, *faults, np.ones(4), np.zeros(nv), np.zeros(nv),
                    packed.ci[linked, L.I_LEADER].astype(np.int64), np.zeros((nl, int(latency.max(initial=0)) + 1, 12)),
                    latency + 1, lost, np.zeros(R.NF), np.zeros(12), np.zeros(4), np.zeros((1, 3, 6)), np.zeros(3),
                    np.zeros((n_stage, nv, L.NS)), np.zeros((n_stage, nv, L.NA)), np.zeros((n_stage, nv, 4)),
                    np.full(nv, L.R_RUN, dtype=np.int64))
    rows_x = np.vstack([packed.x0[0], np.zeros((nl, L.NS))])
    role = np.concatenate([np.full(nv, L.R_RUN, dtype=np.int64), np.full(nl, L.R_SKIP, dtype=np.int64)])
    ctrl = Stepwise(rows_x, np.zeros((nv + nl, L.NH)), np.zeros((nv + nl, L.NA)), np.zeros((nv + nl, L.NS)),
                    np.zeros((nv + nl, 6)), np.zeros((nv + nl, L.NREF)), role, np.empty(L.NWK))
    mp = packed.mp[0]
    inputs = Inputs(mp, mp, settings, packed.g[0], packed.ref[0], packed.dist[0], np.zeros((0, nv, 6)))
    together = any(v.follower is not None for v in vehicles)
    sched = FlightSchedule(float(sim.dt), int(n), int(sim.control_every), int(sim.record_every),
                           float(sim.divergence_bound), float(sim.summary_band), float(sim.steady_start), together)
    arm = np.array([float(v.model_params.arm_length) for v in vehicles])
    fly(law, flight, ctrl, inputs, sched, arm)
    status_rows = flight.status
    diverged = [(int(status_rows[i, 1]), i) for i in range(nv) if status_rows[i, 0] != L.S_OK]
    first = min(diverged) if diverged else None  # the result reports the earliest
    stopped = {i: step for step, i in diverged}
    if together and first is not None:  # a formation stops together
        stopped = {i: first[0] for i in range(nv)}
    summary_counts = {}
    for i, v in enumerate(vehicles):
        updates = n_upd
        if i in stopped:
            step = stopped[i]
            last = (step - 1) // sim.record_every
            rec_state[i, :, last + 1:] = np.nan
            rec_aux[i, :, last + 1:] = np.nan
            rec_rotor[i, :, last + 1:] = np.nan
            updates = (step - 1) // sim.control_every + 1
        summary_counts[v.name] = (int(status_rows[i, 4]), updates)
    message, status, t_div = "ok", "ok", None
    if first is not None:
        step, i = first
        t_div = step * sim.dt
        status = STATUS_TEXT[int(status_rows[i, 0])]
        message = (f"{status} at t = {t_div:.6g} s (step {step}, dt = {sim.dt:g} s): vehicle {vehicles[i].name!r}, "
                   f"state {BODY_STATE_NAMES[int(status_rows[i, 3])]} of the rigid body")
    summary = online_summary(scenario, summ, t_div)
    for name, (count, updates) in summary_counts.items():
        summary[name]["saturated_updates"] = count
        summary[name]["control_updates"] = updates
    return SimResult(time=np.arange(nrec) * sim.dt * sim.record_every, vehicles=tuple(v.name for v in vehicles),
                     state=rec_state.transpose(2, 0, 1), aux=rec_aux.transpose(2, 0, 1),
                     config=resolved_config(scenario), seed=scenario.seed, status=status, message=message,
                     arm_lengths=packed.mp[0, :, L.P_L].copy(), diverged_at=t_div, summary=summary,
                     rotor_speeds=rec_rotor.transpose(2, 0, 1))
