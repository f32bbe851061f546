"""The step-by-step controller built from a scenario (TrackingController.from_scenario)."""

from __future__ import annotations

import numpy as np
import pytest

import formflight as ff
from formflight.scenarios.files import load


def _stepwise_run(scenario, dt):
    """The scenario's one vehicle flown by its from_scenario controller on the engine's own plant
    (RK4 of (1)-(2) at dt, command held over the step): the positions at every step."""
    ctrl = ff.TrackingController.from_scenario(scenario)
    assert ctrl.control_period == dt
    params = scenario.vehicles[0].params
    x = np.zeros(12)
    out = [x[:3].copy()]
    for k in range(scenario.sim.n_steps):
        u = ctrl.update(k * dt, x, ctrl.reference)

        def f(xx, u=u):
            return ff.plant_rhs(xx, u, np.zeros(6), params)

        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x[:3].copy())
    return np.array(out)


def test_from_scenario_flies_as_the_engine_to_the_order_of_the_control_period():
    """paper-circle, 2 s: the step-wise controller (its internal states by forward Euler over the control
    period) against ``simulate`` (RK4 of every state). The largest position difference, in the initial
    transient, shrinks at least as fast as the period (measured: 0.068 m at 2 ms, 0.024 m at 1 ms, a
    ratio of 0.36; first order gives 0.5, so 0.6 leaves room for round-off of the transient's peak)."""
    gaps = []
    for dt in (2e-3, 1e-3):
        sc = load("paper-circle").scenario.with_sim(dt=dt, t_final=2.0)
        engine = ff.simulate(sc).signal("position")
        gaps.append(np.abs(_stepwise_run(sc, dt) - engine).max())
    assert gaps[1] < 0.05
    assert gaps[1] / gaps[0] < 0.6, gaps


def test_from_scenario_takes_the_vehicles_configuration():
    sc = load("paper-formation")
    ctrl = ff.TrackingController.from_scenario("paper-formation", "leader")
    leader = sc.scenario.vehicles[sc.scenario.index("leader")]
    assert ctrl.config == leader.controller and ctrl.params == leader.model_params
    assert ctrl.limits == leader.limits and ctrl.command_filter == sc.scenario.sim.command_filter
    assert ctrl.reference == leader.reference


def test_update_wrench_is_update_with_the_arm_length():
    """(thrust, l u2, l u3, u4): the same call's command with the torques of (2), exact to round-off."""
    a = ff.TrackingController.from_scenario("paper-circle")
    b = ff.TrackingController.from_scenario("paper-circle")
    for k in range(3):
        u = a.update(k * 1e-3, np.zeros(12), a.reference)
        w = b.update_wrench(k * 1e-3, np.zeros(12), b.reference)
        np.testing.assert_array_equal(w, [u[0], 0.2 * u[1], 0.2 * u[2], u[3]])


@pytest.mark.parametrize("vehicle, match", [(None, "3 vehicles"), ("follower1", "formation law"), ("leadr", "leader")])
def test_from_scenario_refuses_what_one_controller_cannot_fly(vehicle, match):
    with pytest.raises(ff.ConfigError, match=match):
        ff.TrackingController.from_scenario("paper-formation", vehicle)


def test_from_scenario_refuses_an_unknown_scenario():
    with pytest.raises(ff.ConfigError, match="shipped scenario"):
        ff.TrackingController.from_scenario("paper-circel")
    with pytest.raises(ff.ConfigError, match="a Scenario"):
        ff.TrackingController.from_scenario(42)
