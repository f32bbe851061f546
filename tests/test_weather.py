"""Wind (mean, gust, Dryden turbulence) and rotor faults on the full rigid body."""

from __future__ import annotations

import numpy as np
import pytest

import formflight as ff
from formflight.model import rows as R
from formflight.model.faults import RotorFault
from formflight.model.rigid_body import initial_rigid_state, rigid_body_rates, rigid_body_row
from formflight.model.wind import Gust, Wind
from formflight.scenarios.files import load


def _spectrum_ratios(wind: Wind, seed: int = 0) -> list[float]:
    """Welch's estimate of each component's one-sided spectrum over its model, averaged over 0.02-2 Hz."""
    from scipy.signal import welch

    p = wind.dryden()
    h = 1e-2
    s = wind.series(int(4000 / h), h, seed) - np.array(wind.mean)
    f, P = welch(s, fs=1 / h, nperseg=2 ** 13, axis=0)
    om = 2 * np.pi * f
    sel = (f > 0.02) & (f < 2.0)
    out = []
    for c, (sig, L) in enumerate(((p["sigma_u"], p["L_u"]), (p["sigma_v"], p["L_v"]), (p["sigma_w"], p["L_w"]))):
        T = L / p["V"]
        if c == 0:
            phi = sig ** 2 * 2 * L / (np.pi * p["V"]) / (1 + (T * om) ** 2)
        else:
            phi = sig ** 2 * L / (np.pi * p["V"]) * (1 + 3 * (T * om) ** 2) / (1 + (T * om) ** 2) ** 2
        out.append(float(np.mean(P[sel, c] / (2 * np.pi * phi[sel]))))  # per Hz: 2 pi Phi(omega)
    return out


def test_dryden_turbulence_has_the_spectra_of_mil_f_8785c():
    """A 4000 s seeded record (5 m/s wind, 1 m altitude): Welch's estimate over the model's
    |H(j omega)|^2, averaged over 0.02-2 Hz, within 10 % for u, v and w (measured 1.019, 0.984, 1.021:
    the scatter of a 48-segment average), and the intensities from W20 as the standard gives them."""
    wind = Wind(mean=(5.0, 0.0, 0.0), turbulence=True)
    for r in _spectrum_ratios(wind):
        assert abs(r - 1.0) < 0.10
    p = wind.dryden()
    assert p["sigma_w"] == pytest.approx(0.5) and p["L_w"] == pytest.approx(10 * 0.3048)  # h floored at 10 ft
    assert p["sigma_u"] == pytest.approx(0.5 / (0.177 + 0.000823 * 10) ** 0.4)


def test_a_gust_has_its_one_minus_cosine_shape_and_peak():
    g = Gust(start=1.0, rise=0.5, amplitude=(2.0, 0.0, 0.0), hold=0.25)
    t = np.array([0.5, 1.0, 1.25, 1.5, 1.6, 1.75, 2.0, 2.25, 3.0])
    np.testing.assert_allclose(g.shape(t), [0, 0, 0.5, 1, 1, 1, 0.5, 0, 0], atol=1e-12)
    w = Wind(gust=g).series(13, 0.25, 0)
    assert w[:, 0].max() == pytest.approx(2.0) and np.all(w[:, 1:] == 0.0)


def _hover_rates(wind=(0.0, 0.0, 0.0), eff=(1.0, 1.0, 1.0, 1.0)):
    b = rigid_body_row(ff.CRAZYFLIE)
    s = np.zeros(R.NF)
    x = np.zeros(12)
    x[2] = 1.0
    initial_rigid_state(x, b, s)
    ds = np.empty(R.NF)
    rigid_body_rates(s, s[R.F_ROTOR:R.F_ROTOR + 4].copy(), np.zeros(6), np.array(wind), np.array(eff), b, ds)
    return s, b, ds


def test_wind_pushes_through_the_rotor_drag_by_its_amount():
    """Level and still at hover speed: a 1 m/s wind on x accelerates the vehicle along +x by exactly
    k_rd (sum w_i) 1 m/s / m (1e-12 relative), and nothing else moves."""
    s, b, calm = _hover_rates()
    _, _, windy = _hover_rates(wind=(1.0, 0.0, 0.0))
    expected = b[R.B_KRD] * s[R.F_ROTOR:R.F_ROTOR + 4].sum() / b[R.B_M]
    assert windy[R.F_VEL] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(np.delete(windy - calm, R.F_VEL), 0.0, atol=1e-15)


def test_a_vehicle_held_level_drifts_to_the_wind_speed():
    """The rotors at hover speed and the attitude held level (no controller), 30 s in a 1 m/s wind: the
    vehicle's velocity approaches the wind's, 1 - exp(-30 / tau) with tau = m / (k_rd sum w_i) = 4.85 s
    (to 1e-3 m/s; RK4 at 1 ms)."""
    s, b, _ = _hover_rates()
    ds = np.empty(R.NF)
    h, wind, cmd = 1e-3, np.array([1.0, 0.0, 0.0]), s[R.F_ROTOR:R.F_ROTOR + 4].copy()
    for _ in range(30000):
        k1 = np.empty(R.NF)
        rigid_body_rates(s, cmd, np.zeros(6), wind, np.ones(4), b, k1)
        mid = s + h / 2 * k1
        rigid_body_rates(mid, cmd, np.zeros(6), wind, np.ones(4), b, ds)
        k2 = ds.copy()
        rigid_body_rates(s + h / 2 * k2, cmd, np.zeros(6), wind, np.ones(4), b, ds)
        k3 = ds.copy()
        rigid_body_rates(s + h * k3, cmd, np.zeros(6), wind, np.ones(4), b, ds)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + ds)
        s[R.F_QUAT:R.F_QUAT + 4] = (1.0, 0.0, 0.0, 0.0)  # held level
        s[R.F_RATE:R.F_RATE + 3] = 0.0
    tau = b[R.B_M] / (b[R.B_KRD] * cmd.sum())
    assert s[R.F_VEL] == pytest.approx(1.0 - np.exp(-30.0 / tau), abs=1e-3)


def test_a_loss_takes_exactly_its_fraction_of_the_rotors_thrust():
    """30 % off rotor 1 at hover: the vertical acceleration drops by 0.3 k_f w_1^2 / m (1e-12 relative)."""
    s, b, full = _hover_rates()
    _, _, weak = _hover_rates(eff=(0.7, 1.0, 1.0, 1.0))
    lost = 0.3 * b[R.B_KF] * s[R.F_ROTOR] ** 2 / b[R.B_M]
    assert full[R.F_VEL + 2] - weak[R.F_VEL + 2] == pytest.approx(lost, rel=1e-12)


def test_a_stuck_rotor_holds_its_speed():
    """Rotor 2 stuck at 1400 rad/s from 1 s: its recorded speed is 1400 from then on, exactly."""
    f = load("crazyflie-rotor-loss", {"vehicle.cf.fault": [{"rotor": 2, "at": 1.0, "kind": "stuck", "speed": 1400.0}],
                                      "sim.t_final": 2.0})
    res = ff.simulate(f.scenario)
    w = res.signal("rotor_speeds")[:, 1]
    assert np.all(w[res.time >= 1.0] == 1400.0) and not np.all(w[res.time < 1.0] == 1400.0)


def test_faults_and_wind_are_refused_where_they_cannot_act():
    v = ff.VehicleSpec(name="uav", reference=ff.hover())
    with pytest.raises(ff.ConfigError, match="faults"):  # the paper's plant has no rotors
        v.replace(faults=(RotorFault(1, 1.0, fraction=0.2),))
    with pytest.raises(ff.ConfigError, match="wind"):
        v.replace(wind=Wind(mean=(1.0, 0.0, 0.0)))
    with pytest.raises(ff.ConfigError, match="fault.fraction"):
        RotorFault(1, 1.0, fraction=1.5)
    with pytest.raises(ff.ConfigError, match="fault.rotor"):
        RotorFault(5, 1.0)


def test_the_wind_is_seeded():
    """The same seed gives the same turbulence, bit for bit; another seed another."""
    sc = load("crazyflie-circle", {"sim.t_final": 1.0}).scenario
    a, b = ff.simulate(sc), ff.simulate(sc)
    np.testing.assert_array_equal(a.state, b.state)
    assert not np.array_equal(a.state, ff.simulate(sc.replace(seed=3)).state)
