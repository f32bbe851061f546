"""Bad parameters raise one ConfigError naming the field, the value and what is allowed."""

import math

import pytest

import formflight as ff


@pytest.mark.parametrize("make, field", [
    (lambda: ff.PAPER.replace(mass=-1.0), "mass"),
    (lambda: ff.PAPER.replace(inertia=(1.0, math.nan, 1.0)), "inertia[1]"),
    (lambda: ff.NSTSTSMGains(p1=8), "nststsm.p1"),
    (lambda: ff.NSTSTSMGains(p1=5, q1=5), "nststsm.p1"),
    (lambda: ff.NSTSTSMGains(p1=11, q1=5), "nststsm.p1"),
    (lambda: ff.NSTSTSMGains(k1=(1, 1, math.nan, 1, 1, 1)), "nststsm.k1[2]"),
    (lambda: ff.SimConfig(dt=0.0), "sim.dt"),
    (lambda: ff.SimConfig(dt=-1e-3), "sim.dt"),
    (lambda: ff.SimConfig(integrator="rk5"), "sim.integrator"),
    (lambda: ff.ControllerConfig(kind="nstsm"), "controller.kind"),
    (lambda: ff.ControllerConfig(kind="stsm"), "controller.gains"),
    (lambda: ff.ObserverGains(gamma=0.3), "observer.gamma"),
])
def test_bad_values_name_the_field(make, field):
    with pytest.raises(ff.ConfigError) as info:
        make()
    assert info.value.field == field
    assert "allowed" in str(info.value)


def test_unknown_leader_is_rejected_with_suggestion():
    lead = ff.VehicleSpec(name="leader", reference=ff.circle())
    fol = ff.VehicleSpec(name="f1", follower=ff.FollowerSpec("leadr", 1.0, 1.0))
    with pytest.raises(ff.ConfigError) as info:
        ff.Scenario(vehicles=(lead, fol))
    assert info.value.field == "vehicle.f1.follower.leader"
    assert "did you mean 'leader'" in str(info.value)


def test_leader_cycle_is_rejected():
    a = ff.VehicleSpec(name="a", follower=ff.FollowerSpec("b", 1.0, 0.0))
    b = ff.VehicleSpec(name="b", follower=ff.FollowerSpec("a", 1.0, 0.0))
    with pytest.raises(ff.ConfigError, match="cycle"):
        ff.Scenario(vehicles=(a, b))


def test_typo_in_controller_kind_suggests():
    with pytest.raises(ff.ConfigError, match="did you mean 'nststsm'"):
        ff.ControllerConfig(kind="nststm")
