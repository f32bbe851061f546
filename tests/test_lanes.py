"""The batched kernel (formflight.sim.lanes) against the scalar one, and its elementary functions against libm.

The lanes compute the same closed loop with the same integrator; only round-off differs
(formflight.sim.vecmath is within 1-3 ulp of libm). Tolerances, each measured first:

* positions 1e-9 m, attitudes 1e-9 rad over experiment 1 and a disturbed Monte Carlo (20 s):
  the issue's 1e-9; measured 4.5e-13 m and 1.8e-10 rad (AMD EPYC Zen 3, AVX2);
* end positions 1e-12 m: issue 20's bound for a faster elementary function; measured 1.8e-15 m;
* inputs 1e-4 (N, N m): the sliding-mode laws chatter, and a chattering input amplifies
  round-off (a 1e-16 nudge moves u by about 2e-5, speed-notes.md); measured 3.2e-6;
* online summaries 1e-8 relative: measured 1.1e-11; convergence times within one controller
  update (1 ms), the resolution of that metric: measured equal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import formflight as ff
from formflight.core.errors import ConfigError
from formflight.sim import layout as L

from .conftest import circle_scenario, formation_scenario

POS_TOL = 1e-9  # m
END_POS_TOL = 1e-12  # m
ATT_TOL = 1e-9  # rad
INPUT_TOL = 1e-4  # N, N m
SUMMARY_RTOL = 1e-8
CONV_TOL = 1e-3  # s: one controller update


def monte_carlo(n: int, t_final: float = 20.0, seed: int = 7, record_every: int = 5) -> list[ff.Scenario]:
    """n circle runs with random start (+-0.2 m), constant disturbance 0.5 +-20% and plant mass 2 kg +-20%
    (the controller's model keeps 2 kg): the benchmark's Monte Carlo."""
    base = circle_scenario(t_final=t_final).with_sim(record_every=record_every)
    v = base.vehicles[0]
    out = []
    for child in np.random.SeedSequence(seed).spawn(n):
        rng = np.random.default_rng(child)
        v2 = v.replace(position=tuple(rng.uniform(-0.2, 0.2, 3)), disturbance=ff.constant(0.5 * rng.uniform(0.8, 1.2)),
                       params=ff.PAPER.replace(mass=2.0 * rng.uniform(0.8, 1.2)), model=ff.PAPER)
        out.append(base.replace(vehicles=(v2,)))
    return out


def assert_close_runs(a: ff.BatchResult, b: ff.BatchResult) -> None:
    assert a.kernel == "scalar" and b.kernel == "lanes"
    for x, y in zip(a.runs, b.runs):
        assert x.message == y.message
        np.testing.assert_allclose(y.state[:, 0, :3], x.state[:, 0, :3], rtol=0, atol=POS_TOL)
        np.testing.assert_allclose(y.state[-1, 0, :3], x.state[-1, 0, :3], rtol=0, atol=END_POS_TOL)
        np.testing.assert_allclose(y.state[:, 0, 3:6], x.state[:, 0, 3:6], rtol=0, atol=ATT_TOL)
        np.testing.assert_allclose(y.aux[:, 0, :4], x.aux[:, 0, :4], rtol=0, atol=INPUT_TOL)
        sx, sy = x.summary["uav"], y.summary["uav"]
        for k in "xyz":
            cx, cy = sx["convergence_time"][k], sy["convergence_time"][k]
            never = (cx is None or math.isnan(cx), cy is None or math.isnan(cy))  # not converged
            assert never == (True, True) or (never == (False, False) and abs(cx - cy) <= CONV_TOL)
        for key in ("steady_max", "steady_rms", "attitude_steady_max", "peak_thrust"):
            assert math.isclose(sx[key], sy[key], rel_tol=SUMMARY_RTOL), key


def test_experiment_1_on_the_lanes_equals_the_scalar_kernel():
    """Experiment 1 as the paper states it (16 runs, start 0-15 cm off): trajectories, inputs, summaries."""
    base = circle_scenario().with_sim(record_every=5)
    v = base.vehicles[0]
    runs = [base.replace(vehicles=(v.replace(position=(0.01 * k, 0.0, 0.0)),)) for k in range(16)]
    assert_close_runs(ff.simulate_batch(runs, lanes=False), ff.simulate_batch(runs, lanes=True))


def test_disturbed_monte_carlo_on_the_lanes_equals_the_scalar_kernel():
    """The benchmark's Monte Carlo (observer at work, plant mass off the model's), 19 runs: a full
    group of 16 and a partial one on two threads, with the padding lanes computing without effect."""
    runs = monte_carlo(19)
    a, b = ff.simulate_batch(runs, lanes=False), ff.simulate_batch(runs, lanes=True, threads=2)
    assert_close_runs(a, b)
    assert not np.allclose(b[0].state, b[1].state)  # the runs really differ


def test_lanes_are_chosen_only_where_they_fit():
    """Default: the lanes for 16 or more NSTSTSM single-vehicle runs; the scalar kernel below 16 runs
    and for other laws; ``lanes=True`` on a batch they cannot hold is a ConfigError saying why."""
    runs = monte_carlo(16, t_final=0.05)
    assert ff.simulate_batch(runs).kernel == "lanes"
    assert ff.simulate_batch(runs[:15]).kernel == "scalar"
    stsm = [circle_scenario("stsm", t_final=0.05)] * 16
    assert ff.simulate_batch(stsm).kernel == "scalar"
    with pytest.raises(ConfigError, match="lanes.*stsm law"):
        ff.simulate_batch(stsm, lanes=True)
    banded = [circle_scenario(t_final=0.05, bands=ff.Bands.recommended())] * 16
    with pytest.raises(ConfigError, match="boundary bands"):
        ff.simulate_batch(banded, lanes=True)
    assert ff.simulate_batch(runs[:3], lanes=True).kernel == "lanes"  # asked for: one padded group
    with pytest.raises(ConfigError, match="3 vehicles per run"):  # a single formation run, split by level
        ff.simulate_batch([formation_scenario(t_final=0.05)], lanes=True)


def test_lanes_chunking_and_threads_change_no_bit():
    """Within the lanes, where a run's steps are cut into calls and how the runs are shared out over
    threads changes nothing: exact equality."""
    runs = monte_carlo(20, t_final=1.0, record_every=1)
    whole = ff.simulate_batch(runs, lanes=True, threads=1)
    for chunk, threads in ((1, 2), (37, 1), (300, 2)):
        split = ff.simulate_batch(runs, lanes=True, threads=threads, chunk_steps=chunk)
        for a, b in zip(whole.runs, split.runs):
            assert np.array_equal(a.state, b.state) and np.array_equal(a.aux, b.aux)


@pytest.mark.parametrize("variant", ["held-controller", "euler", "lag-no-observer", "sine-and-user-disturbance"])
def test_lanes_cover_the_engine_options(variant):
    """The controller every 4 steps (records between updates), explicit Euler, actuator lag without
    observer compensation, and a sine segment plus a sampled user function as disturbance: the lanes
    agree with the scalar kernel to the same tolerances.

    Euler runs 1 s only: its loop amplifies round-off far more than RK4's. Lanes and scalar
    kernel part by 1e-9 rad in attitude at 1.5 s, 3.7e-11 m over 2 s and 2.8e-6 m over 5 s
    (4e-7 m over 5 s with the controller every 4 steps), growing steadily from 1e-15 at the first
    update, while RK4 stays within 2e-14 m (docs/performance.md)."""
    runs = monte_carlo(16, t_final=1.0 if variant == "euler" else 5.0, record_every=2)
    if variant == "held-controller":
        runs = [r.with_sim(control_every=4) for r in runs]
    elif variant == "euler":
        runs = [r.with_sim(integrator=ff.Integrator.EULER) for r in runs]
    elif variant == "lag-no-observer":
        runs = [r.replace(vehicles=(r.vehicles[0].replace(actuator_lag=0.01, controller=ff.ControllerConfig(
            use_observer=False)),)) for r in runs]
    else:
        d = ff.Disturbance((ff.Segment(t_start=1.0, amplitude=0.4, omega=3.0, phase=0.5),),
                           function=lambda t: 0.2 * math.cos(2.0 * t))
        runs = [r.replace(vehicles=(r.vehicles[0].replace(disturbance=d),)) for r in runs]
    assert_close_runs(ff.simulate_batch(runs, lanes=False), ff.simulate_batch(runs, lanes=True))


def test_a_diverging_lane_stops_alone_and_says_when():
    """A run pushed past the divergence bound stops with the scalar kernel's message (step, vehicle,
    state) and its state at that step; the other lanes of its group run on as they would alone."""
    runs = monte_carlo(16, t_final=2.0, record_every=1)
    v = runs[5].vehicles[0]
    runs[5] = runs[5].replace(vehicles=(v.replace(disturbance=ff.constant(1e7)),))  # past the 1e6 bound
    a, b = ff.simulate_batch(runs, lanes=False, chunk_steps=300), ff.simulate_batch(runs, lanes=True, chunk_steps=300)
    assert not b[5].ok and b[5].message == a[5].message and "vehicle 'uav'" in b[5].message
    np.testing.assert_allclose(b[5].state, a[5].state, rtol=1e-12, atol=0, equal_nan=True)
    assert all(r.ok for k, r in enumerate(b.runs) if k != 5)
    assert_close_runs(ff.simulate_batch(runs[:5] + runs[6:], lanes=False),
                      ff.BatchResult(b.runs[:5] + b.runs[6:], kernel="lanes"))


# --------------------------------------------------------------------------- elementary functions

def _ulp_error(got: float, want: float) -> float:
    return 0.0 if got == want else abs(got - want) / math.ulp(abs(want))


@pytest.fixture(scope="module")
def vec():
    """The vectorised functions, called through a compiled loop as the kernel calls them."""
    from numba import njit

    from formflight.sim import vecmath
    @njit(error_model="numpy", fastmath={"contract"})  # the kernel's options
    def power_of(x, a):
        out = np.empty(x.size)
        for i in range(x.size):
            out[i] = vecmath.power(x[i], a[i])
        return out

    @njit(error_model="numpy", fastmath={"contract"})
    def sin_cos_of(x):
        s = np.empty(x.size)
        c = np.empty(x.size)
        for i in range(x.size):
            s[i], c[i] = vecmath.sin_cos(x[i])
        return s, c

    @njit(error_model="numpy", fastmath={"contract"})
    def floor_of(x):
        out = np.empty(x.size)
        for i in range(x.size):
            out[i] = vecmath.floor(x[i])
        return out

    return power_of, sin_cos_of, floor_of


@settings(deadline=None)  # the first example compiles the loop
@given(x=st.floats(min_value=0.0, max_value=1e300, allow_subnormal=True),
       a=st.floats(min_value=1e-3, max_value=2.0))
def test_power_is_within_3_ulp_of_libm(vec, x, a):
    """``x^a`` for 0 <= x <= 1e300 (subnormals included) and 0 < a <= 2: within 3 ulp of libm's pow
    (the bound vecmath states: up to 2.53 ulp of the exact value, measured below, and libm's own
    half ulp; more than 2 ulp from libm in about 1 of 10^6 arguments). Where libm gives 0 or inf,
    the same."""
    got = vec[0](np.array([x]), np.array([a]))[0]
    with np.errstate(over="ignore"):
        want = float(np.power(x, a))  # libm's pow (math.pow raises on overflow)
    if want == 0.0 or math.isinf(want):
        assert got == want
    else:
        assert _ulp_error(got, want) <= 3.0


@pytest.mark.skipif(np.finfo(np.longdouble).nmant < 63, reason="needs x87 long double for the exact values")
def test_power_against_the_exact_value(vec):
    """200,000 seeded arguments (x log-uniform over 1e-300..1e300, a uniform in [1e-3, 2]) against
    x^a in long double (64-bit mantissa): at most 2.6 ulp, more than 1 ulp in under 0.5% of them
    (measured over 6M: 2.53 ulp, 0.38%, both for Horner's rule and for the Estrin scheme the
    series use now)."""
    rng = np.random.default_rng(2026)
    x = 10.0 ** rng.uniform(-300.0, 300.0, 200_000)
    a = rng.uniform(1e-3, 2.0, 200_000)
    got = vec[0](x, a)
    exact = np.power(x.astype(np.longdouble), a.astype(np.longdouble))
    normal = (exact > np.finfo(np.float64).tiny) & (exact < np.finfo(np.float64).max)
    ulp = np.spacing(exact[normal].astype(np.float64)).astype(np.longdouble)
    err = np.abs(got[normal].astype(np.longdouble) - exact[normal]) / ulp
    assert err.max() <= 2.6
    assert (err > 1.0).mean() < 0.005


@settings(deadline=None)
@given(x=st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True))
def test_float_floor_equals_math_floor(vec, x):
    """vecmath.floor (llvm.floor, kept a float so that AVX2 lanes need no int64 conversion) gives
    math.floor's value exactly, over every finite double."""
    assert vec[2](np.array([x]))[0] == float(math.floor(x))


@settings(deadline=None)
@given(x=st.floats(min_value=-1e6, max_value=1e6))
def test_sin_cos_are_within_1_ulp_of_libm(vec, x):
    """sin and cos for |x| <= 1e6 (the default divergence bound): within 1 ulp of libm, or within
    1.2e-16 absolute where the result is near 0."""
    s, c = vec[1](np.array([x]))
    for got, want in ((s[0], math.sin(x)), (c[0], math.cos(x))):
        assert _ulp_error(got, want) <= 1.0 or abs(got - want) <= 1.2e-16


def test_lane_derivative_and_update_equal_the_scalar_functions():
    """One derivative evaluation and one controller update of 16 lanes against
    kernel.vehicle_derivative and kernel.vehicle_update on the same random states, within 1e-13
    relative (a few ulp: the powers and sines are vecmath's). Lanes 3 and 4 hold errors of 1e-120,
    where the scalar functions take their direct forms: the observer's (the lanes hand it to
    observer_rates; without that hand-over this test fails), and e2 of the law and the sign test of
    z' out of its range (exercised; there the direct forms move w by about 1e-72, below round-off)."""
    from numba import njit

    from formflight.sim import engine, kernel, lanes
    from formflight.sim.bundles import Inputs

    W = lanes.W
    packed = engine.pack(monte_carlo(W, t_final=0.01))
    rng = np.random.default_rng(5)
    X = packed.x0.copy()
    X[:, 0, :40] += rng.normal(0, 0.05, (W, 40))
    X[3, 0, 7] = 0.0
    X[3, 0, L.XHAT + 1] = 1e-120  # observer error 1e-120 on y
    X[4, 0, 8] = 1e-120  # z: e2 = 1e-120 against a reference velocity of 0
    held = rng.normal(0, 0.3, (W, 1, L.NH))
    held[:, 0, 0] = 19.6
    dc = rng.normal(0, 0.5, (W, 1, 6))
    rc = rng.normal(0, 1, (W, 1, 12))
    rc[4, 0, 5] = 0.0

    @njit(error_model="numpy", fastmath={"contract"})  # the kernel's options
    def scalar(X, inputs, dc, rc, held, dX, aux, wk):
        for b in range(X.shape[0]):
            run = Inputs(inputs.true_params[b], inputs.model_params[b], inputs.settings, inputs.gains[b],
                         inputs.reference[b], inputs.disturbance[b], inputs.sampled)
            kernel.vehicle_derivative(None, 0, X[b], run, dc[b], rc[b], held[b], dX[b], wk)
            kernel.vehicle_update(None, 0, X[b], run, dc[b], rc[b], held[b], aux[b], wk)

    @njit(error_model="numpy", fastmath={"contract"})
    def lane(Z):
        lanes.lane_derivative(Z, W, 1.0)
        lanes.lane_update(Z, W, 1.0)

    Z = np.zeros(lanes.NZ * W)
    zv = Z.reshape(lanes.NZ, W)
    zv[lanes.Z_S:lanes.Z_S + L.NS] = X[:, 0].T
    zv[lanes.Z_XS:lanes.Z_XS + L.NS] = X[:, 0].T
    zv[lanes.Z_PP:lanes.Z_PP + L.NP] = packed.pp[:, 0].T
    zv[lanes.Z_MP:lanes.Z_MP + L.NP] = packed.mp[:, 0].T
    zv[lanes.Z_G:lanes.Z_G + L.NG] = packed.g[:, 0].T
    for row, k in ((lanes.R_GD, L.G_GD), (lanes.R_P, L.G_P), (lanes.R_Q, L.G_Q), (lanes.R_PQ, L.G_PQ)):
        zv[row:row + 6] = packed.g[:, 0, k]
    zv[lanes.Z_H:lanes.Z_H + L.NH] = held[:, 0].T
    zv[lanes.Z_C + lanes.C_DIST:lanes.Z_C + lanes.C_DIST + 6] = dc[:, 0].T
    zv[lanes.Z_C + lanes.C_REF:lanes.Z_C + lanes.C_REF + L.NREF_TRAJECTORY] = rc[:, 0, :L.NREF_TRAJECTORY].T
    dX, aux = np.zeros_like(X), np.zeros((W, 1, L.NA))
    held_scalar = held.copy()
    lane(Z)
    inputs = Inputs(packed.pp, packed.mp, packed.ci, packed.g, packed.ref, packed.dist, packed.dsamp)
    scalar(X, inputs, dc, rc, held_scalar, dX, aux, np.zeros(L.NWK))
    np.testing.assert_allclose(zv[lanes.Z_KD:lanes.Z_KD + L.POSE].T, dX[:, 0, :L.POSE], rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(zv[lanes.Z_H:lanes.Z_H + L.NH].T, held_scalar[:, 0], rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(zv[lanes.Z_A:lanes.Z_A + L.NA].T, aux[:, 0], rtol=1e-13, atol=1e-300)


def test_512_bit_preference_marks_the_function_and_changes_no_bit():
    """vecmath.prefer_512_bit_vectors puts "prefer-vector-width"="512" on the compiled function that
    calls it (as formflight.sim.lanes.run_group does), and a loop of powers and sines gives the same bits
    with and without it: element-wise arithmetic does not depend on the vector width (exact equality)."""
    from numba import njit

    from formflight.sim import vecmath
    def body(x, a):
        out = np.empty(x.size)
        for i in range(x.size):
            s, c = vecmath.sin_cos(x[i])
            out[i] = vecmath.power(abs(x[i]), a[i]) * s + c
        return out

    @njit(error_model="numpy", fastmath={"contract"})
    def wide(x, a):
        vecmath.prefer_512_bit_vectors()
        return body_jit(x, a)

    body_jit = njit(error_model="numpy", fastmath={"contract"}, inline="always")(body)
    narrow = njit(error_model="numpy", fastmath={"contract"})(body)
    rng = np.random.default_rng(3)
    x, a = rng.uniform(-50.0, 50.0, 1003), rng.uniform(0.1, 2.0, 1003)
    assert np.array_equal(wide(x, a), narrow(x, a))
    ir = next(iter(wide.inspect_llvm().values()))
    assert '"prefer-vector-width"="512"' in ir
