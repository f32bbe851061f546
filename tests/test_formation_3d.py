"""Formations in 3-D, shape changes and the consensus alternative (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import formflight as ff
from formflight.analysis.formations import measured_formation_error
from formflight.model.formation import offset_blend
from formflight.model.shapes import leader_graph, shape_offsets
from formflight.scenarios.files import build, load
from formflight.sim import layout as L

#: Round-off of a few products and sums of metres
EXACT = 1e-12


def _wedge(t_final=12.0, **formation):
    """A leader on the paper's S-curve and a wedge of five behind it (the paper's gains, no disturbance)."""
    return {"name": "t", "sim": {"dt": 1e-3, "t_final": t_final},
            "vehicle": [{"name": "leader", "position": [0.0, 0.0, 1.0], "controller": {"gains": "paper-leader"},
                         "reference": {"kind": "s_curve", "amplitude": 0.5, "period": 10.0, "speed": 0.5,
                                       "altitude": 1.0}}],
            "formation": {"shape": "wedge", "count": 5, "spacing": 1.5,
                          "follower": {"controller": {"gains": "paper-follower"}}, **formation}}


def _slot_error(res, scenario, after=True):
    """Each follower's distance from its slot (the leader's measured pose plus the slot turned by its
    heading), shape (records, followers)."""
    slots = scenario.slots(after=after)
    lead = res.state[:, 0]
    c, s = np.cos(lead[:, 5]), np.sin(lead[:, 5])
    out = []
    for i in range(1, len(scenario.vehicles)):
        o = slots[i]
        want = lead[:, :3] + np.column_stack([c * o[0] - s * o[1], s * o[0] + c * o[1], np.full_like(c, o[2])])
        out.append(np.linalg.norm(res.state[:, i, :3] - want, axis=1))
    return np.array(out).T


@settings(max_examples=60, deadline=None)
@given(u=st.floats(0.0, 1.0), duration=st.floats(0.1, 20.0))
def test_the_shape_change_blend_has_its_stated_rates_and_ends(u, duration):
    """The blend's rates against central differences (step 1e-6 of the duration: error O(h^2) of a
    quintic, far under the 1e-6 relative tolerance), its ends exact."""
    b = offset_blend.__wrapped__
    t0 = 3.0
    t = t0 + u * duration
    h = 1e-6 * duration
    if h < t - t0 < duration - h:
        _, d1, d2 = b(t, t0, duration)
        fd1 = (b(t + h, t0, duration)[0] - b(t - h, t0, duration)[0]) / (2 * h)
        fd2 = (b(t + h, t0, duration)[1] - b(t - h, t0, duration)[1]) / (2 * h)
        assert fd1 == pytest.approx(d1, rel=1e-6, abs=1e-6 / duration)
        assert fd2 == pytest.approx(d2, rel=1e-6, abs=1e-6 / duration ** 2)
    assert b(t0, t0, duration) == (0.0, 0.0, 0.0)
    assert b(t0 + duration, t0, duration) == (1.0, 0.0, 0.0)
    assert 0.0 <= b(t, t0, duration)[0] <= 1.0


def test_a_follower_of_an_upper_layer_keeps_its_own_height_down_a_chain():
    """Found in this work: leader_graph gave each follower its height above the root, which the chain's
    sum (Scenario.roots) counted again where an upper-layer follower followed one of its own layer."""
    o = shape_offsets("line", 3, 1.0, layers=2, layer_spacing=3.0)  # the upper layer's own are nearer
    links = leader_graph(o, "tree")
    assert any(o[g.leader, 2] == 3.0 and o[g.follower, 2] == 3.0 for g in links)
    raw = _wedge()
    raw["formation"] = {"shape": "line", "count": 3, "spacing": 1.0, "layers": 2, "layer_spacing": 3.0}
    sc = build(raw).scenario
    _, heights = sc.roots()
    np.testing.assert_allclose(heights, o[:, 2], atol=EXACT)
    np.testing.assert_allclose(sc.slots()[:, 2], o[:, 2], atol=EXACT)


def test_the_altitude_channel_holds_the_height_above_the_leader_it_measures():
    """A leader whose thrust is capped at 0.95 of its weight sinks (about 0.5 m/s^2): a follower on the
    altitude channel (lam_z under (54)-(55)) follows it down, 1 m above it to 1e-2 m from 1 s to 4 s;
    one on the reference (the root's z_d plus its offset) stays up, metres off. With the leader
    uncapped, a follower started 0.4 m off its height converges to 1e-3 m of it by 8 s."""
    raw = _wedge(t_final=4.0)
    raw["vehicle"][0]["reference"] = {"kind": "hover", "x": 0.0, "y": 0.0, "z": 1.0}
    weight = ff.preset("paper").mass * ff.preset("paper").gravity
    raw["vehicle"][0]["limits"] = {"thrust_max": 0.95 * weight}
    gaps = {}
    for mode in ("reference", "formation"):
        r = {**raw, "formation": {"shape": "offsets", "count": 2, "offsets": [[0, 0, 0], [0, 1.0, 1.0]],
                                  "altitude": mode, "follower": {"controller": {"gains": "paper-follower"}}}}
        res = ff.simulate(build(r).scenario)
        z = res.signal("position", "f1")[:, 2] - res.signal("position", "leader")[:, 2]
        gaps[mode] = float(np.max(np.abs(z[res.time >= 1.0] - 1.0)))
    assert gaps["formation"] < 1e-2
    assert gaps["reference"] > 2.0
    r = {**_wedge(t_final=10.0), "formation": {"shape": "offsets", "count": 2, "offsets": [[0, 0, 0], [0, 1.0, 1.0]],
                                               "altitude": "formation",
                                               "follower": {"controller": {"gains": "paper-follower"}}}}
    sc = build(r).scenario
    f = sc.vehicles[1]
    sc = sc.replace(vehicles=(sc.vehicles[0], f.replace(position=(f.position[0], f.position[1], 2.4))))
    res = ff.simulate(sc)
    z = res.signal("position", "f1")[:, 2] - res.signal("position", "leader")[:, 2]
    assert abs(z[0] - 1.4) < EXACT and np.max(np.abs(z[res.time >= 8.0] - 1.0)) < 1e-3
    ez = res.signal("formation_altitude", "f1")[:, 1]  # e_z of the channel
    assert abs(ez[-1]) < 1e-3


def test_a_shape_change_moves_each_follower_to_its_new_place():
    """The wedge opens into a line from 4 s over 4 s: by 10 s every follower is within 2e-3 m of its new
    slot (the steady error of the paper's law on the S-curve is ~2e-4 m); the desired offsets the kernel
    uses are FollowerSpec.desired's (1e-12 m, through the recorded formation errors); the reference
    velocity has no jump at the start or the end (the blend's rate is zero there)."""
    sc = build(_wedge(change={"at": 4.0, "duration": 4.0, "shape": "line"})).scenario
    f4 = sc.vehicles[4].follower
    assert (f4.leader, f4.change.lam_x, f4.change.lam_y) == ("f2", 0.0, 1.5)
    res = ff.simulate(sc)
    err = _slot_error(res, sc)
    assert err[res.time >= 10.0].max() < 2e-3
    assert err[res.time <= 3.9].max() > 0.5  # not there before the change
    for v in sc.vehicles[1:]:
        lam = res.signal("formation", v.name)[:, :2]  # lam (7) of the reference pose
        em = res.signal("formation_error", v.name)[:, :2]
        np.testing.assert_allclose(lam - em, v.follower.desired(res.time)[:, :2], atol=EXACT)
    vel = res.signal("reference_velocity", "f3")
    jump = np.abs(np.diff(vel, axis=0)).max(axis=1)
    k0, k1 = np.searchsorted(res.time, [4.0, 8.0])
    # a step of the blend's rate would jump by ~0.4 m/s (1.5 m in 4 s); the S-curve's own change a record ~3e-4
    assert jump[k0 - 5:k0 + 5].max() < 1e-3 and jump[k1 - 5:k1 + 5].max() < 1e-3
    e = measured_formation_error(res, "f3")  # the measured error follows the moving target
    assert np.abs(e[res.time >= 10.0]).max() < 2e-3


def test_consensus_and_leader_follower_reach_the_same_shape_without_disturbances():
    """Followers started 0.3 m off their places: both laws bring the wedge to its shape, every follower
    within 2e-3 m of its slot after 8 s, and of each other's positions (2e-3 m)."""
    ends = {}
    for law in ("leader-follower", "consensus"):
        sc = build(_wedge(law=law)).scenario
        vs = [sc.vehicles[0]] + [v.replace(position=(v.position[0] + 0.3, v.position[1] - 0.2, v.position[2]))
                                 for v in sc.vehicles[1:]]
        sc = sc.replace(vehicles=tuple(vs))
        res = ff.simulate(sc)
        err = _slot_error(res, sc)
        assert err[0].max() > 0.3
        assert err[res.time >= 8.0].max() < 2e-3, law
        ends[law] = res.state[-1, :, :3]
    assert np.abs(ends["consensus"] - ends["leader-follower"]).max() < 2e-3


def test_consensus_in_3d_with_a_shape_change_on_the_altitude_channel():
    """Two layers on the altitude channel open up (layers 1.5 -> 2.5 m) under consensus: every vehicle
    within 5e-3 m of its new slot by the end; each consensus follower listens to its leader and its
    followers."""
    sc = build(_wedge(t_final=16.0, layers=2, layer_spacing=1.5, law="consensus", altitude="formation",
                      change={"at": 3.0, "duration": 5.0, "shape": "line", "layer_spacing": 2.5})).scenario
    nb = sc.neighbours()
    names = [v.name for v in sc.vehicles]
    f1 = names.index("f1")
    followers = [v.name for v in sc.vehicles if v.follower and v.follower.leader == "f1"]
    assert len(followers) == 2 and sorted(names[j] for j in nb[f1]) == sorted(["leader", *followers])
    res = ff.simulate(sc)
    err = _slot_error(res, sc)
    assert err[res.time >= 14.0].max() < 5e-3
    assert sc.slots(after=True)[-1, 2] == 2.5


def test_a_split_run_with_the_altitude_channel_is_bit_identical_to_one_thread():
    """The leader-facing tape now carries z and z' too: the levels on their threads give the same run."""
    sc = load("stacked-wedge").scenario.with_sim(t_final=2.0)
    a = ff.simulate(sc, threads=2)
    b = ff.simulate(sc, threads=1)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.aux, b.aux)
    assert np.any(a.state[:, 1:, L.ALT + L.ALT_IE] != 0.0)  # the channel ran


def test_bad_consensus_and_change_settings_name_their_key():
    base = _wedge()
    for formation, key in (({"law": "consensus", "link": {"latency": 0.002}}, "link"),
                           ({"law": "concensus"}, "formation.law"),
                           ({"altitude": "up"}, "formation.altitude"),
                           ({"change": {"at": 1.0}}, "formation.change.duration"),
                           ({"change": {"at": 1.0, "duration": 0.0}}, "formation.change.duration"),
                           ({"change": {"at": 1.0, "duration": 1.0, "shape": "offsets", "offsets": [[0, 0]]}},
                            "formation.change.offsets")):
        with pytest.raises(ff.ConfigError, match=key.replace(".", r"\.")):
            build({**base, "formation": {**base["formation"], **formation}})
    sc = build(base).scenario
    f = sc.vehicles[1]
    for spec, key in ((dict(law="consensus", psi_rel=0.1), "follower.psi_rel"),
                      (dict(neighbours=("f2",)), "follower.neighbours"),
                      (dict(law="consensus", neighbours=("nobody",)), "neighbours")):
        with pytest.raises(ff.ConfigError, match=key.replace(".", r"\.")):
            sc.replace(vehicles=(sc.vehicles[0], f.replace(follower=ff.FollowerSpec("leader", 1.0, 1.0, **spec)),
                                 *sc.vehicles[2:]))
    two = [v.replace(follower=ff.FollowerSpec(v.follower.leader, v.follower.lam_x, v.follower.lam_y,
                                              change=ff.ShapeChange(1.0 + k, 2.0, 0.0, 1.0)))
           for k, v in enumerate(sc.vehicles[1:3])]
    with pytest.raises(ff.ConfigError, match="change"):
        sc.replace(vehicles=(sc.vehicles[0], *two, *sc.vehicles[3:]))
    lead = sc.vehicles[0]
    ring = [ff.VehicleSpec(f"g{k}", follower=ff.FollowerSpec("leader", 1.0, float(k))) for k in range(7)]
    hub = ff.VehicleSpec("hub", follower=ff.FollowerSpec("leader", 0.0, -1.0, law="consensus",
                                                         neighbours=tuple(f"g{k}" for k in range(7))))
    with pytest.raises(ff.ConfigError, match="at most 6 neighbours"):
        ff.Scenario((lead, *ring, hub))
