"""The full rigid body, its rotors and sensors, and the flights of the crazyflie scenarios."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import formflight as ff
from formflight.control.gains import rotor_time_scale
from formflight.model import rows as R
from formflight.model.rigid_body import (
    body_rates,
    euler_from_quaternion,
    euler_rates,
    quaternion_from_euler,
    rigid_body_rates,
    rigid_body_row,
)
from formflight.model.rotors import mixer_matrix, prioritized_rotor_thrusts
from formflight.scenarios.files import load
from formflight.sim.config import Sensors

ROT = ff.CRAZYFLIE.rotors
#: The crazyflie scenarios' vehicle flown by the shipped PD cascade instead (its own gains and time scale)
PD = {"vehicle.cf.controller.kind": "pd", "vehicle.cf.controller.gains": {}, "vehicle.cf.controller.time_scale": 1.0,
      "vehicle.cf.controller.anti_windup": False}
F_MAX = ROT.thrust_max
unit = st.floats(0.0, 1.0)


def _mixer(configuration):
    return mixer_matrix(configuration, ff.CRAZYFLIE.arm_length, ROT.drag_to_thrust)


@pytest.mark.parametrize("configuration", ["x", "+"])
@settings(max_examples=60, deadline=None)
@given(fractions=st.lists(unit, min_size=4, max_size=4))
def test_rotor_thrusts_round_trip_through_the_mixer(configuration, fractions):
    """Thrusts in range -> wrench (M f) -> thrusts (prioritized inverse): the same thrusts, untouched
    (1e-12 N: round-off of a 4x4 inverse on thrusts of 0.15 N)."""
    m = _mixer(configuration)
    f = np.array(fractions) * F_MAX
    out = np.empty(4)
    limited = prioritized_rotor_thrusts(*(m @ f), np.linalg.inv(m), 0.0, F_MAX, out)
    np.testing.assert_allclose(out, f, atol=1e-12)
    assert not limited


def test_the_plus_mixer_is_the_paper_inputs_layout():
    """The + layout's thrust and yaw rows are those of formflight.model.rotors' plus inputs
    (u1 = sum f, u4 = kappa (f1 - f2 + f3 - f4)), its torques l times the roll and pitch differences."""
    m = mixer_matrix("+", 0.2, 0.016)
    np.testing.assert_allclose(m, [[1, 1, 1, 1], [0, 0.2, 0, -0.2], [-0.2, 0, 0.2, 0],
                                   [0.016, -0.016, 0.016, -0.016]], atol=1e-15)


@pytest.mark.parametrize("configuration", ["x", "+"])
@settings(max_examples=200, deadline=None)
@given(t=st.floats(-0.5, 1.5), tx=st.floats(-2, 2), ty=st.floats(-2, 2), tz=st.floats(-3, 3))
def test_saturation_respects_every_limit_and_the_priority(configuration, t, tx, ty, tz):
    """Any wrench (up to twice what the rotors give): every thrust within [0, F]; roll and pitch kept
    whenever the rotors can give them (else scaled together, direction kept); the thrust kept where some
    yaw torque allows it; thrust or yaw changed only with a rotor at its limit. Tolerance 1e-9 of the
    full-scale values (round-off of the closed forms)."""
    m = _mixer(configuration)
    minv = np.linalg.inv(m)
    span = 4 * F_MAX
    w = np.array([t * span, tx * ff.CRAZYFLIE.arm_length * F_MAX, ty * ff.CRAZYFLIE.arm_length * F_MAX,
                  tz * ROT.drag_to_thrust * F_MAX])
    out = np.empty(4)
    prioritized_rotor_thrusts(*w, minv, 0.0, F_MAX, out)
    assert np.all(out >= 0.0) and np.all(out <= F_MAX)
    got = m @ out
    r = minv[:, 1:3] @ w[1:3]
    tol = 1e-9
    if r.max() - r.min() <= F_MAX:
        np.testing.assert_allclose(got[1:3], w[1:3], atol=tol * F_MAX)
        a = minv[:, 0]
        if np.all(a * w[0] + r >= 0) and np.all(a * w[0] + r <= F_MAX):
            assert abs(got[0] - w[0]) <= tol * span
    else:  # scaled together: the same direction, less of it
        k = np.dot(got[1:3], w[1:3]) / np.dot(w[1:3], w[1:3])
        assert 0 < k < 1
        np.testing.assert_allclose(got[1:3], k * w[1:3], atol=tol * F_MAX)
    at_bound = np.any((out <= tol * F_MAX) | (out >= F_MAX * (1 - tol)))
    if abs(got[0] - w[0]) > tol * span or abs(got[3] - w[3]) > tol * ROT.drag_to_thrust * F_MAX:
        assert at_bound  # the thrust or the yaw gave way only where a rotor is at its limit


angle = st.floats(-1.4, 1.4)


@settings(max_examples=100, deadline=None)
@given(phi=st.floats(-3.0, 3.0), theta=angle, psi=st.floats(-3.0, 3.0))
def test_euler_angles_round_trip_through_the_quaternion(phi, theta, psi):
    """Z-Y-X angles -> quaternion -> angles (1e-9 rad: asin near |theta| = 1.4 loses digits)."""
    back = euler_from_quaternion(*quaternion_from_euler(phi, theta, psi))
    np.testing.assert_allclose(back, (phi, theta, psi), atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(phi=angle, theta=angle, rates=st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_body_rates_and_euler_rates_are_inverses(phi, theta, rates):
    back = euler_rates(phi, theta, *body_rates(phi, theta, *rates))
    np.testing.assert_allclose(back, rates, atol=1e-9 * (1 + 1 / math.cos(theta) ** 2))


def _rates_both(x12, wrench):
    """The rigid body's accelerations (no rotors: the wrench applied) as Euler-angle accelerations,
    and the paper plant's (1)-(2), at the 12-state x12."""
    b = rigid_body_row(ff.PAPER)
    s = np.zeros(R.NF)
    from formflight.model.rigid_body import initial_rigid_state

    initial_rigid_state(x12, b, s)
    ds = np.empty(R.NF)
    rigid_body_rates(s, np.array(wrench), np.zeros(6), np.zeros(3), np.ones(4), b, ds)
    # Euler-angle accelerations by a central difference of the Euler rates along the flow (h = 1e-6 s)
    h = 1e-6

    def eta_rates(state):
        phi, theta, _ = euler_from_quaternion(*state[R.F_QUAT:R.F_QUAT + 4])
        return np.array(euler_rates(phi, theta, *state[R.F_RATE:R.F_RATE + 3]))

    deta = (eta_rates(s + h * ds) - eta_rates(s - h * ds)) / (2 * h)
    u = np.array([wrench[0], wrench[1] / 0.2, wrench[2] / 0.2, wrench[3]])
    paper = ff.plant_rhs(x12, u, np.zeros(6), ff.PAPER)
    return np.concatenate([ds[R.F_VEL:R.F_VEL + 3], deta]), paper[6:]


def test_the_rigid_body_is_the_papers_plant_at_small_angles_and_not_at_large():
    """Angles and rates of 1e-3: the accelerations agree to 2e-3 of the largest (the models differ by
    terms of angle x acceleration and angle x rate: the Euler-angle kinematics the paper's model drops);
    at 0.5 rad and 2 rad/s they differ by more than 1e-2 of it."""
    wrench = [19.6, 0.3, -0.2, 0.1]
    x = np.zeros(12)
    x[3:6] = [1e-3, -1e-3, 1e-3]
    x[9:12] = [1e-3, 2e-3, -1e-3]
    a, b = _rates_both(x, wrench)
    np.testing.assert_allclose(a, b, rtol=0, atol=2e-3 * np.abs(b).max())
    x[3:6] = [0.5, -0.4, 0.3]
    x[9:12] = [2.0, -1.5, 1.0]
    a, b = _rates_both(x, wrench)
    assert np.abs(a - b).max() > 1e-2 * np.abs(b).max()


def test_the_observer_fed_the_actuator_model_recovers_a_constant_disturbance_with_the_motor_lag():
    """Hover on the Crazyflie's rotors (72 ms lag), 0.5 m/s^2 on x from t = 1 s: with the actuator model
    declared (actuator_model = 'rotors') the estimate over 3-4 s averages 0.5 to 0.01 (measured 0.4999)
    and the vehicle holds within 2 cm; without it, the estimate runs away (measured mean 7.0)."""
    over = {"vehicle.cf.reference": {"kind": "hover", "z": 1.0}, "vehicle.cf.sensors": {}, "sim.t_final": 4.0,
            "vehicle.cf.wind": {"mean": [0.0, 0.0, 0.0]},  # calm: the estimate is the disturbance alone
            "vehicle.cf.disturbance": {"x": {"kind": "constant", "value": 0.5, "t_start": 1.0}}}
    res = ff.simulate(load("crazyflie-step", over).scenario)
    late = res.time >= 3.0
    assert abs(res.signal("disturbance_estimate")[late, 0].mean() - 0.5) < 0.01
    assert np.abs(res.signal("position_error")[late]).max() < 0.02
    blind = ff.simulate(load("crazyflie-step", {**over, "vehicle.cf.actuator_model": "none"}).scenario)
    assert abs(blind.signal("disturbance_estimate")[late, 0].mean() - 0.5) > 1.0


def test_the_same_seed_flies_the_same_bits_and_another_seed_other_noise():
    sc = load("crazyflie-circle", {"sim.t_final": 2.0}).scenario
    a, b = ff.simulate(sc), ff.simulate(sc)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.rotor_speeds, b.rotor_speeds)
    c = ff.simulate(sc.replace(seed=1))
    assert not np.array_equal(a.state, c.state)


def test_a_delay_holds_the_measurement_back_whole_control_periods():
    """A delay of 10 control periods (20 ms) changes the flight; a delay of no whole number of periods
    is refused, as sensors on the paper's plant (integrated with its controller) are."""
    sc = load("crazyflie-step", {"sim.t_final": 1.0, "vehicle.cf.sensors": {}}).scenario
    v = sc.vehicles[0]
    late = ff.simulate(sc.replace(vehicles=(v.replace(sensors=Sensors(delay=0.02)),)))
    assert late.ok and not np.array_equal(late.state, ff.simulate(sc).state)
    with pytest.raises(ff.ConfigError, match="whole number of control periods"):
        ff.simulate(sc.replace(vehicles=(v.replace(sensors=Sensors(delay=0.003)),)))
    with pytest.raises(ff.ConfigError, match="sensors"):
        v.replace(plant="paper", wind=None, sensors=Sensors(position_noise=1e-3))


def test_a_flight_that_diverges_says_when_and_which_state_of_the_rigid_body():
    """The paper's gains on the Crazyflie's rotors flip it (issue 17): with a bound of 50 the run stops and
    names the time, the vehicle and the rigid body's state."""
    f = load("crazyflie-circle", {"vehicle.cf.controller.time_scale": 1.0, "sim.command_filter.wn": 100.0,
                                  "sim.divergence_bound": 50.0, "sim.t_final": 5.0})
    res = ff.simulate(f.scenario)
    assert not res.ok
    assert "vehicle 'cf'" in res.message and "of the rigid body" in res.message and "t = " in res.message
    assert np.isnan(res.signal("position")[-1]).all()


def test_the_crazyflie_scenarios_take_the_time_scale_rule():
    lam, wn = rotor_time_scale(ROT.motor_time_constant)
    assert (lam, wn) == (2.3, 60.0)
    for name in ("crazyflie-circle", "crazyflie-step"):
        f = load(name)
        assert f.scenario.sim.command_filter.wn == wn
        assert f.raw["vehicle"][0]["controller"]["time_scale"] == lam
    assert rotor_time_scale(0.0) == (1.0, 100.0)




def test_crazyflie_circle_nststsm_tracks_no_worse_than_the_pd_cascade():
    """Issue 17's first target, on the shipped scenario (dt 0.5 ms, control 2 ms, noise, seed 0): the
    second-half RMS position error of NSTSTSM at most the PD baseline's (measured 5.2 mm against 9.6 mm),
    no run diverging and every thrust within the rotors' (4 k_f w_max^2 = 0.596 N)."""
    f = load("crazyflie-circle")
    out = {}
    for kind in ("nststsm", "pd"):
        over = {} if kind == "nststsm" else PD
        res = ff.simulate(load("crazyflie-circle", over).scenario)
        assert res.ok, res.message
        e = res.signal("position_error")[res.time >= 10.0]
        out[kind] = np.sqrt(np.mean(np.sum(e ** 2, axis=1)))
        assert res.signal("applied_inputs")[:, 0].max() <= 4 * F_MAX * (1 + 1e-9)
    assert f.scenario.vehicles[0].plant == "rigid-body"
    assert out["nststsm"] <= out["pd"], out


def test_anti_windup_stops_the_z_integrator_under_a_thrust_limit():
    """The paper's vehicle climbing 3 m with thrust at most 25 N (1.28 m g): the law as written winds its
    z integrator up to 1.39 and overshoots by 14 mm; with conditional integration the integrator peaks at
    0.57 and the climb does not overshoot (measured 5e-9 m; bound 1e-4 m, a tenth of the 1 mm the
    convergence band of the report resolves)."""
    out = {}
    for aw in (False, True):
        f = load("paper-circle", {"vehicle.uav.limits.thrust_max": 25.0, "vehicle.uav.controller.anti_windup": aw,
                                  "sim.t_final": 6.0, "vehicle.uav.reference": {"kind": "hover", "z": 3.0}})
        res = ff.simulate(f.scenario)
        out[aw] = (res.signal("position")[:, 2].max() - 3.0, np.abs(res.signal("integrator")[:, 2]).max())
    assert out[False][0] > 0.01 and out[True][0] < 1e-4, out
    assert out[True][1] < 0.5 * out[False][1], out


def test_anti_windup_where_no_limit_cuts_is_the_law_as_written():
    """Experiment 1 without limits, anti-windup on: every bit as with it off (it acts only where a limit
    cuts an input)."""
    base = {"sim.t_final": 1.0}
    a = ff.simulate(load("paper-circle", base).scenario)
    b = ff.simulate(load("paper-circle", {**base, "vehicle.uav.controller.anti_windup": True}).scenario)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.aux, b.aux)


def test_the_shipped_pd_law_is_named_without_registering():
    """'pd' is known before any registration (importing formflight compiles nothing), and registers the
    first time a configuration names it."""
    from formflight.control.registry import registered_names

    assert "pd" in registered_names()
    c = ff.ControllerConfig(kind="pd", gains=ff.equal_gain_baseline("pd"))
    assert c.kind.name == "pd" and c.gains.values["kp"][3] == 100.0


def test_one_compiled_flight_loop_serves_built_in_and_registered_laws():
    """The rigid body's loop is handed a law pair always (a pair no vehicle calls for built-in laws): a
    loop for None compiled a second copy of the whole loop, a third of the install's kernel build."""
    from formflight.sim import flight
    from formflight.study.experiment import with_kind

    base = load("crazyflie-circle", {"sim.t_final": 0.01}).scenario
    ff.simulate(with_kind(base, "nststsm"))
    compiled = len(flight.fly.signatures)  # (whatever other tests of this process compiled before)
    for kind in ("pd", "geometric"):
        ff.simulate(with_kind(base, kind))
    assert len(flight.fly.signatures) == compiled


def _settle_after_step(res, at=3.0, band=0.02):
    """Time after the step (s) from which the position error stays inside ``band``."""
    n = np.linalg.norm(res.signal("position_error"), axis=1)
    out = np.nonzero(n > band)[0]
    return res.time[out[-1] + 1] - at


def test_crazyflie_step_nststsm_settles_within_ten_percent_of_the_pd():
    """Issue 17's second target, on the shipped scenario (hover at 1 m, 0.5 m step on x at 3 s, noise,
    seed 0): NSTSTSM inside 2 cm no later than the PD plus 10 % (measured 1.598 s against 1.546 s)."""
    nst = ff.simulate(load("crazyflie-step").scenario)
    pd = ff.simulate(load("crazyflie-step", PD).scenario)
    assert nst.ok and pd.ok
    t_nst, t_pd = _settle_after_step(nst), _settle_after_step(pd)
    assert t_nst <= 1.1 * t_pd, (t_nst, t_pd)


def test_a_step_reference_jumps_once_at_its_time():
    """The engine's reference (recorded) and Reference.evaluate agree, 0.5 m on x from t = 3 s on, the
    velocity and acceleration references zero (exact: the step only adds its size)."""
    ref = ff.step(z=1.0, dx=0.5, at=3.0)
    v = ff.VehicleSpec(name="uav", reference=ref, position=(0.0, 0.0, 1.0))
    res = ff.simulate(ff.Scenario(vehicles=(v,), sim=ff.SimConfig(dt=1e-3, t_final=4.0)))
    rp = res.signal("reference_position")
    expected = ref.evaluate(res.time)["position"]
    np.testing.assert_array_equal(rp, expected)
    assert rp[res.time < 3.0, 0].max() == 0.0 and rp[res.time >= 3.0, 0].min() == 0.5
    assert np.all(res.signal("reference_velocity") == 0.0)


def test_the_geometric_controller_holds_hover_with_the_weight_and_no_torque():
    """At the hover point, level and still: u = [m g, 0, 0, 0] (to round-off, 1e-12)."""
    from formflight.sim.stepwise import GeometricController

    ctrl = GeometricController(params=ff.PAPER)
    x = np.zeros(12)
    x[2] = 1.0
    u = ctrl.update(0.0, x, ff.hover(z=1.0))
    np.testing.assert_allclose(u, [ff.PAPER.mass * ff.PAPER.gravity, 0, 0, 0], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(phi=st.floats(-0.05, 0.05), theta=st.floats(-0.05, 0.05), psi=st.floats(-0.05, 0.05))
def test_the_geometric_attitude_error_is_the_angle_error_at_small_angles(phi, theta, psi):
    """Level desired attitude, small measured angles: M = -J kR e_R with e_R the Euler angles to first
    order (tolerance 0.06 of the largest: the terms of second order at 0.05 rad)."""
    from formflight.control.gains import GeometricGains
    from formflight.sim.stepwise import GeometricController

    g = GeometricGains(kx=1e-9, kv=1e-9, kR=100.0, kOmega=20.0)
    ctrl = GeometricController(g, params=ff.PAPER)
    x = np.zeros(12)
    x[3:6] = [phi, theta, psi]
    u = ctrl.update(0.0, x, {"position": [0.0, 0.0, 0.0]})
    torque = np.array([0.2 * u[1], 0.2 * u[2], u[3]])
    expected = -np.array(ff.PAPER.inertia) * 100.0 * np.array([phi, theta, psi])
    np.testing.assert_allclose(torque, expected, atol=0.06 * np.abs(expected).max() + 1e-12)


def test_the_geometric_controller_tracks_the_circle_on_the_ideal_rigid_body():
    """The paper's vehicle on the rigid body with the wrench applied as commanded (no rotors): the
    second-half RMS error on the circle under 5 mm (measured 3.6 mm; the PD without observer 5.4 mm)."""
    o = {"vehicle.uav.controller.kind": "geometric", "vehicle.uav.controller.gains": {},
         "vehicle.uav.controller.use_observer": False, "vehicle.uav.plant": "rigid-body"}
    res = ff.simulate(load("paper-circle", o).scenario)
    e = res.signal("position_error")[res.time >= 10.0]
    assert np.sqrt(np.mean(np.sum(e ** 2, axis=1))) < 5e-3


def test_the_geometric_controller_is_refused_where_it_cannot_run():
    from formflight.control.gains import GeometricGains

    with pytest.raises(ff.ConfigError, match="use_observer"):
        ff.ControllerConfig(kind="geometric", gains=GeometricGains())
    c = ff.ControllerConfig(kind="geometric", gains=GeometricGains(), use_observer=False)
    with pytest.raises(ff.ConfigError, match="rigid-body"):
        ff.simulate(ff.Scenario(vehicles=(ff.VehicleSpec(name="uav", reference=ff.hover(), controller=c),)))
    with pytest.raises(ff.ConfigError, match="GeometricController"):
        ff.TrackingController(c)


def test_an_initial_yaw_beyond_pi_is_held_not_turned_a_full_circle():
    """Start at psi = 3.5 rad holding psi_d = 3.5 (a hover): the sensors' yaw continues the initial one
    (before the fix they wrapped it to -2.78 rad and the law turned the vehicle 2 pi). Over 2 s the yaw
    stays within 0.05 rad of 3.5 (noise off)."""
    f = load("crazyflie-step", {"vehicle.cf.reference": {"kind": "hover", "z": 1.0, "psi": 3.5},
                                "vehicle.cf.attitude": [0.0, 0.0, 3.5], "vehicle.cf.sensors": {}, "sim.t_final": 2.0})
    res = ff.simulate(f.scenario)
    assert res.ok and np.abs(res.signal("attitude")[:, 2] - 3.5).max() < 0.05


def test_every_vehicle_that_diverges_stops_and_the_earliest_is_reported():
    """Two Crazyflies on the paper's gains (lam = 1) flip, at different times (one starts higher): both are
    NaN after their divergence, and the message names the first."""
    f = load("crazyflie-circle", {"vehicle.cf.controller.time_scale": 1.0, "sim.command_filter.wn": 100.0,
                                  "sim.divergence_bound": 50.0, "sim.t_final": 5.0})
    a = f.scenario.vehicles[0]
    b = a.replace(name="cf2", position=(0.0, 0.0, 0.5))
    res = ff.simulate(f.scenario.replace(vehicles=(a, b)))
    assert not res.ok
    assert np.isnan(res.signal("position", "cf")[-1]).all() and np.isnan(res.signal("position", "cf2")[-1]).all()
    first = [np.argmax(np.isnan(res.signal("position", v)[:, 0])) for v in ("cf", "cf2")]
    assert f"vehicle {('cf', 'cf2')[int(np.argmin(first))]!r}" in res.message


# --- formations on the rigid body ----------------------------------------------------------------

def _formation(**over):
    return load("crazyflie-formation", {"sim.t_final": 12.0, **over}).scenario


def test_a_followers_fault_leaves_its_leader_and_the_other_follower_bit_identical():
    """Data flow one way: follower1 loses 20 % of rotor 1 at 10 s. The leader and follower2 read nothing of
    follower1, so their records are bit-identical to a flight without the fault; follower1's are
    bit-identical up to the fault's time and differ after it."""
    a = ff.simulate(_formation())
    b = ff.simulate(_formation(**{"vehicle.follower1.fault": []}))
    for v in ("leader", "follower2"):
        np.testing.assert_array_equal(a.state[:, a.vehicles.index(v)], b.state[:, b.vehicles.index(v)])
    i = a.vehicles.index("follower1")
    before = a.time < 10.0
    np.testing.assert_array_equal(a.state[before, i], b.state[before, i])
    assert not np.array_equal(a.state[~before, i], b.state[~before, i])


@pytest.mark.parametrize("delay", [0.0, 0.02])
def test_a_follower_reads_its_leaders_measured_state_through_the_delay(delay):
    """Noise off: the relative position lam (7) the follower's law forms at each update equals the one from
    its own reference pose and the leader's recorded position, taken the sensor delay earlier (0 or 10
    control periods): the follower reads its leader's row, as measured, and nothing else. Round-off:
    1e-12 m (one rotation and a difference of positions of order 1 m)."""
    sensors = {"delay": delay}
    sc = _formation(**{"sim.record_every": 4, "sim.t_final": 3.0,
                       **{f"vehicle.{v}.sensors": sensors for v in ("leader", "follower1", "follower2")}})
    res = ff.simulate(sc)
    lag = int(round(delay / sc.sim.control_period))
    lead = res.signal("position", "leader")
    psi = res.signal("attitude", "leader")[:, 2]
    from formflight.sim import layout as L

    i = res.vehicles.index("follower1")
    pose = res.state[:, i, L.POSE:L.POSE + 2]
    lam = res.aux[:, i, L.A_LAM:L.A_LAM + 2]
    k = np.arange(lag, len(res.time))
    d = lead[k - lag, :2] - pose[k]
    c, s = np.cos(psi[k - lag]), np.sin(psi[k - lag])
    expected = np.column_stack([d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c])
    np.testing.assert_allclose(lam[k], expected, rtol=0, atol=1e-12)


def test_crazyflie_formation_holds_its_triangle_and_recovers_from_the_fault():
    """The shipped crazyflie-formation (wind, turbulence, noise): before the fault both followers hold
    their places within 5 cm (measured 3.1 and 3.2 cm); follower1's 20 % rotor loss throws it off (NSTSTSM:
    0.88 m, more than 0.3 m) and it is back within 5 cm over 15-20 s (measured 3.0 cm, x-y); follower2 stays
    within 5 cm throughout (measured 3.2 cm)."""
    from formflight.analysis.evaluation import measured_formation_error

    res = ff.simulate(load("crazyflie-formation").scenario)
    assert res.ok
    t = res.time
    e = {v: np.linalg.norm(measured_formation_error(res, v), axis=1) for v in ("follower1", "follower2")}
    calm = (t >= 5.0) & (t < 10.0)
    assert e["follower1"][calm].max() < 0.05 and e["follower2"][calm].max() < 0.05
    assert e["follower1"][(t >= 10.0) & (t < 13.0)].max() > 0.3
    assert e["follower1"][t >= 15.0].max() < 0.05
    assert e["follower2"][t >= 5.0].max() < 0.05


def test_a_formation_stops_together_at_its_first_divergence():
    """The paper's experiment 2 gains on the rigid body (inputs of 4e4 at t = 0) spin follower1 away at
    about 0.2 s: the run stops there for every vehicle (NaN after), and the message names follower1."""
    over = {"sim.t_final": 1.0, **{f"vehicle.{v}.plant": "rigid-body" for v in ("leader", "follower1", "follower2")}}
    res = ff.simulate(load("paper-formation", over).scenario)
    assert not res.ok and "vehicle 'follower1'" in res.message
    for v in res.vehicles:
        assert np.isnan(res.signal("position", v)[-1]).all()
        assert np.isfinite(res.signal("position", v)[0]).all()


def test_a_geometric_follower_is_refused():
    with pytest.raises(ff.ConfigError, match="formation law"):
        ff.simulate(_formation(**{"vehicle.follower2.controller": {"kind": "geometric", "gains": {}, "use_observer": False}}))


def _lam_from(res, follower, lag):
    """lam (7) from the follower's reference pose now and its leader's recorded position and heading
    ``lag`` records earlier (each record one control update), for every record from ``lag`` on."""
    from formflight.sim import layout as L

    i = res.vehicles.index(follower)
    lead = res.signal("position", "leader")
    psi = res.signal("attitude", "leader")[:, 2]
    k = np.arange(lag, len(res.time))
    d = lead[k - lag, :2] - res.state[k, i, L.POSE:L.POSE + 2]
    c, s = np.cos(psi[k - lag]), np.sin(psi[k - lag])
    return np.column_stack([d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c])


def _linked(link):
    return _formation(**{"sim.record_every": 4, "sim.t_final": 3.0, "vehicle.follower1.follower.link": link,
                         **{f"vehicle.{v}.sensors": {} for v in ("leader", "follower1", "follower2")}})


def test_a_links_latency_delays_the_leaders_state_by_exactly_its_time():
    """follower1's link 20 ms late (10 control periods), noise off: the lam (7) its law forms at each update
    is the one from its leader's state 10 updates earlier, to round-off (1e-12 m); follower2, on a perfect
    link, reads the leader's state of the same update."""
    from formflight.sim import layout as L

    res = ff.simulate(_linked({"latency": 0.02}))
    i1, i2 = res.vehicles.index("follower1"), res.vehicles.index("follower2")
    np.testing.assert_allclose(res.aux[10:, i1, L.A_LAM:L.A_LAM + 2], _lam_from(res, "follower1", 10), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.aux[:, i2, L.A_LAM:L.A_LAM + 2], _lam_from(res, "follower2", 0), rtol=0, atol=1e-12)
    with pytest.raises(ff.ConfigError, match="whole number of control periods"):
        ff.simulate(_linked({"latency": 0.003}))


def test_a_lost_packet_leaves_the_last_one_received_in_use():
    """Loss 0.5, no latency: at every update follower1's lam is the one of its leader's state of that
    update or of the last update whose packet arrived: the age of what it uses grows by one where a
    packet is lost and falls to 0 where one arrives; about half are lost (0.5 +- 0.05 over 1,500 updates:
    about four standard errors)."""
    from formflight.sim import layout as L

    res = ff.simulate(_linked({"loss": 0.5}))
    i = res.vehicles.index("follower1")
    lam = res.aux[:, i, L.A_LAM:L.A_LAM + 2]
    age = np.full(len(res.time), -1)
    for a in range(40):
        fit = np.zeros(len(res.time), bool)
        fit[a:] = np.all(np.abs(lam[a:] - _lam_from(res, "follower1", a)) <= 1e-12, axis=1)
        age[(age < 0) & fit] = a
    assert age.min() == 0 and age[0] == 0
    steps = np.diff(age)
    assert np.all((age[1:] == 0) | (steps == 1))
    lost = float(np.mean(age[1:] > 0))
    assert abs(lost - 0.5) < 0.05


def test_an_imperfect_link_is_refused_on_the_papers_plant():
    with pytest.raises(ff.ConfigError, match="Assumption 2"):
        load("paper-formation", {"vehicle.follower1.follower.link": {"loss": 0.1}})
