"""Formation geometry (7), its derivatives (8)-(9) and the error model (10)-(11)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formflight.control.formation import formation_law
from formflight.model.formation import formation_drift, formation_input_matrix, relative_position, relative_rates

real = st.floats(-3.0, 3.0)


def kinematics(pose, v):
    """Eq (6) for pose (X, Y, psi) and body velocities v = (vx, vy, w)."""
    x, y, psi = pose
    return np.array([v[0] * math.cos(psi) - v[1] * math.sin(psi), v[0] * math.sin(psi) + v[1] * math.cos(psi), v[2]])


@settings(max_examples=100, deadline=None)
@given(xl=real, yl=real, pl=real, xf=real, yf=real, pf=real, vl=st.tuples(real, real, real),
       vf=st.tuples(real, real, real))
def test_relative_rates_match_finite_differences(xl, yl, pl, xf, yf, pf, vl, vf):
    """(8)-(9) equal the central difference of (7) along the kinematics (6).

    Step h = 1e-6 with central differences: truncation O(h^2 |lam'''|) ~ 1e-10 with
    these magnitudes, round-off ~ 1e-16/h = 1e-10; tolerance 1e-7.
    """
    h = 1e-6
    pose_l, pose_f = np.array([xl, yl, pl]), np.array([xf, yf, pf])
    dl, df = kinematics(pose_l, vl), kinematics(pose_f, vf)

    def lam(s):
        a, b = pose_l + s * dl, pose_f + s * df
        lx, ly = relative_position(a[0], a[1], a[2], b[0], b[1])
        return np.array([lx, ly, b[2] - a[2]])

    fd = (lam(h) - lam(-h)) / (2 * h)
    lx, ly = relative_position(xl, yl, pl, xf, yf)
    got = np.array(relative_rates(lx, ly, pf - pl, vl[0], vl[1], vl[2], vf[0], vf[1], vf[2]))
    np.testing.assert_allclose(got, fd, rtol=0, atol=1e-7)
    # (10)-(11): the same rates as F_m + G_m u_m
    fm = formation_drift(lx, ly, vl[0], vl[1], vl[2])
    np.testing.assert_allclose(fm + formation_input_matrix(pf - pl) @ np.array(vf), got, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(e=real)
def test_input_matrix_has_unit_determinant(e):
    """det G_m = cos^2 + sin^2 = 1 (to 1e-12): always invertible."""
    assert abs(np.linalg.det(formation_input_matrix(e)) - 1.0) < 1e-12


def test_formation_law_closes_the_loop():
    """With u_m from (55) in (11), e_m' = -c_m e_m - k_m1 sqrt(s^2 + k_m3|s|) sign(s) + z_m (1e-12)."""
    rng = np.random.default_rng(3)
    e, ie, zm, fm = (rng.normal(size=3) for _ in range(4))
    epsi = 0.4
    cm, km1, km3 = np.array([1.0, 1.5, 2.0]), np.array([2.0, 2.0, 3.0]), np.array([0.01, 0.02, 0.03])
    u, s = np.zeros(3), np.zeros(3)
    formation_law(e, ie, zm, fm, epsi, cm, km1, km3, 0.0, u, s)
    edot = fm + formation_input_matrix(epsi) @ u
    sm = e + cm * ie
    want = -cm * e - km1 * np.sqrt(sm**2 + km3 * np.abs(sm)) * np.sign(sm) + zm
    np.testing.assert_allclose(s, sm, atol=1e-15)
    np.testing.assert_allclose(edot, want, atol=1e-12)


def test_paper_triangle_geometry():
    """Leader at the origin (psi = 0), desired (1, 1) and (-1, 1) put followers at (-1, -1) and (1, -1)."""
    assert relative_position(0, 0, 0, -1, -1) == (1.0, 1.0)
    assert relative_position(0, 0, 0, 1, -1) == (-1.0, 1.0)


@pytest.mark.parametrize("psi", [0.3, np.pi / 2, -2.0])
def test_eq7_is_the_offset_on_the_leaders_axes(psi):
    """A follower placed at leader - lam_x * forward - lam_y * left (the leader's axes drawn by hand: forward
    (cos psi, sin psi), left (-sin psi, cos psi)) has (7) = (lam_x, lam_y), at any heading (1e-12)."""
    lead = np.array([1.5, -2.0])
    forward, left = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
    for lam in ((1.0, 1.0), (-1.0, 1.0), (0.3, -2.5)):
        fol = lead - lam[0] * forward - lam[1] * left
        np.testing.assert_allclose(relative_position(lead[0], lead[1], psi, fol[0], fol[1]), lam, atol=1e-12)


def test_measured_formation_error_matches_eq7(e2_result):
    """The vectorised offset of the analysis equals (7) evaluated sample by sample (1e-12)."""
    from formflight.analysis.evaluation import measured_formation_error

    got = measured_formation_error(e2_result, "follower1")
    pl, al = e2_result.signal("position", "leader"), e2_result.signal("attitude", "leader")
    pf = e2_result.signal("position", "follower1")
    for k in (0, 1000, 20000, len(e2_result.time) - 1):
        lx, ly = relative_position(pl[k, 0], pl[k, 1], al[k, 2], pf[k, 0], pf[k, 1])
        np.testing.assert_allclose(got[k], [lx - 1.0, ly - 1.0], atol=1e-12)
