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

from ..control.geometric import geometric_command, limits_row
from ..core.jit import jit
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
from .kernel import fill_time_cache, summarise, tracking_step_law, true_disturbance


class Flight(NamedTuple):
    """One vehicle's flight: the rigid body, its sensors and what is recorded (see :func:`fly`)."""

    body: np.ndarray  # (NF,) rigid-body state
    row: np.ndarray  # (NB,) rigid-body parameters
    rates: np.ndarray  # (4, NF) RK4 stage rates
    stage: np.ndarray  # (NF,) RK4 stage state
    command: np.ndarray  # (4,) rotor speed commands, or the wrench without rotors
    thrusts: np.ndarray  # (4,) rotor thrusts of the last update
    disturbance: np.ndarray  # (3, 6) the plant's disturbance at t, t + dt/2, t + dt
    noise: np.ndarray  # (updates, 12) measurement noise per update (scaled)
    ring: np.ndarray  # (delay + 1, 12) measurements waiting out the delay
    measured: np.ndarray  # (12,) work: the true 12-state
    summary: np.ndarray  # (1, NM) online figures of merit
    status: np.ndarray  # (5,) int: status, step, vehicle (0), state, saturated updates
    rec_state: np.ndarray  # (1, NS, records)
    rec_aux: np.ndarray  # (1, NA, records)
    rec_rotor: np.ndarray  # (4, records)
    plant_dist: np.ndarray  # (1, 6, segments, ND): the disturbance segments
    sampled: np.ndarray  # (2 n + 1, 1, 6): sampled user functions, or (0, 1, 6)
    geo_gains: np.ndarray  # (4,) the geometric controller's kx, kv, kR, kOmega
    geo_limits: np.ndarray  # (7,) its limits (formflight.control.geometric.limits_row)
    geo_rd: np.ndarray  # (9,) its R_d of the previous update
    geo_out: np.ndarray  # (10,) its command, desired acceleration and R_d's Euler angles
    geo_work: np.ndarray  # (3, 3, 3) its scratch
    wind: np.ndarray  # (2 n + 1, 3) the wind on the half-step grid, or (0, 3) for none
    fault_time: np.ndarray  # (4,) when each rotor loses effectiveness (inf: never)
    fault_eff: np.ndarray  # (4,) its effectiveness from then on
    stuck_time: np.ndarray  # (4,) when each rotor sticks (inf: never)
    stuck_speed: np.ndarray  # (4,) at which speed (rad/s)
    eff: np.ndarray  # (4,) work: the effectiveness at a stage's time
    calm: np.ndarray  # (3,) zeros: the wind where there is none


class FlightSchedule(NamedTuple):
    dt: float
    n_steps: int
    control_every: int
    record_every: int
    bound: float
    band: float
    t_steady: float
    arm: float  # the controller's model arm length: u2, u3 to torques


@jit
def _plant_disturbance(t, hidx, dist, sampled, out):
    """The six disturbance accelerations acting on the plant at t (half-step index ``hidx``) into ``out``."""
    for j in range(6):
        out[j] = true_disturbance(t, hidx, 0, dist, sampled, j)


@jit
def fly(law, flight, ctrl, inputs, sched):
    """Fly one vehicle for the whole run (module docstring): ``flight`` a :class:`Flight`, ``ctrl``
    the controller's :class:`formflight.sim.bundles.Stepwise`, ``inputs`` its
    :class:`formflight.sim.bundles.Inputs` (its model parameters), ``sched`` a :class:`FlightSchedule`;
    ``law`` a registered law's compiled functions or None."""
    s, b, kk, st = flight.body, flight.row, flight.rates, flight.stage
    X = ctrl.x
    dt = sched.dt
    n = sched.n_steps
    ce, re = sched.control_every, sched.record_every
    nd = flight.ring.shape[0]
    rotors = b[R.B_ROTORS] > 0.0
    meas = flight.measured
    cmd = flight.command
    f = flight.thrusts
    dc = flight.disturbance
    windy = flight.wind.shape[0] > 0
    # psi unwrapped: whole turns added to the sensor's (-pi, pi], the first of them those of the initial yaw
    measured_state(s, meas)
    psi_turns = 2.0 * math.pi * round((X[0, L.PSI] - meas[5]) / (2.0 * math.pi))
    psi_last = 0.0
    for k in range(n + 1):
        t = k * dt
        _plant_disturbance(t, 2 * k, flight.plant_dist, flight.sampled, dc[0])
        if rotors:  # a stuck rotor turns at its speed whatever it is told
            for i in range(4):
                if t >= flight.stuck_time[i]:
                    s[R.F_ROTOR + i] = flight.stuck_speed[i]
        measured_state(s, meas)
        if k > 0:
            dpsi = meas[5] + psi_turns - psi_last
            if dpsi > math.pi:
                psi_turns -= 2.0 * math.pi
            elif dpsi < -math.pi:
                psi_turns += 2.0 * math.pi
        meas[5] += psi_turns
        psi_last = meas[5]
        if k % ce == 0:
            u = k // ce
            slot = u % nd
            for j in range(12):
                flight.ring[slot, j] = meas[j] + flight.noise[u, j]
            if u == 0:
                for q in range(1, nd):
                    for j in range(12):
                        flight.ring[q, j] = flight.ring[0, j]
            used = (u + 1) % nd  # the oldest measurement held: taken nd - 1 updates ago
            for j in range(L.NPLANT):
                X[0, j] = flight.ring[used, j]
            if inputs.settings[0, L.I_KIND] == L.K_GEOMETRIC:
                geometric_update(t, 0.0 if u == 0 else ce * dt, flight, ctrl, inputs)
            else:
                tracking_step_law(law, t, 0.0 if u == 0 else ce * dt, ctrl, inputs)
            held = ctrl.held
            thrust = held[0, L.H_U]
            tx = sched.arm * held[0, L.H_U + 1]
            ty = sched.arm * held[0, L.H_U + 2]
            tz = held[0, L.H_U + 3]
            if rotors:
                kf = b[R.B_KF]
                minv = b[R.B_MINV:R.B_MINV + 16].reshape((4, 4))
                if prioritized_rotor_thrusts(thrust, tx, ty, tz, minv, kf * b[R.B_WMIN] ** 2,
                                             kf * b[R.B_WMAX] ** 2, f):
                    flight.status[4] += 1
                for i in range(4):
                    cmd[i] = math.sqrt(f[i] / kf)
                    if t >= flight.stuck_time[i]:
                        cmd[i] = flight.stuck_speed[i]
                    if b[R.B_TAU] <= 0.0:
                        s[R.F_ROTOR + i] = cmd[i]
            else:
                cmd[0], cmd[1], cmd[2], cmd[3] = thrust, tx, ty, tz
            for j in range(6):
                ctrl.aux[0, L.A_D + j] = dc[0, j]
            # the figures of merit against the true state (the controller saw the measured one)
            for j in range(L.NPLANT):
                X[0, j] = meas[j]
            summarise(t, X, ctrl.aux, flight.summary, sched.band, sched.t_steady, ctrl.role)
        if k % re == 0:
            r = k // re
            for j in range(L.NPLANT):
                flight.rec_state[0, j, r] = meas[j]
            for j in range(L.NPLANT, L.NS):
                flight.rec_state[0, j, r] = X[0, j]
            # the delivered wrench, as u1 ... u4
            if rotors:
                for i in range(4):
                    flight.eff[i] = flight.fault_eff[i] if t >= flight.fault_time[i] else 1.0
                thrust, tx, ty, tz = rotor_wrench(s, flight.eff, b)
                flight.rec_state[0, L.ACT, r] = thrust
                flight.rec_state[0, L.ACT + 1, r] = tx / sched.arm
                flight.rec_state[0, L.ACT + 2, r] = ty / sched.arm
                flight.rec_state[0, L.ACT + 3, r] = tz
            else:
                flight.rec_state[0, L.ACT, r] = cmd[0]
                flight.rec_state[0, L.ACT + 1, r] = cmd[1] / sched.arm
                flight.rec_state[0, L.ACT + 2, r] = cmd[2] / sched.arm
                flight.rec_state[0, L.ACT + 3, r] = cmd[3]
            for j in range(L.NA):
                flight.rec_aux[0, j, r] = ctrl.aux[0, j]
            for i in range(4):
                flight.rec_rotor[i, r] = s[R.F_ROTOR + i]
        if k == n:
            break
        _plant_disturbance(t + 0.5 * dt, 2 * k + 1, flight.plant_dist, flight.sampled, dc[1])
        _plant_disturbance(t + dt, 2 * k + 2, flight.plant_dist, flight.sampled, dc[2])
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
            for i in range(4):
                flight.eff[i] = flight.fault_eff[i] if ts >= flight.fault_time[i] else 1.0
            w = flight.wind[2 * k + tc] if windy else flight.calm
            rigid_body_rates(st, cmd, dc[tc], w, flight.eff, b, kk[stg])
        for j in range(R.NF):
            s[j] += dt / 6.0 * (kk[0, j] + 2.0 * kk[1, j] + 2.0 * kk[2, j] + kk[3, j])
        qn = math.sqrt(s[R.F_QUAT] ** 2 + s[R.F_QUAT + 1] ** 2 + s[R.F_QUAT + 2] ** 2 + s[R.F_QUAT + 3] ** 2)
        bad = -1
        for j in range(R.NF):
            v = s[j]
            if not (abs(v) <= sched.bound):  # NaN fails too
                bad = j
                break
        if bad < 0 and qn > 0.0:
            for j in range(4):
                s[R.F_QUAT + j] /= qn
        else:
            flight.status[0] = L.S_NONFINITE if not math.isfinite(s[max(bad, 0)]) else L.S_BOUND
            flight.status[1] = k + 1
            flight.status[3] = max(bad, 0)
            break


@jit
def geometric_update(t, h, flight, ctrl, inputs):
    """The geometric controller's update (:func:`formflight.control.geometric.geometric_command`) at the
    measured state in ``ctrl.x[0, :12]``: its command into ``ctrl.held``, its signals into ``ctrl.aux``."""
    fill_time_cache(t, 0, inputs, ctrl.disturbance, ctrl.reference, ctrl.role)
    r = ctrl.reference[0]
    out = flight.geo_out
    geometric_command(ctrl.x[0], r, flight.geo_gains, inputs.model_params[0], flight.geo_limits, h, flight.geo_rd,
                      out, flight.geo_work)
    hi = ctrl.held[0]
    ai = ctrl.aux[0]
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
    """Fly a scenario whose vehicles fly the full rigid body (``VehicleSpec.plant = "rigid-body"``),
    each on its own (followers are refused: the formation law runs in the engine).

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
        if v.follower is not None:
            raise ConfigError(f"vehicle.{v.name}.plant", v.plant, "the paper's plant for a formation (the "
                              "full rigid body flies vehicles with their own reference)")
    sim = scenario.sim
    check_size(1, len(scenario.vehicles), sim)
    packed = pack([scenario])
    n = sim.n_steps
    nrec = n // sim.record_every + 1
    n_upd = n // sim.control_every + 1
    nv = len(scenario.vehicles)
    rec_state = np.empty((nv, L.NS, nrec))
    rec_aux = np.empty((nv, L.NA, nrec))
    rec_rotor = np.zeros((nv, 4, nrec))
    summ = np.zeros((nv, L.NM))
    summ[:, L.M_TOUT:L.M_TOUT + 3] = -1.0
    saturated, updates = {}, {}
    message, status, t_div = "ok", "ok", None
    first = None  # (step, status code, vehicle, state) of the earliest divergence
    seeds = np.random.SeedSequence(scenario.seed).spawn(2 * nv)  # each vehicle's noise, then its wind
    law = None
    if packed.law is not None:  # numba's JIT, handed the registered law's compiled functions
        from ..control.registry import quiet_first_class_functions

        quiet_first_class_functions()
        law = packed.law.compiled()
    entry = fly
    for i, v in enumerate(scenario.vehicles):
        x12 = np.concatenate([v.position, v.attitude, v.velocity, v.rates])
        row = rigid_body_row(v.params)
        body = np.zeros(R.NF)
        initial_rigid_state(x12, row, body)
        sensors = v.sensors
        sigma = np.repeat([sensors.position_noise, sensors.angle_noise, sensors.velocity_noise,
                           sensors.rate_noise], 3)
        noise = np.random.default_rng(seeds[i]).standard_normal((n_upd, 12)) * sigma
        delay = sensors.delay_updates(sim.control_period)
        wind = (np.zeros((0, 3)) if v.wind is None or v.wind.calm else
                np.ascontiguousarray(v.wind.series(2 * n + 1, sim.dt / 2, seeds[nv + i])))
        faults = fault_arrays(v.faults, v.params.rotors.speed_max if v.params.rotors is not None else np.inf)
        flight = Flight(body, row, np.zeros((4, R.NF)), np.zeros(R.NF), np.zeros(4), np.zeros(4), np.zeros((3, 6)),
                        noise, np.zeros((delay + 1, 12)), np.zeros(12), summ[i:i + 1], np.zeros(5, dtype=np.int64),
                        rec_state[i:i + 1], rec_aux[i:i + 1], rec_rotor[i], packed.dist[0, i:i + 1],
                        np.ascontiguousarray(packed.dsamp[:, i:i + 1]), packed.g[0, i, L.G_K1:L.G_K1 + 4].copy(),
                        limits_row(v.limits), np.zeros(9), np.zeros(10), np.zeros((3, 3, 3)),
                        wind, *faults, np.ones(4), np.zeros(3))
        ctrl = Stepwise(packed.x0[0, i:i + 1].copy(), np.zeros((1, L.NH)), np.zeros((1, L.NA)), np.zeros((1, L.NS)),
                        np.zeros((1, 6)), np.zeros((1, L.NREF)), np.full(1, L.R_RUN, dtype=np.int64),
                        np.empty(L.NWK))
        mp = packed.mp[0, i:i + 1]
        inputs = Inputs(mp, mp, packed.ci[i:i + 1], packed.g[0, i:i + 1], packed.ref[0, i:i + 1],
                        packed.dist[0, i:i + 1], np.zeros((0, 1, 6)))
        sched = FlightSchedule(float(sim.dt), int(n), int(sim.control_every), int(sim.record_every),
                               float(sim.divergence_bound), float(sim.summary_band), float(sim.steady_start),
                               float(v.model_params.arm_length))
        entry(law, flight, ctrl, inputs, sched)
        saturated[v.name] = int(flight.status[4])
        updates[v.name] = n_upd
        code = int(flight.status[0])
        if code != L.S_OK:  # each vehicle flies on its own: each one that diverged stops there
            step = int(flight.status[1])
            last = (step - 1) // sim.record_every
            rec_state[i, :, last + 1:] = np.nan
            rec_aux[i, :, last + 1:] = np.nan
            rec_rotor[i, :, last + 1:] = np.nan
            updates[v.name] = (step - 1) // sim.control_every + 1
            if first is None or step < first[0]:  # the result reports the earliest
                first = (step, code, v.name, int(flight.status[3]))
    if first is not None:
        step, code, name, state = first
        t_div = step * sim.dt
        status = STATUS_TEXT[code]
        message = (f"{status} at t = {t_div:.6g} s (step {step}, dt = {sim.dt:g} s): vehicle {name!r}, "
                   f"state {BODY_STATE_NAMES[state]} of the rigid body")
    summary = online_summary(scenario, summ, t_div)
    for name, count in saturated.items():
        summary[name]["saturated_updates"] = count
        summary[name]["control_updates"] = updates[name]
    return SimResult(time=np.arange(nrec) * sim.dt * sim.record_every, vehicles=tuple(v.name for v in scenario.vehicles),
                     state=rec_state.transpose(2, 0, 1), aux=rec_aux.transpose(2, 0, 1),
                     config=resolved_config(scenario), seed=scenario.seed, status=status, message=message,
                     arm_lengths=packed.mp[0, :, L.P_L].copy(), diverged_at=t_div, summary=summary,
                     rotor_speeds=rec_rotor.transpose(2, 0, 1))
