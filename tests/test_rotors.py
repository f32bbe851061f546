"""Four rotors (formflight.model.rotors): the allocation round-tripped, and the prioritized inputs
always within the rotors' range, keeping roll and pitch, then thrust, then yaw.

Tolerances: the allocation is a handful of additions and halvings, so a round trip agrees to
1e-12 of the inputs' scale, and a rotor's thrust stays within its range to 1e-12 of F.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import formflight as ff
from formflight.model.rotors import inputs_from_thrusts, prioritized_inputs, rotor_thrusts
from formflight.sim import layout as L

from .conftest import circle_scenario

F = 9.81
KAPPA = 0.016
big = st.floats(-200.0, 200.0, allow_nan=False)
command = st.tuples(st.floats(-50.0, 100.0), big, big, st.floats(-5.0, 5.0))


def in_range(u, f_max=F, kappa=KAPPA, tol=1e-12):
    f = rotor_thrusts(*u, kappa)
    return all(-tol * f_max <= x <= f_max * (1 + tol) for x in f), f


@settings(deadline=None)
@given(st.tuples(*[st.floats(0.0, F)] * 4))
def test_rotor_thrusts_invert_the_inputs(f):
    u = inputs_from_thrusts(*f, KAPPA)
    np.testing.assert_allclose(rotor_thrusts(*u, KAPPA), f, rtol=0, atol=1e-12 * F)


@settings(deadline=None)
@given(command)
def test_the_prioritized_inputs_are_always_within_the_rotors_range(u):
    out = prioritized_inputs(*u, F, KAPPA)
    ok, f = in_range(out)
    assert ok, (u, out, f)


@settings(deadline=None)
@given(st.tuples(*[st.floats(0.0, F)] * 4))
def test_a_command_the_rotors_can_give_is_returned_as_it_is(f):
    u = inputs_from_thrusts(*f, KAPPA)
    out = prioritized_inputs(*u, F, KAPPA)
    if all(1e-9 * F < x < F * (1 - 1e-9) for x in f):
        assert out == u  # inside the range: untouched, to the bit
    else:  # a rotor at its edge: the range's bounds are rounded too (1e-12 of F)
        np.testing.assert_allclose(out, u, rtol=0, atol=1e-12 * F)


@settings(deadline=None)
@given(command)
def test_roll_and_pitch_come_first_then_thrust(u):
    t, r, p, y = prioritized_inputs(*u, F, KAPPA)
    assert r == min(max(u[1], -F), F) and p == min(max(u[2], -F), F)  # kept, within one rotor's range
    m = abs(r) + abs(p)
    if m <= u[0] <= 4 * F - m:  # some yaw torque keeps this thrust possible: it is kept
        assert t == u[0]
    else:  # the nearest thrust with which roll and pitch stay possible
        assert t == (m if u[0] < m else 4 * F - m)


@settings(deadline=None)
@given(command)
def test_yaw_gives_way_only_as_far_as_a_rotor_limit(u):
    out = prioritized_inputs(*u, F, KAPPA)
    if out[3] != u[3]:
        _, f = in_range(out)
        # moved to the edge of the range: one rotor is empty or full (1e-9 of F)
        assert min(min(abs(x), abs(x - F)) for x in f) <= 1e-9 * F, (u, out, f)
        nudged = (out[0], out[1], out[2], out[3] + math.copysign(1e-6, u[3] - out[3]))
        assert not in_range(nudged, tol=1e-9)[0]  # any nearer the command leaves the range


def test_a_run_with_rotors_keeps_every_rotor_in_range_and_the_attitude_first():
    f_max = 2.0 * 2.0 * 9.81 / 4  # four rotors, thrust-to-weight 2 for the 2 kg vehicle
    base = circle_scenario(t_final=3.0)
    lim = ff.Limits(thrust_max=4 * f_max, roll_pitch_input_max=f_max, yaw_torque_max=2 * KAPPA * f_max,
                    rotor_thrust_max=f_max, drag_to_thrust=KAPPA)
    box = ff.Limits(thrust_max=4 * f_max, roll_pitch_input_max=f_max, yaw_torque_max=2 * KAPPA * f_max)
    runs = {k: ff.simulate(base.replace(vehicles=(base.vehicles[0].replace(limits=v),)))
            for k, v in (("rotors", lim), ("box", box))}
    u = runs["rotors"].aux[:, 0, L.A_U:L.A_U + 4]  # u1 ... u4 applied
    f = np.array([rotor_thrusts(*row, KAPPA) for row in u])
    assert runs["rotors"].ok
    assert f.min() >= -1e-12 * f_max and f.max() <= f_max * (1 + 1e-12)
    fb = np.array([rotor_thrusts(*row, KAPPA) for row in runs["box"].aux[:, 0, L.A_U:L.A_U + 4]])
    assert fb.min() < -0.1 * f_max or fb.max() > 1.1 * f_max  # the box limits alone ask more than the rotors give


def test_the_plus_inputs_are_the_plus_mixer():
    """rotor_thrusts (the paper's inputs to the + layout's thrusts) and mixer_matrix('+') describe one
    vehicle: M f = [u1, l u2, l u3, u4] (to 1e-12 N; the reviewer's check that found u2's sign reversed)."""
    from formflight.model.rotors import mixer_matrix

    u = (4.0, 0.3, 0.2, 0.01)
    f = np.array(rotor_thrusts(*u, KAPPA))
    np.testing.assert_allclose(mixer_matrix("+", 0.1, KAPPA) @ f, [4.0, 0.1 * 0.3, 0.1 * 0.2, 0.01], atol=1e-12)
