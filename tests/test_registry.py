"""Laws of your own (formflight.control.registry): registered, compiled, flown everywhere a built-in law flies.

The reference law is a registered copy of the built-in STSM law, written with the same operations
in the same order. Its runs are compared with the built-in's to the last bit (tolerance 0): the
kernel hands the copy the same errors, states and gains, and applies its term exactly as it applies
the built-in one; a difference of one ulp anywhere (a gain in the wrong slot, a state rate in the
wrong place, an error against another reference) would show.
"""

from __future__ import annotations

import importlib.util
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import formflight as ff
from formflight.cli import main
from formflight.control.registry import call_law, registered
from formflight.scenarios.files import build, load
from formflight.sim.result import STATE_NAMES
from formflight.study.experiment import variants, with_kind

from .conftest import circle_scenario, formation_scenario

ROOT = Path(__file__).resolve().parent.parent
COMMON = 55  # the states before a registered law's second state (z2), which the built-in laws leave at 0


def stsm_term(e1, e2, z1, z2, g):
    c, k1 = g[0], g[1]
    s = c * e1 + e2
    root = math.sqrt(abs(s))
    return -c * e2 - k1 * (root if s >= 0.0 else -root) + z1, s


def stsm_rates(e1, e2, z1, z2, g):
    s = g[0] * e1 + e2
    return -g[2] * (1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)), 0.0


@pytest.fixture(scope="module")
def stsm_copy():
    law = ff.register_law("stsm-copy", stsm_term, stsm_rates, gains=("c", "k1", "k2"), states=1,
                          reaching=("k1", "k2"), from_nststsm=lambda g: {"c": g.beta, "k1": g.k1, "k2": g.k2},
                          replace=True)
    yield law
    ff.unregister_law("stsm-copy")


def two_state_term(e1, e2, z1, z2, g):
    # a PD law plus the two states, which integrate constants: z1 = g[2] t, z2 = g[3] t
    return -g[0] * e1 - g[1] * e2 + 0.0 * (z1 + z2), e1


def two_state_rates(e1, e2, z1, z2, g):
    return g[2], g[3]


def test_a_registered_copy_of_stsm_flies_as_the_built_in_to_the_last_bit(stsm_copy):
    s = circle_scenario(t_final=2.0)
    a = ff.simulate(with_kind(s, "stsm"))
    b = ff.simulate(with_kind(s, "stsm-copy"))
    assert a.ok and b.ok
    np.testing.assert_array_equal(a.state[:, :, :COMMON], b.state[:, :, :COMMON])
    np.testing.assert_array_equal(a.aux, b.aux)
    assert b.config["controller_kinds"] == {"uav": "stsm-copy"}


def test_a_formation_of_registered_laws_on_three_threads_equals_one_thread(stsm_copy):
    s = formation_scenario(t_final=3.0)
    vs = tuple(v.replace(controller=ff.ControllerConfig(kind="stsm-copy", gains=ff.equal_gain_baseline(
        "stsm-copy", v.controller.gains))) for v in s.vehicles)
    s = s.replace(vehicles=vs)
    one, three = ff.simulate(s, threads=1), ff.simulate(s, threads=3)
    assert one.ok
    np.testing.assert_array_equal(one.state, three.state)
    np.testing.assert_array_equal(one.aux, three.aux)


def test_a_batch_of_a_registered_law_equals_its_runs_alone(stsm_copy):
    base = with_kind(circle_scenario(t_final=1.0), "stsm-copy")
    runs = [base.replace(vehicles=(base.vehicles[0].replace(position=(0.1 * k, 0.0, 0.0)),)) for k in range(3)]
    batch = ff.simulate_batch(runs, threads=2)
    assert batch.kernel == "scalar"
    for r, s in zip(batch.runs, runs):
        np.testing.assert_array_equal(r.state, ff.simulate(s).state)


def test_the_lanes_refuse_a_registered_law_by_name(stsm_copy):
    base = with_kind(circle_scenario(t_final=0.1), "stsm-copy")
    with pytest.raises(ff.ConfigError, match="registered law 'stsm-copy'"):
        ff.simulate_batch([base] * 16, lanes=True)


def test_the_step_by_step_controller_flies_a_registered_law_as_the_built_in(stsm_copy):
    outs = []
    for kind in ("stsm", "stsm-copy"):
        ctrl = ff.TrackingController(ff.ControllerConfig(kind=kind, gains=ff.equal_gain_baseline(kind)))
        x, ref, out = np.zeros(12), ff.circle(), []
        for k in range(200):
            u = ctrl.update(k * 1e-3, x, ref)
            out.append(u)
            x = x + 1e-3 * ff.plant_rhs(x, u, np.zeros(6), ff.PAPER)
        outs.append(np.array(out))
    assert np.all(np.isfinite(outs[1]))
    np.testing.assert_array_equal(outs[0], outs[1])


def test_two_law_states_are_integrated_for_every_vehicle():
    ff.register_law("two-state", two_state_term, two_state_rates, gains=("kp", "kd", "r1", "r2"), states=2,
                    defaults={"kp": 4.0, "kd": 4.0, "r1": 1.0, "r2": -2.0}, replace=True)
    try:
        s = formation_scenario(t_final=0.5)
        s = s.replace(vehicles=(s.vehicles[0].replace(controller=ff.ControllerConfig(
            kind="two-state", gains=ff.LawGains("two-state"))),) + s.vehicles[1:])
        r = ff.simulate(s, threads=1)
        assert r.ok
        z1 = STATE_NAMES.index("controller.z.x")
        z2 = STATE_NAMES.index("controller.z2.psi")
        # RK4 integrates a constant rate exactly up to the rounding of the sums (1e-12 over 1000 steps)
        np.testing.assert_allclose(r.state[:, 0, z1], r.time, atol=1e-12)
        np.testing.assert_allclose(r.state[:, 0, z2], -2.0 * r.time, atol=1e-12)
        assert np.all(r.state[:, 1:, z2] == 0.0)  # the followers fly NSTSTSM: no second state
    finally:
        ff.unregister_law("two-state")


def test_gains_reach_the_law_channel_by_channel_in_the_declared_order():
    def term(e1, e2, z1, z2, g):
        return g[1], g[0]

    ff.register_law("gain-echo", term, gains=("a", "b"), defaults={"a": [1, 2, 3, 4, 5, 6], "b": 0.5}, replace=True)
    try:
        s = circle_scenario(t_final=0.01)
        s = s.replace(vehicles=(s.vehicles[0].replace(controller=ff.ControllerConfig(
            kind="gain-echo", gains=ff.LawGains("gain-echo", {"b": [10, 20, 30, 40, 50, 60]}))),))
        r = ff.simulate(s)
        np.testing.assert_array_equal(r.signal("sliding", 0)[0], [1, 2, 3, 4, 5, 6])
    finally:
        ff.unregister_law("gain-echo")


def test_the_compiled_functions_can_be_called_from_python(stsm_copy):
    (w, s), (dz1, dz2) = call_law("stsm-copy", 0.1, -0.3, 0.2, 0.0, [5.0, 8.0, 1.0])
    assert s == pytest.approx(5 * 0.1 - 0.3)
    assert w == pytest.approx(-5 * -0.3 - 8 * math.sqrt(0.2) + 0.2)
    assert (dz1, dz2) == (-1.0, 0.0)


@pytest.mark.parametrize("kwargs, field, allowed", [
    ({"name": "nststsm"}, "law name", "other than the built-in"),
    ({"name": "Bad Name"}, "law name", "lower-case"),
    ({"states": 3}, "law x: states", "0, 1 or 2"),
    ({"rates": None, "states": 1}, "law x: rates", "for a law with 1 state"),
    ({"gains": ()}, "law x: gains", "1 to 8"),
    ({"gains": ("a", "a")}, "law x: gains", "distinct"),
    ({"reaching": ("k9",)}, "law x: reaching", "one of its gains"),
    ({"defaults": {"c": [1, 2]}}, "law x: defaults.c", "6 finite numbers"),
])
def test_registration_names_what_is_wrong(kwargs, field, allowed):
    args = {"name": "x", "term": stsm_term, "rates": stsm_rates, "gains": ("c", "k1", "k2"), "states": 1}
    args.update(kwargs)
    name, term, rates = args.pop("name"), args.pop("term"), args.pop("rates")
    with pytest.raises(ff.ConfigError) as err:
        ff.register_law(name, term, rates, **args)
    assert err.value.field == field and allowed in err.value.allowed
    assert "x" not in ff.registered_names()


def test_a_law_numba_cannot_compile_is_refused_with_numba_s_reason():
    def helper(x):
        return x

    def term(e1, e2, z1, z2, g):
        return helper(e1), e2

    def one_value(e1, e2, z1, z2, g):
        return e1

    with pytest.raises(ff.ConfigError, match="Untyped global name 'helper'"):
        ff.register_law("uncompilable", term, gains=("c",))
    with pytest.raises(ff.ConfigError, match="law one-value: term"):
        ff.register_law("one-value", one_value, gains=("c",))
    assert not {"uncompilable", "one-value"} & set(ff.registered_names())


def test_law_gains_are_checked_against_the_law(stsm_copy):
    with pytest.raises(ff.ConfigError, match="did you mean 'k1'"):
        ff.LawGains("stsm-copy", {"k_1": 1.0})
    with pytest.raises(ff.ConfigError, match="stsm-copy.c = 'missing'"):
        ff.LawGains("stsm-copy")  # no defaults registered
    with pytest.raises(ff.ConfigError, match="LawGains"):
        ff.ControllerConfig(kind="stsm-copy", gains=ff.STSMGains())
    with pytest.raises(ff.ConfigError, match="registered law"):
        ff.LawGains("nobody")


def test_two_registered_laws_in_one_scenario_are_refused(stsm_copy):
    ff.register_law("other", stsm_term, stsm_rates, gains=("c", "k1", "k2"), states=1,
                    defaults={"c": 5.0, "k1": 8.0, "k2": 1.0}, replace=True)
    try:
        s = formation_scenario(t_final=0.1)
        cc = [ff.ControllerConfig(kind="other", gains=ff.LawGains("other")),
              ff.ControllerConfig(kind="stsm-copy", gains=ff.equal_gain_baseline("stsm-copy"))]
        s = s.replace(vehicles=tuple(v.replace(controller=cc[k % 2]) for k, v in enumerate(s.vehicles)))
        with pytest.raises(ff.ConfigError, match="at most one registered law"):
            ff.simulate(s)
    finally:
        ff.unregister_law("other")


def loads(text: str):
    return build(tomllib.loads(text), "test")


FILE = """
name = "mine"
compare = {compare}
[sim]
dt = 1e-3
t_final = {t_final}
[[vehicle]]
name = "uav"
reference = {{ kind = "circle" }}
[vehicle.controller]
kind = "{kind}"
{gains}
"""


def test_a_scenario_file_names_the_registered_law_and_its_gains(stsm_copy):
    sf = loads(FILE.format(compare="[]", t_final=0.5, kind="stsm-copy",
                           gains="gains = { c = 5.0, k1 = [8, 8, 5, 30, 30, 30], k2 = [1, 1, 1, 10, 10, 10] }"))
    g = sf.scenario.vehicles[0].controller.gains
    assert g.values["k1"] == (8.0, 8.0, 5.0, 30.0, 30.0, 30.0) and g.values["c"] == (5.0,) * 6
    with pytest.raises(ff.ConfigError, match=r"vehicle\[0\]\.controller\.gains\.k3 .*a gain of stsm-copy"):
        loads(FILE.format(compare="[]", t_final=0.5, kind="stsm-copy", gains="gains = { c = 5.0, k3 = 1.0 }"))
    with pytest.raises(ff.ConfigError, match="did you mean 'stsm-copy'"):
        loads(FILE.format(compare="[]", t_final=0.5, kind="stsm-cpy", gains=""))
    with pytest.raises(ff.ConfigError, match=r"compare\[1\]"):
        loads(FILE.format(compare='["nststsm", "unknown"]', t_final=0.5, kind="nststsm", gains=""))


def test_the_comparison_rules_scale_only_the_declared_reaching_gains(stsm_copy):
    sf = loads(FILE.format(compare='["nststsm", "stsm", "stsm-copy"]', t_final=3.0, kind="nststsm", gains=""))
    by = {v.label: v for v in variants(sf, "equal-peak")}
    stsm, copy = by["stsm"], by["stsm-copy"]
    g, base = copy.scenario.vehicles[0].controller.gains, ff.paper_gains("circle")
    assert copy.scale == pytest.approx(stsm.scale, rel=1e-12)  # the same law, so the same bisection
    np.testing.assert_allclose(g.values["k1"], np.multiply(base.k1, copy.scale), rtol=1e-15)
    np.testing.assert_allclose(g.values["k2"], np.multiply(base.k2, copy.scale), rtol=1e-15)
    assert g.values["c"] == base.beta


def _load_example():
    spec = importlib.util.spec_from_file_location("gsta_example", ROOT / "examples" / "generalized_super_twisting.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_example_law_is_moreno_s_generalized_super_twisting():
    mod = _load_example()
    try:
        law = registered("gsta")
        c, k1, k2, k3 = 5.0, 8.0, 1.0, 0.5
        e1, e2 = 0.02, -0.3
        s = c * e1 + e2
        (w, s_), (dz, _) = call_law(law, e1, e2, 0.1, 0.0, [c, k1, k2, k3])
        assert s_ == pytest.approx(s, rel=1e-15)
        phi1 = -math.sqrt(-s) + k3 * s
        phi2 = -0.5 - 1.5 * k3 * math.sqrt(-s) + k3**2 * s
        assert w == pytest.approx(-c * e2 - k1 * phi1 + 0.1, rel=1e-14)
        assert dz == pytest.approx(-k2 * phi2, rel=1e-14)
        # phi2 = phi1' phi1 (Moreno 2009), checked by a central difference (1e-6 relative)
        h = 1e-6
        d1 = (call_law(law, e1 + h / c, e2, 0, 0, [c, 1, 1, k3])[0][0]
              - call_law(law, e1 - h / c, e2, 0, 0, [c, 1, 1, k3])[0][0]) / (2 * h)  # = -phi1'(s)
        assert -k2 * (-d1) * phi1 == pytest.approx(dz, rel=1e-6)
        g = mod.from_nststsm(ff.paper_gains("circle"))
        assert g["k1"][0] * g["k3"][0] == pytest.approx(8.0)  # far from s: NSTSTSM's k1 |s|
    finally:
        ff.unregister_law("gsta")
        sys.modules.pop("gsta_example", None)


def test_the_example_runs_through_formflight_run_and_the_comparison(tmp_path):
    out = tmp_path / "gsta"
    res = CliRunner().invoke(main, ["run", str(ROOT / "examples" / "gsta-circle.toml"), "--law",
                                    str(ROOT / "examples" / "generalized_super_twisting.py"), "--out", str(out),
                                    "--no-figures", "--t-final", "4", "--rule", "equal-rms"])
    try:
        assert res.exit_code == 0, res.output
        import json

        m = json.loads((out / "metrics.json").read_text())
        runs = {r["label"]: r for r in m["runs"]}
        assert set(runs) == {"nststsm", "stsm", "fntsm", "gsta"}
        assert runs["gsta"]["status"] == "ok" and runs["gsta"]["baseline_scale"] != 1.0
        assert "gsta" in (out / "tables" / "table2_position_convergence.md").read_text()
    finally:
        ff.unregister_law("gsta")


def test_a_law_file_that_fails_is_named_with_exit_status_2(tmp_path):
    bad = tmp_path / "bad_law.py"
    bad.write_text("import formflight as ff\nraise RuntimeError('no such gain table')\n")
    res = CliRunner().invoke(main, ["show", "paper-circle", "--law", str(bad)])
    assert res.exit_code == 2
    assert "--law" in res.output and "bad_law.py" in res.output and "RuntimeError: no such gain table" in res.output
    assert "Traceback" not in res.output
    res = CliRunner().invoke(main, ["show", str(ROOT / "examples" / "gsta-circle.toml")])
    assert res.exit_code == 2 and "compare[3]" in res.output and "'gsta'" in res.output


def test_a_shipped_scenario_loads_as_before_with_laws_registered(stsm_copy):
    sf = load("paper-circle")
    assert [v.label for v in variants(sf, "equal-gains")] == ["nststsm", "stsm", "fntsm", "tsm"]
