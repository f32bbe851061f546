"""The compiled laws against the equations written out directly (one implementation, checked)."""

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

import formflight as ff
from formflight.control.laws import int_power, integrator_rate, integrator_rate_of_errors, law_term, sliding_variable
from formflight.model.dynamics import plant_rhs
from formflight.model.observers import observer_rates, phi1, phi2
from formflight.sim import layout as L
from formflight.sim.bundles import Inputs
from formflight.sim.kernel import fill_time_cache, vehicle_derivative
from formflight.sim.packing import pack

from .conftest import circle_scenario

err = st.floats(-2.0, 2.0)


def sig(x, a):
    return math.copysign(abs(x) ** a, x) if x != 0 else 0.0


@settings(max_examples=300, deadline=None)
@given(e1=err, e2=err, z=err)
def test_nststsm_law_is_eq34(e1, e2, z):
    """law_term (one shared power) equals (33)-(34) written with two powers, to 1e-12 relative."""
    beta, k1, k3, pq = 5.0, 8.0, 2.0, 7 / 5
    w, s = law_term(L.K_NSTSTSM, e1, e2, z, beta, k1, 1.0, k3, pq, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    s_ref = e1 + sig(e2, pq) / beta
    w_ref = -beta / pq * sig(e2, 2 - pq) - k1 * math.sqrt(s_ref**2 + k3 * abs(s_ref)) * np.sign(s_ref) + z
    assert abs(s - s_ref) <= 1e-12 * (1 + abs(s_ref))
    assert abs(w - w_ref) <= 1e-12 * (1 + abs(w_ref))


@settings(max_examples=200, deadline=None)
@given(e1=err, e2=err)
def test_fntsm_law_is_the_reaching_law(e1, e2):
    """FNTSM: with w in e2' = w, s' = -H (ka s + kb sig^r(s)), H = b (p/q)|e2|^(p/q-1) (checked by differentiating s)."""
    b, ka, kb, a, g1, r, pq = 0.2, 8.0, 11.3, 0.25, 1.5, 0.5, 7 / 5
    if abs(e2) < 1e-6:
        return
    w, s = law_term(L.K_FNTSM, e1, e2, 0.0, b, ka, kb, 0.0, pq, a, g1, r, 0.0, 0.0, 0.0)
    sdot = e2 + a * g1 * abs(e1) ** (g1 - 1) * e2 + b * pq * abs(e2) ** (pq - 1) * w
    h = b * pq * abs(e2) ** (pq - 1)
    want = -h * (ka * s + kb * sig(s, r))
    assert abs(sdot - want) <= 1e-9 * (1 + abs(want))


@settings(max_examples=300, deadline=None)
@given(x=st.floats(1e-15, 1e15), n=st.integers(1, 15))
def test_int_power_is_the_power(x, n):
    """int_power (products of squarings) equals x**n to 16 ulp (at most 6 rounded products)."""
    assert abs(int_power(x, float(n)) - x**n) <= 16 * 2.2e-16 * x**n


magnitudes = st.one_of(st.floats(-2.0, 2.0), st.floats(-1e-150, 1e-150), st.floats(-50.0, 50.0))


@settings(max_examples=400, deadline=None)
@example(e1=1.548188625301319e-201, e2=-7.897814872064006e-174, tie=0.0, kind=L.K_NSTSTSM, bs=0.0)
@example(e1=0.0, e2=-0.0, tie=0.0, kind=L.K_NSTSTSM, bs=0.0)
@given(e1=magnitudes, e2=magnitudes, tie=st.sampled_from([0.0, 1e-15, -1e-15, 1e-12, -1e-12, 1e-11, -1e-11, 1e-9, -1e-9, 1e-6]),
       kind=st.sampled_from([L.K_NSTSTSM, L.K_STSM, L.K_FNTSM, L.K_TSM]), bs=st.sampled_from([0.0, 1e-4]))
def test_integrator_rate_of_errors_is_exactly_the_full_evaluation(e1, e2, tie, kind, bs):
    """The kernel's z' shortcuts (sign of s from bounds on |e2|^(p/q), no power) return exactly
    ``-k2 sign(s)`` of the full evaluation, for every law, with and without a band.

    ``tie`` moves e1 to within a relative 1e-15 ... 1e-6 of the surface (opposite signs, s near 0),
    where the margin (1e-10 on the q-th powers) must hand over to the full evaluation. Exact equality: a sign.
    (A first version of the same-sign shortcut tested ``e1 * e2 >= 0``, which a product
    underflowing to -0.0 let through: the first example.)
    """
    beta, k2, p, q, a, g1 = 5.0, 1.3, 7, 5, 0.25, 1.5
    pq = p / q
    if tie != 0.0:
        e1 = -sig(e2, pq) / beta * (1.0 + tie)
    full = integrator_rate(kind, sliding_variable(kind, e1, e2, beta, pq, a, g1), k2, bs)
    assert integrator_rate_of_errors(kind, e1, e2, beta, k2, pq, float(p), float(q), a, g1, bs) == full


@settings(max_examples=300, deadline=None)
@given(e=st.floats(-3.0, 3.0), d=err)
def test_observer_rates_are_eq21(e, d):
    """observer_rates (one shared power) equals (21) with phi1, phi2 written out, to 1e-12 relative."""
    gd, kd1, kd2 = 5 / 7, 4.0, 200.0
    a, b = observer_rates(e, 0.0, 1.5, d, kd1, kd2, gd)
    assert abs(a - (1.5 + d - kd1 * phi1(e, gd))) <= 1e-12 * (1 + abs(a))
    assert abs(b - (-kd2 * phi2(e, gd))) <= 1e-12 * (1 + abs(b))


def test_kernel_plant_rows_equal_plant_rhs():
    """The kernel's plant rows (precomputed ratios, shared trig) equal the reference plant (1)-(2), 1e-12, with
    the plant's parameters, not the controller's model (mass 2.3 kg and inertia 1.4 against the model's 2.0 and
    1.25: a swap of the two fails this)."""
    s = circle_scenario()
    plant = ff.PAPER.replace(mass=2.3, inertia=(1.4, 1.3, 2.7))
    s = s.replace(vehicles=(s.vehicles[0].replace(params=plant, model=ff.PAPER),))
    p = pack([s])
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = p.x0[0].copy()
        x[0, :12] = rng.normal(size=12)
        held = np.zeros((1, L.NH))
        held[0, :4] = rng.normal(size=4) * [10, 1, 1, 1] + [25, 0, 0, 0]
        dc, rc = np.zeros((1, 6)), np.zeros((1, L.NREF))
        inputs = Inputs(p.pp[0], p.mp[0], p.ci, p.g[0], p.ref[0], p.dist[0], p.dsamp)
        fill_time_cache(0.3, 0, inputs, dc, rc, np.full(len(p.ci), L.R_RUN))
        dc[0] = rng.normal(size=6)
        dx = np.zeros_like(x)
        vehicle_derivative(None, 0, x, inputs, dc, rc, held, dx, np.empty(L.NWK))
        want = plant_rhs(x[0, :12], held[0, :4], dc[0], plant)
        np.testing.assert_allclose(dx[0, :12], want, rtol=1e-12, atol=1e-12)
