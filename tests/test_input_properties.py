"""Every field of the scenario schema, and the constructors behind it, against generated values.

For each value a shipped scenario sets (every key of the schema reachable from paper-circle and
paper-formation, defaults filled), hypothesis draws values the schema refuses (strings, booleans,
NaN, infinities, values outside the range, non-integers, wrong lengths, names not among the
choices) and checks:

* the file (``formflight.scenarios.files.build``, the path of ``--set``) raises ``ConfigError``
  naming that key;
* the constructors alone (``files.objects``, handed the checked table with the bad value put
  back, so the schema is bypassed) refuse it too, naming the same field: the Python API is as
  strict as the files;

and draws values the schema allows, which neither refuses. Keys the files have and the API does
not (the analysis settings, the comparison list, names and descriptions) are tested on the file
path only; keys tied to another (a step count that must divide, p < q) are drawn valid with that
tie kept.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import formflight as ff
from formflight.model import params as model_params
from formflight.scenarios import files
from formflight.scenarios.schema import MAX_INTEGER, Bool, Either, Kinded, Num, Str, StrList, Table, TableList, Vec

FILE_ONLY = ("name", "description", "seed", "compare", "baseline_rule", "analysis.")  # no constructor behind them


def _leaves(node: Any, value: Any, key: list[str], field: str, out: list) -> None:
    """(the --set key, the ConfigError field, the schema node) of every value set in ``value``."""
    if isinstance(node, Table):
        for k, child in node.fields.items():
            if k in value and value[k] is not None:
                _leaves(child, value[k], key + [k], f"{field}.{k}" if field else k, out)
    elif isinstance(node, Kinded):
        _leaves(node.variants[value["kind"]], value, key, field, out)
        out.append((".".join(key + ["kind"]), f"{field}.kind", Str(choices=tuple(node.variants))))
    elif isinstance(node, Either):
        if isinstance(value, dict):
            _leaves(node.table, value, key, field, out)
        else:
            out.append((".".join(key), field, Str(choices=node.names)))
    elif isinstance(node, TableList):
        for i, item in enumerate(value):
            _leaves(node.item, item, key + [str(i)], f"{field}[{i}]", out)
    else:
        out.append((".".join(key), field, node))


def _checked(name: str) -> dict:
    return files.SCHEMA.check("", files.read_toml(files.locate(name)))


LEAVES: dict[str, tuple[str, str, Any, dict]] = {}
for _scenario in ("paper-circle", "paper-formation"):
    _cfg = _checked(_scenario)
    _found: list = []
    _leaves(files.SCHEMA, _cfg, [], "", _found)
    for _key, _field, _node in _found:
        _kind = _field.split("].", 1)[-1]  # one vehicle of each sort (leader, follower) is enough
        if not any(f.split("].", 1)[-1] == _kind for f in LEAVES):
            LEAVES[_field] = (_scenario, _key, _node, _cfg)
# the vehicles' names are looked up by the followers: the vehicle tables' other keys are what matters
LEAVES = {f: v for f, v in LEAVES.items() if not f.endswith("].name") and not f.endswith("follower.leader")
          and not f.endswith("follower.neighbours")}


def _strictly_out(node: Num):
    outs = []
    if node.lo is not None:
        lo = node.lo
        outs.append(st.integers(max_value=int(math.ceil(lo)) - (0 if node.lo_open else 1)) if node.integer
                    else st.floats(max_value=lo, exclude_max=not node.lo_open, allow_nan=False, allow_infinity=False))
    if node.hi is not None:
        hi = node.hi
        outs.append(st.integers(min_value=int(math.floor(hi)) + (0 if node.hi_open else 1)) if node.integer
                    else st.floats(min_value=hi, exclude_min=not node.hi_open, allow_nan=False, allow_infinity=False))
    return outs


def invalid(node: Any):
    """Values the schema node refuses."""
    junk = st.one_of(st.text(max_size=4).filter(lambda s: s not in ("inf", "+inf")), st.booleans())
    if isinstance(node, Num):
        bad = [junk, st.just(math.nan), *_strictly_out(node)]
        if not node.allow_inf:
            bad.append(st.sampled_from([math.inf, -math.inf]))
        if node.integer:
            bad += [st.floats(allow_nan=False, allow_infinity=False),  # 2.0 is not an integer either
                    st.integers(min_value=MAX_INTEGER + 1, max_value=10**30)]
        return st.one_of(bad)
    if isinstance(node, Vec):
        elem = st.one_of(junk, st.just(math.nan), st.sampled_from([math.inf, -math.inf]))
        if node.lo is not None:
            elem = st.one_of(elem, st.floats(max_value=node.lo, exclude_max=not node.lo_open, allow_nan=False,
                                             allow_infinity=False))
        good = st.floats(min_value=1.0, max_value=2.0)
        wrong_place = st.tuples(st.integers(0, node.n - 1), elem).map(
            lambda ie: [ie[1] if i == ie[0] else 1.5 for i in range(node.n)])
        wrong_length = st.lists(good, max_size=8).filter(lambda v: len(v) != node.n)
        return st.one_of(wrong_place, wrong_length, st.text(max_size=3), st.booleans())
    if isinstance(node, Str):
        names = st.text(max_size=6).filter(lambda s: not node.options() or s not in node.options())
        return st.one_of(st.integers(), st.floats(allow_nan=False), st.booleans(),
                         names if node.options() else st.nothing())
    if isinstance(node, Bool):
        return st.one_of(st.integers(), st.text(max_size=4), st.floats(allow_nan=False))
    if isinstance(node, StrList):
        return st.one_of(st.text(max_size=3), st.lists(st.text(max_size=4).filter(lambda s: s not in node.options()),
                                                       min_size=1, max_size=3))
    raise AssertionError(f"no strategy for {node!r}")


def _set(cfg: dict, key: str, value: Any) -> dict:
    out = copy.deepcopy(cfg)
    files.apply_override(out, key, value)
    return out


def _names_field(err: ff.ConfigError, field: str) -> bool:
    return err.field == field or err.field.startswith(field + "[")


def _api_names(err: ff.ConfigError, field: str) -> bool:
    """The constructor's field ends as the file's key (the constructors know no vehicle index)."""
    leaf = field.rsplit(".", 1)[-1].split("[")[0]
    got = err.field.rsplit(".", 1)[-1].split("[")[0]
    return got == leaf or (leaf, got) == ("tilt_max_deg", "tilt_max")  # Limits takes radians


PROPERTY = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SCHEMA_FIELDS = sorted(LEAVES)
# a kind or a preset name selects which constructor the file calls: the API has no such switch,
# its own constructors (ControllerKind.parse, preset, paper_gains, TABLE6) are tested below
SELECTORS = (".kind", ".row", "controller.gains", "controller.bands", "].params", "].model", ".preset",
             # file conveniences the API writes as other values: actuator_model = 'rotors' sets the
             # actuator lag and rotor limits from the preset, model_error scales the model's parameters
             ".actuator_model", ".model_error.mass", ".model_error.inertia")
API_FIELDS = [f for f in SCHEMA_FIELDS if not f.startswith(FILE_ONLY) and not isinstance(LEAVES[f][2], StrList)
              and not f.endswith(SELECTORS)]


@pytest.mark.parametrize("field", SCHEMA_FIELDS)
@PROPERTY
@given(data=st.data())
def test_the_file_refuses_an_invalid_value_naming_the_key(field, data):
    scenario, key, node, _cfg = LEAVES[field]
    raw = files.read_toml(files.locate(scenario))
    value = data.draw(invalid(node), label=field)
    with pytest.raises(ff.ConfigError) as err:
        files.build(_set(raw, key, value))
    assert _names_field(err.value, field), (field, value, str(err.value))


@pytest.mark.parametrize("field", API_FIELDS)
@PROPERTY
@given(data=st.data())
def test_the_constructors_refuse_what_the_schema_refuses(field, data):
    scenario, key, node, cfg = LEAVES[field]
    value = data.draw(invalid(node), label=field)
    with pytest.raises(ff.ConfigError) as err:
        files.objects(_set(cfg, key, value))
    assert _api_names(err.value, field), (field, value, str(err.value))


def _magnitudes(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool):
    """Numbers a user would set: 0 (where allowed) or of magnitude 1e-6 to 1e6, inside [lo, hi]."""
    def inside(x: float) -> bool:
        return (lo is None or (lo < x if lo_open else lo <= x)) and (hi is None or (x < hi if hi_open else x <= hi))

    if lo is not None and hi is not None:  # a narrow range: drawn in it
        return st.floats(lo, hi, exclude_min=lo_open, exclude_max=hi_open).filter(lambda x: x == 0 or abs(x) >= 1e-6)
    sizes = st.one_of(st.floats(1e-6, 1e6), st.floats(-1e6, -1e-6), st.just(0.0))
    return sizes.filter(inside)


def valid(node: Any):
    """Values the schema node accepts (kept away from the bounds that other keys tie them to)."""
    if isinstance(node, Num):
        if node.integer:
            lo = 0 if node.lo is None else int(math.ceil(node.lo)) + (1 if node.lo_open else 0)
            return st.integers(lo, 10**6 if node.hi is None else int(node.hi))
        return _magnitudes(node.lo, node.hi, node.lo_open, node.hi_open)
    if isinstance(node, Vec):
        elem = _magnitudes(node.lo, None, node.lo_open, False)
        return st.one_of(elem, st.lists(elem, min_size=node.n, max_size=node.n))
    if isinstance(node, Str):
        return st.sampled_from(node.options()) if node.options() else st.text(min_size=1, max_size=6)
    if isinstance(node, Bool):
        return st.booleans()
    raise AssertionError(f"no strategy for {node!r}")


# keys tied to others: a step of a size that divides the run, integer exponents p < q (odd, for the
# laws), gamma1 > p/q, a kind that needs its own gains, windows and the like: drawn in their own tests
TIED = ("sim.dt", "sim.t_final", ".p1", ".q1", ".p", ".q", ".gamma1", ".kind", ".row", ".preset",
        "controller.gains", "params", "model", "analysis.", "compare", "disturbance.", "reference.period",
        "sim.control_every", "sim.record_every", "limits.thrust_min", "name",
        "sensors.",  # noise and delay: for plant = 'rigid-body' only (the delay a whole number of periods)
        "follower.link.")  # likewise a late or lossy link (tests/test_flight.py)


@pytest.mark.parametrize("field", [f for f in SCHEMA_FIELDS if not any(t in f for t in TIED)])
@PROPERTY
@given(data=st.data())
def test_valid_values_pass_the_file_and_the_constructors(field, data):
    scenario, key, node, cfg = LEAVES[field]
    raw = files.read_toml(files.locate(scenario))
    value = data.draw(valid(node), label=field)
    files.build(_set(raw, key, value))  # no ConfigError: the schema, then the constructors (files.objects)


@given(st.sampled_from([1e-3, 5e-4, 2e-3, 0.01]), st.integers(1, 5000))
@PROPERTY
def test_a_run_of_whole_steps_is_accepted_and_a_fraction_of_one_refused(dt, n):
    raw = _set(_set(files.read_toml(files.locate("paper-circle")), "sim.dt", dt), "sim.t_final", n * dt)
    files.build(raw)
    with pytest.raises(ff.ConfigError, match="sim.t_final"):
        files.build(_set(raw, "sim.t_final", (n + 0.5) * dt))


def test_every_schema_field_is_drawn():
    """The walk reaches the keys of every kind of node (a guard against a silently empty test)."""
    assert len(SCHEMA_FIELDS) > 50
    kinds = {type(LEAVES[f][2]).__name__ for f in SCHEMA_FIELDS}
    assert {"Num", "Vec", "Str", "Bool", "StrList"} <= kinds


# the public constructors with a field each, and values each refuses (named as in the files)
CONSTRUCTORS = {
    "mass": lambda v: model_params.PAPER.replace(mass=v),
    "arm_length": lambda v: model_params.PAPER.replace(arm_length=v),
    "sim.dt": lambda v: ff.SimConfig(dt=v),
    "sim.t_final": lambda v: ff.SimConfig(t_final=v),
    "reference.radius": lambda v: ff.circle(radius=v),
    "reference.period": lambda v: ff.circle(period=v),
    "threads": lambda v: ff.simulate(ff.Scenario(vehicles=(ff.VehicleSpec(name="uav", reference=ff.hover()),),
                                                 sim=ff.SimConfig(dt=1e-3, t_final=0.002)), threads=v),
}


@pytest.mark.parametrize("make, field", [
    (lambda: ff.ControllerConfig(kind="nstsm"), "controller.kind"),
    (lambda: ff.ControllerConfig(kind=0), "controller.kind"),
    (lambda: ff.paper_gains("bogus"), "paper gains case"),
    (lambda: model_params.preset("bogus"), "vehicle preset"),
])
def test_the_selectors_of_the_files_have_checked_constructors(make, field):
    with pytest.raises(ff.ConfigError) as err:
        make()
    assert err.value.field.endswith(field), str(err.value)


@pytest.mark.parametrize("field", sorted(CONSTRUCTORS))
@PROPERTY
@given(value=st.one_of(st.text(max_size=4), st.booleans(), st.just(math.nan), st.just(-math.inf),
                       st.floats(max_value=0.0, allow_nan=False, allow_infinity=False)))
def test_the_public_constructors_refuse_non_numbers_and_non_positive_values(field, value):
    with pytest.raises(ff.ConfigError) as err:
        CONSTRUCTORS[field](value)
    assert err.value.field == field, str(err.value)
