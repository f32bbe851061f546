"""Formations of many vehicles: shapes, leader graphs, string stability and separation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import formflight as ff
from formflight.analysis.formations import amplification, separation, string_stability
from formflight.model.shapes import SHAPES, leader_graph, shape_offsets
from formflight.scenarios.files import build, load

#: Round-off of a few products and sums of the spacing (m)
EXACT = 1e-12


def _pairwise(o):
    return np.linalg.norm(o[:, None, :] - o[None, :, :], axis=2)


@pytest.mark.parametrize("shape", [s for s in SHAPES if s != "offsets"])
@settings(max_examples=25, deadline=None)
@given(n=st.integers(2, 60), spacing=st.floats(0.2, 5.0))
def test_every_shape_keeps_its_vehicles_at_least_a_spacing_apart(shape, n, spacing):
    o = shape_offsets(shape, n, spacing)
    assert o.shape == (n, 3) and np.all(o[0] == 0.0)
    d = _pairwise(o) + np.eye(n) * 1e9
    assert d.min() >= spacing * (1 - 1e-12)


def test_the_shapes_have_their_stated_geometry():
    d = 1.5
    line = shape_offsets("line", 5, d)
    np.testing.assert_allclose(line[:, 1], [0, d, -d, 2 * d, -2 * d], atol=EXACT)
    np.testing.assert_allclose(line[:, 0], 0.0, atol=EXACT)
    col = shape_offsets("column", 4, d)
    np.testing.assert_allclose(col[:, 0], [0, -d, -2 * d, -3 * d], atol=EXACT)
    wedge = shape_offsets("wedge", 5, d)
    for p in wedge[1:]:  # on the two arms, 45 degrees either side of straight behind
        assert abs(abs(math.atan2(p[1], -p[0])) - math.pi / 4) < EXACT
    np.testing.assert_allclose(np.linalg.norm(wedge[1:3], axis=1), d, atol=EXACT)
    ring = shape_offsets("ring", 13, d)
    r = np.linalg.norm(ring[1:, :2], axis=1)
    np.testing.assert_allclose(r, r[0], atol=EXACT)
    gaps = np.linalg.norm(ring[1:] - np.roll(ring[1:], 1, axis=0), axis=1)
    np.testing.assert_allclose(gaps, d, atol=EXACT)  # neighbours a spacing apart
    grid = shape_offsets("grid", 9, d)
    assert np.all(grid[:, 0] <= EXACT)  # behind or beside the leader
    np.testing.assert_allclose(np.sort(_pairwise(grid)[0])[1:4], [d, d, d], atol=EXACT)  # three neighbours of the leader
    stacked = shape_offsets("wedge", 3, d, layers=2, layer_spacing=0.8)
    np.testing.assert_allclose(stacked[3:, 2], 0.8, atol=EXACT)
    np.testing.assert_allclose(stacked[3:, :2], stacked[:3, :2], atol=EXACT)


def test_the_leader_graph_places_each_follower_at_its_offset_from_its_leader():
    o = shape_offsets("grid", 16, 1.0, layers=2)
    for topology in ("tree", "chain", "star"):
        links = leader_graph(o, topology)
        assert [g.follower for g in links] == list(range(1, len(o)))
        for g in links:
            assert g.leader < g.follower  # leaders come first
            np.testing.assert_allclose([g.lam_x, g.lam_y], o[g.leader, :2] - o[g.follower, :2], atol=EXACT)
            assert g.dz == o[g.follower, 2] - o[g.leader, 2]  # above its leader
    assert all(g.leader == 0 for g in leader_graph(o, "star"))
    tree = leader_graph(shape_offsets("wedge", 9, 1.0), "tree")
    assert [g.leader for g in tree] == [0, 0, 1, 2, 3, 4, 5, 6]  # each arm a chain


def test_a_formation_table_expands_into_its_vehicles_and_errors_name_the_key():
    raw = {"name": "t", "vehicle": [{"name": "lead", "position": [1.0, 2.0, 1.0], "attitude": [0.0, 0.0, math.pi / 2],
                                     "reference": {"kind": "hover", "x": 1.0, "y": 2.0, "z": 1.0}}],
           "formation": {"shape": "column", "count": 3, "spacing": 2.0, "topology": "chain",
                         "follower": {"controller": {"gains": "paper-follower"}}}}
    sc = build(raw).scenario
    assert [v.name for v in sc.vehicles] == ["lead", "f1", "f2"]
    f2 = sc.vehicles[2]
    assert f2.follower.leader == "f1" and f2.follower.lam_x == 2.0 and f2.follower.lam_y == 0.0
    np.testing.assert_allclose(f2.position, [1.0, -2.0, 1.0], atol=EXACT)  # 4 m behind a leader heading +y
    for bad, key in (({"shape": "wedgie", "count": 3}, "formation.shape"), ({"shape": "line", "count": 0}, "formation.count"),
                     ({"shape": "line", "count": 3, "spacings": 1.0}, "formation.spacings"),
                     ({"shape": "line", "count": 3, "follower": {"name": "x"}}, "formation.follower.name")):
        with pytest.raises(ff.ConfigError, match=key.replace(".", r"\.")):
            build({**raw, "formation": bad})


def test_the_amplification_of_a_linear_chain_is_its_gain_at_the_frequency():
    """A chain of identical first-order links 1 / (tau s + 1) driven by a sine of frequency w: in steady
    state each link scales the amplitude by 1 / sqrt(1 + (w tau)^2) (0.5 here), which the L2 and peak ratios
    recover to 1e-3 over whole periods after the transient (RK4-free: the exact discrete response of
    scipy's lsim at 1 ms)."""
    from scipy import signal

    tau, w = 0.5, math.sqrt(3.0) / 0.5  # gain 1/2
    t = np.arange(0.0, 40.0, 1e-3)
    e = [np.sin(w * t)]
    for _ in range(3):
        e.append(signal.lsim(([1.0], [tau, 1.0]), e[-1], t)[1])
    late = t >= 40.0 - 4 * (2 * math.pi / w)
    late &= t < 40.0 - 4 * (2 * math.pi / w) + 3 * (2 * math.pi / w)  # three whole periods
    for k in range(3):
        l2, pk = amplification(e[k][late], e[k + 1][late])
        assert abs(l2 - 0.5) < 1e-3 and abs(pk - 0.5) < 1e-3


def test_the_wedge_shows_its_errors_growing_down_each_arm():
    """wedge-10: each arm is a chain of followers of followers, and every link amplifies the spacing error
    (L2 ratios 2.29, 1.73, 1.48, 1.34 measured: the errors add up along the arm)."""
    res = ff.simulate(load("wedge-10").scenario)
    s = string_stability(res, (10.0, 30.0))
    assert not s["string_stable"] and s["largest_l2"] > 2.0
    for chain in s["chains"]:
        assert all(b > a for a, b in zip(chain["rms_m"], chain["rms_m"][1:]))


def test_the_separation_check_fires_on_a_near_collision_and_not_otherwise():
    """Two vehicles hovering 1 m apart, one reference moving at 0.4 m/s through the other's place for 2 s:
    the closest approach is at the crossing and a safety distance of 0.5 m is broken then; the same pair
    holding their places breaks nothing."""
    def pair(moving: bool):
        ref = ff.Reference(x=ff.Axis(c0=0.0, c1=0.0), y=ff.Axis(c0=-1.0, c1=0.4 if moving else 0.0),
                           z=ff.Axis(c0=1.0))
        a = ff.VehicleSpec(name="a", position=(0.0, 0.0, 1.0), reference=ff.hover(0.0, 0.0, 1.0))
        b = ff.VehicleSpec(name="b", position=(0.0, -1.0, 1.0), reference=ref)
        return ff.simulate(ff.Scenario(vehicles=(a, b), sim=ff.SimConfig(dt=1e-3, t_final=4.0)))
    near = separation(pair(True), safety=0.5)
    assert near.breach_pair == ("a", "b") and 1.0 < near.breach_at < 2.5
    assert near.closest < 0.1 and abs(near.closest_at - 2.5) < 0.2
    far = separation(pair(False), safety=0.5)
    assert far.breach_at is None and far.closest > 0.99


def test_a_chain_of_fifty_is_string_unstable_and_its_tail_comes_too_close():
    """chain-50 over its first 5 s: the spacing error's RMS over 2.5-5 s grows from 5.3e-5 m at the first
    follower to 58 m at the last (a factor of 1.1e6; more than 1e4 asserted), the first links amplify it
    3.2 times at most (more than 2 asserted), and two vehicles of the chain's middle come within 0.32 m of
    each other at 0.98 s, breaking its 0.5 m safety distance at 0.94 s (f27 and f28)."""
    sf = load("chain-50", {"sim.t_final": 5.0})
    res = ff.simulate(sf.scenario)
    s = string_stability(res, tuple(sf.analysis["steady_window"]))
    rms = s["chains"][0]["rms_m"]
    assert len(rms) == 49 and rms[-1] / rms[0] > 1e4 and s["largest_l2"] > 2.0
    sep = separation(res, sf.analysis["safety_distance"])
    assert sep.breach_pair == ("f27", "f28") and abs(sep.breach_at - 0.94) < 0.05 and sep.closest < 0.5


def test_a_run_can_stop_at_its_first_breach_of_the_safety_distance(tmp_path):
    """chain-50 for 2 s with analysis.stop_at_breach: the run ends at 0.94 s (its records NaN after the
    breach, as after a divergence), its message names the pair, and formflight run exits 1 as for a
    divergence; without a safety distance the key is refused before anything runs."""
    from click.testing import CliRunner

    from formflight.cli import main
    from formflight.study.experiment import run_study

    sf = load("chain-50", {"sim.t_final": 2.0, "analysis.stop_at_breach": True})
    res = next(iter(run_study(sf).results.values()))
    assert res.status == "separation breached" and "'f27' and 'f28'" in res.message
    p = res.signal("position", "f27")
    after = res.time > 0.94 + 1e-9
    assert np.isnan(p[after]).all() and np.isfinite(p[~after]).all()
    out = CliRunner().invoke(main, ["run", "chain-50", "--t-final", "2", "--no-figures", "--set",
                                    "analysis.stop_at_breach=true", "--out", str(tmp_path / "o")])
    assert out.exit_code == 1 and "separation breached at t = 0.94 s" in out.output
    with pytest.raises(ff.ConfigError, match="stop_at_breach"):
        load("wedge-10", {"analysis.stop_at_breach": True})


def test_followers_start_with_the_leaders_heading_and_bad_tables_name_their_key():
    """Found in review: followers were placed by the leader's heading but started at psi = 0; offsets of
    the wrong type raised a bare ValueError."""
    raw = {"name": "t", "vehicle": [{"name": "lead", "attitude": [0.0, 0.0, 1.0], "reference": {"kind": "hover"}}],
           "formation": {"shape": "line", "count": 3, "link": {"latency": 0.0, "loss": 0.0}}}
    sc = build(raw).scenario
    assert all(v.attitude[2] == 1.0 for v in sc.vehicles)
    for bad, key in (({"shape": "offsets", "count": 2, "offsets": "abc"}, "formation.offsets"),
                     ({"shape": "line", "count": 2, "follower": [1]}, "formation.follower")):
        with pytest.raises(ff.ConfigError, match=key.replace(".", r"\.")):
            build({**raw, "formation": bad})


def test_a_placed_follower_can_be_overridden_by_name_and_the_count_varied():
    """Found in review: --set vehicle.f3.... failed (the followers did not exist before the expansion)."""
    sc = load("wedge-10", {"vehicle.f3.follower.lam_x": 2.0}).scenario
    assert next(v for v in sc.vehicles if v.name == "f3").follower.lam_x == 2.0
    assert len(load("wedge-10", {"formation.count": 4}).scenario.vehicles) == 4
