"""The closed loop: the paper's experiment-1 claims the prototype confirmed, step halving, batching, divergence."""

import json
import math

import numpy as np
import pytest

import formflight as ff
from formflight.analysis.metrics import convergence_time, steady_state_error
from formflight.scenarios.files import load

from .conftest import circle_scenario, formation_scenario


def conv_times(res, band=0.01):
    e = res.signal("position_error", 0)
    return [convergence_time(res.time, e[:, j], band) for j in range(3)]


def test_claim_e1_converges_within_1p2s(e1_nststsm):
    """Paper: NSTSTSM converges within 1.2 s; x, y and z errors stay within 0.01 m from 1.2 s on (dt = 1e-3;
    x is the last axis in, at 1.1 s)."""
    e = e1_nststsm.signal("position_error", 0)
    t = e1_nststsm.time
    assert e1_nststsm.ok
    assert np.max(np.abs(e[t >= 1.2, :])) <= 0.01


def test_claim_e1_steady_error_below_3e4(e1_nststsm):
    """Paper: steady-state position error below 0.0003 m (max over 10-20 s, all axes)."""
    e = e1_nststsm.signal("position_error", 0)
    mx, _ = steady_state_error(e1_nststsm.time, np.linalg.norm(e, axis=1), 10.0, 20.0)
    assert mx < 3e-4


def test_halving_the_step_keeps_convergence_times(e1_nststsm):
    """dt = 1e-3 -> 5e-4 moves each axis's 0.01 m convergence time by less than 5%."""
    half = ff.simulate(circle_scenario(dt=5e-4))
    for a, b in zip(conv_times(e1_nststsm), conv_times(half)):
        assert abs(a - b) < 0.05 * a


@pytest.mark.parametrize("kind, layer", [("nststsm", 0.0), ("stsm", 0.0), ("fntsm", 0.0), ("tsm", 0.1)])
def test_every_controller_flies_experiment_1(kind, layer):
    """Each law (TSM with the scenario files' boundary layer of 0.1 on s) flies the 20 s circle: no divergence,
    and every axis inside 0.01 m from 2 s on (each converges by 1.2 s at dt = 1e-3)."""
    bands = ff.Bands(s=(layer,) * 6) if layer else ff.Bands()
    res = ff.simulate(circle_scenario(kind, bands=bands))
    assert res.ok, res.message
    e = res.signal("position_error", 0)
    assert np.max(np.abs(e[res.time >= 2.0])) <= 0.01, kind


def test_tsm_as_written_loses_altitude():
    """TSM with a pure sign reaching law: chattering at the step rate, the thrust sized for tilts the attitude
    loop cannot follow lifts the vehicle: its z error never settles (2.9 m at 20 s here, dt = 1e-3; 31.9 m at
    the report's 5e-4, the switching being faster). Why the compared TSM has a boundary layer."""
    res = ff.simulate(circle_scenario("tsm"))
    assert res.ok
    assert abs(res.signal("position_error", 0)[-1, 2]) > 1.0


def test_batched_equals_looped():
    """Three different runs advanced together equal the same runs one by one, to 1e-12."""
    base = circle_scenario(t_final=3.0)
    v = base.vehicles[0]
    runs = [base,
            base.replace(vehicles=(v.replace(position=(0.2, -0.1, 0.3), disturbance=ff.constant(0.5)),)),
            base.replace(vehicles=(v.replace(params=ff.PAPER.replace(mass=2.3)),))]
    batch = ff.simulate_batch(runs)
    for r, b in zip(runs, batch.runs):
        single = ff.simulate(r)
        np.testing.assert_allclose(b.state, single.state, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.aux, single.aux, rtol=0, atol=1e-12)
    assert not np.allclose(batch[0].state, batch[1].state)  # the runs really differ


def test_formation_batched_equals_looped():
    """Batching works for formations too (3 vehicles, 5 s, 1e-12)."""
    s = formation_scenario(t_final=5.0)
    s2 = s.replace(vehicles=(s.vehicles[0].replace(position=(0.1, 0.0, 0.0)),) + s.vehicles[1:])
    batch = ff.simulate_batch([s, s2])
    np.testing.assert_allclose(batch[1].state, ff.simulate(s2).state, rtol=0, atol=1e-12)


def test_serial_and_threaded_drivers_agree():
    """The calling-thread path (one compiled call per run) and the threaded batch driver give the same
    runs, to 1e-12, chunked, with one run diverging half-way (it stays stopped in later chunks)."""
    base = circle_scenario(t_final=2.0)
    v = base.vehicles[0]
    runs = [base, base.replace(vehicles=(v.replace(disturbance=ff.constant(1e7)),))]  # past the 1e6 bound
    serial = ff.simulate_batch(runs, threads=1, chunk_steps=300)
    threaded = ff.simulate_batch(runs, chunk_steps=300)
    assert serial[0].ok and not serial[1].ok
    for a, b in zip(serial.runs, threaded.runs):
        assert a.message == b.message
        np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-12, equal_nan=True)
        np.testing.assert_allclose(a.aux, b.aux, rtol=0, atol=1e-12, equal_nan=True)


def test_chunking_changes_no_bit():
    """Where the kernel calls split a run (progress chunks, the first-touch split of long recordings)
    changes nothing: bit-identical states and recordings (exact equality, no tolerance)."""
    s = formation_scenario(t_final=2.0)
    whole = ff.simulate_batch([s], chunk_steps=s.sim.n_steps)[0]
    for chunk in (1, 7, 500):
        split = ff.simulate_batch([s], chunk_steps=chunk)[0]
        assert np.array_equal(split.state, whole.state) and np.array_equal(split.aux, whole.aux)


def chain_formation(t_final: float = 2.0, **sim) -> ff.Scenario:
    """Four vehicles on three formation levels: leader; follower1 and follower3 behind it; follower2
    behind follower1 (a follower that leads)."""
    s = formation_scenario(t_final=t_final)
    lead, f1, f2 = s.vehicles
    f2 = f2.replace(follower=ff.FollowerSpec("follower1", -1.0, 1.0))
    f3 = f1.replace(name="follower3", follower=ff.FollowerSpec("leader", 0.0, -1.5), position=(0.0, 1.5, 0.0))
    return s.replace(vehicles=(lead, f1, f2, f3)).with_sim(**sim)


def test_formation_levels():
    """Roots first, then followers by depth; a follower of a follower one level further down."""
    from formflight.sim.engine import formation_levels
    from formflight.sim.packing import pack

    assert formation_levels(pack([formation_scenario(t_final=0.1)]).ci) == [[0], [1, 2]]
    assert formation_levels(pack([chain_formation()]).ci) == [[0], [1, 3], [2]]


def split_variant(name: str) -> ff.Scenario:
    s = formation_scenario(t_final=2.0)
    lead, f1, f2 = s.vehicles
    wave = ff.from_function(lambda t: 0.3 * math.sin(2.0 * t))
    return {"paper": lambda: s, "chain": chain_formation,
            "chain-euler-held": lambda: chain_formation(integrator="euler", control_every=3, record_every=2),
            "leader-listed-last": lambda: s.replace(vehicles=(f2, f1, lead)),
            "levant-lag-user-function": lambda: s.replace(vehicles=(
                lead.replace(actuator_lag=0.02, disturbance=wave), f1.replace(actuator_lag=0.02), f2)).with_sim(
                command_filter=ff.CommandFilter(kind="levant"))}[name]()


@pytest.mark.parametrize("variant", ["paper", "chain", "chain-euler-held", "leader-listed-last",
                                     "levant-lag-user-function"])
def test_level_split_run_equals_the_whole_loop(monkeypatch, variant):
    """A single formation run split by level over threads (each level's groups on their own
    threads, followers a chunk behind, reading their leaders from the tape) is the whole
    loop's run to the last bit: recordings and online summary exactly equal (no tolerance),
    chunked or not, with the tape whole or a ring. Variants: the paper's formation; a follower that leads; Euler with a held
    controller and decimated records; the leader listed after its followers; the Levant
    filter, actuator lag and a sampled user disturbance on the leader. The split path is
    checked to have run."""
    from formflight.sim import engine
    s = split_variant(variant)
    chunk = -(-s.sim.n_steps // engine.SPLIT_CHUNKS)
    assert engine.TAPE_CHUNKS * chunk < s.sim.n_steps  # a ring of the tape wraps within the run
    calls = []
    real = engine._run_split
    monkeypatch.setattr(engine, "_run_split", lambda *a: calls.append(1) or real(*a))
    whole = ff.simulate_batch([s], threads=1)[0]
    assert not calls
    for chunk, budget in ((None, engine.TAPE_BUDGET_BYTES), (333, engine.TAPE_BUDGET_BYTES), (None, 0)):
        monkeypatch.setattr(engine, "TAPE_BUDGET_BYTES", budget)  # 0: the tape is a ring of TAPE_CHUNKS chunks
        split = ff.simulate_batch([s], threads=2, chunk_steps=chunk)[0]
        assert whole.ok and split.ok
        assert np.array_equal(split.state, whole.state) and np.array_equal(split.aux, whole.aux)
        assert json.dumps(split.summary) == json.dumps(whole.summary)  # (NaN, where not converged, != NaN)
    assert len(calls) == 3


def test_split_run_that_diverges_reports_like_the_whole_loop():
    """A follower that diverges stops the split run as it stops the whole loop: the same message
    (time, vehicle, state), the same recordings (NaN after the stop)."""
    s = chain_formation()
    f2 = s.vehicles[2].replace(disturbance=ff.constant(1e7))  # past the 1e6 bound within the run
    s = s.replace(vehicles=s.vehicles[:2] + (f2,) + s.vehicles[3:])
    whole = ff.simulate_batch([s], threads=1)[0]
    split = ff.simulate_batch([s], threads=2)[0]
    assert not whole.ok and "follower2" in whole.message
    assert split.message == whole.message
    assert np.array_equal(split.state, whole.state, equal_nan=True)
    assert np.array_equal(split.aux, whole.aux, equal_nan=True)


def test_first_touch_thread_leaves_the_recordings_as_they_were(monkeypatch):
    """With the recordings' later pages first touched by a second thread (forced on for a short run),
    every recorded value is the kernel's: identical to the run without it, no NaN left behind."""
    from formflight.sim import engine
    s = circle_scenario(t_final=2.0)
    monkeypatch.setattr(engine, "FIRST_TOUCH_MIN_BYTES", 1 << 62)
    plain = ff.simulate(s)
    monkeypatch.setattr(engine, "FIRST_TOUCH_MIN_BYTES", 0)
    monkeypatch.setattr(engine.os, "cpu_count", lambda: 2)
    touched = ff.simulate(s)
    assert not np.isnan(touched.state).any() and not np.isnan(touched.aux).any()
    assert np.array_equal(touched.state, plain.state) and np.array_equal(touched.aux, plain.aux)


def test_divergence_names_time_vehicle_and_state():
    """A bound the circle must exceed stops the run with a message naming when, who and what."""
    s = circle_scenario(t_final=2.0).with_sim(divergence_bound=0.5)
    res = ff.simulate(s)
    assert not res.ok
    assert "vehicle 'uav'" in res.message and "t = " in res.message and "state " in res.message
    assert 0 < res.diverged_at < 2.0
    k = int(round(res.diverged_at / s.sim.dt))
    assert np.all(np.isnan(res.state[k + 1:]))  # nothing recorded after the stop


def test_nonfinite_divergence_is_detected():
    """Absurd gains blow the loop up; the status says non-finite or bound, never 'ok'."""
    g = ff.NSTSTSMGains(k1=(1e9,) * 6, k2=(1e9,) * 6)
    s = circle_scenario(t_final=1.0).replace(
        vehicles=(circle_scenario().vehicles[0].replace(controller=ff.ControllerConfig(gains=g)),))
    res = ff.simulate(s)
    assert res.status.startswith("diverged")


def test_controller_rate_hold():
    """control_every = 4 holds the command for 4 steps: u is piecewise constant on that grid."""
    s = circle_scenario(t_final=0.2).with_sim(control_every=4)
    res = ff.simulate(s)
    u = res.signal("thrust", 0)[:, 0]
    blocks = u[: (len(u) - 1) // 4 * 4].reshape(-1, 4)
    assert np.all(blocks == blocks[:, :1])
    assert res.ok


def test_euler_converges_to_rk4_at_first_order():
    """Euler's distance from RK4 over the first 2 s shrinks at least 1.8x when dt halves.

    Euler is first order (ratio 2 for a smooth loop); measured 3.1x for 5e-4 -> 2.5e-4
    here. 1.8 leaves room for the non-smooth terms without accepting a zeroth-order scheme.
    """
    def gap(dt):
        a = ff.simulate(circle_scenario(dt=dt, t_final=2.0))
        b = ff.simulate(circle_scenario(dt=dt, t_final=2.0).with_sim(integrator="euler"))
        return np.max(np.abs(a.signal("position", 0) - b.signal("position", 0)))

    assert gap(5e-4) / gap(2.5e-4) > 1.8


def test_user_function_equals_segments():
    """A disturbance given as a Python callable equals the same signal given as segments (1e-9).

    The callable is sampled at ``j dt/2`` while the kernel evaluates segments at
    ``k dt + dt/2``: the times differ by round-off (1e-16), which the closed loop
    amplifies to about 2e-12 over 2 s; 1e-9 is the engine's trajectory-equality bound.
    """
    seg = ff.step_sine(0.5, 0.3, 1.0, 0.2, 0.7)
    fun = ff.from_function(lambda t: float(seg(t)))
    base = circle_scenario(t_final=2.0)
    v = base.vehicles[0]
    a = ff.simulate(base.replace(vehicles=(v.replace(disturbance=seg),)))
    b = ff.simulate(base.replace(vehicles=(v.replace(disturbance=fun),)))
    np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-9)


def test_observer_tracks_table6_in_the_loop(e2_result):
    """Experiment 2: every observer channel is within 0.1 of the true disturbance 0.5 s after the 10 s step."""
    t = e2_result.time
    for v in e2_result.vehicles:
        err = e2_result.signal("observer_error", v)
        assert np.max(np.abs(err[(t >= 10.5) & (t <= 50)])) < 0.1, v


def test_formation_reaches_triangle(e2_result):
    """Experiment 2: followers end at (-1, -1) and (1, -1) from the leader, within 0.01 m."""
    lead = e2_result.signal("position", "leader")[-1]
    np.testing.assert_allclose(e2_result.signal("position", "follower1")[-1][:2] - lead[:2], [-1, -1], atol=0.01)
    np.testing.assert_allclose(e2_result.signal("position", "follower2")[-1][:2] - lead[:2], [1, -1], atol=0.01)


def test_result_records_configuration(e1_nststsm):
    cfg = e1_nststsm.config
    assert cfg["sim"]["dt"] == 1e-3 and cfg["sim"]["integrator"] == "rk4"
    assert cfg["sim"]["command_filter"]["wn"] == 100.0
    assert cfg["vehicles"][0]["limits"]["tilt_max"] == pytest.approx(math.radians(60))


def test_online_summary_matches_recorded_metrics(e1_nststsm):
    """The kernel's online summary equals the metrics computed from the full recording (1e-12 / one step)."""
    t = e1_nststsm.time
    e = e1_nststsm.signal("position_error", 0)
    s = e1_nststsm.summary["uav"]
    for j, a in enumerate("xyz"):
        assert abs(s["convergence_time"][a] - convergence_time(t, e[:, j], 0.01)) < 1e-9
    mx, rms = steady_state_error(t, np.linalg.norm(e, axis=1), 10.0, 20.0)
    assert abs(s["steady_max"] - mx) < 1e-12
    assert abs(s["steady_rms"] - rms) < 1e-12


def test_decimated_batch_keeps_summary():
    """Recording only the end points leaves the online summary unchanged (it does not depend on recording)."""
    s = circle_scenario(t_final=4.0)
    full = ff.simulate(s)
    thin = ff.simulate(s.with_sim(record_every=s.sim.n_steps))
    assert thin.state.shape[0] == 2
    assert thin.summary == full.summary
    np.testing.assert_array_equal(thin.state[-1], full.state[-1])


def test_ideal_actuators_deliver_the_command(e1_nststsm):
    """With actuator_lag = 0 the delivered inputs are the held command (the paper's model)."""
    assert np.all(e1_nststsm.signal("applied_inputs", 0)[1:, 1:] == 0.0)  # the lag state stays unused
    assert e1_nststsm.config["vehicles"][0]["actuator_lag"] == 0.0


def test_actuator_lag_is_first_order():
    """Over each step the delivered input follows a + (c - a)(1 - exp(-dt/tau)) for the held command c.

    RK4 on this linear lag errs by about (dt/tau)^5/120 = 2.6e-9 of |c - a| (dt/tau = 0.05): bound 1e-8.
    """
    tau = 0.02
    s = circle_scenario(t_final=1.0)
    s = s.replace(vehicles=(s.vehicles[0].replace(actuator_lag=tau),))
    res = ff.simulate(s)
    assert res.ok, res.message
    a = res.signal("applied_inputs", 0)
    c = np.column_stack([res.signal("thrust", 0), res.signal("inputs", 0)])
    assert a[0, 0] == pytest.approx(2.0 * 9.8)  # starts at hover thrust
    want = a[:-1] + (c[:-1] - a[:-1]) * (1 - math.exp(-s.sim.dt / tau))
    assert np.all(np.abs(a[1:] - want) <= 1e-8 * np.abs(c[:-1] - a[:-1]) + 1e-12)


def test_small_actuator_lag_still_flies_the_circle():
    """A 5 ms motor lag: the paper's gains still converge (|e| < 1e-3 m over 10-20 s); the observer,
    fed the delivered wrench, still recovers a constant 0.5 disturbance within 0.05."""
    s = circle_scenario()
    v = s.vehicles[0].replace(actuator_lag=0.005, disturbance=ff.constant(0.5))
    res = ff.simulate(s.replace(vehicles=(v,)))
    assert res.ok, res.message
    t = res.time
    assert np.max(np.abs(res.signal("position_error", 0)[t >= 10])) < 1e-3
    assert np.max(np.abs(res.signal("observer_error", 0)[t >= 10])) < 0.05


def test_study_variants_run_concurrently_as_alone():
    """A study's variants on two threads give exactly the runs of one thread (no tolerance), and
    the progress reports rise to 1."""
    from formflight.scenarios.files import load
    from formflight.study.experiment import run_study

    sf = load("paper-circle", {"sim.t_final": 1.0})
    seen = []
    alone = run_study(sf, "equal-gains", threads=1)
    together = run_study(sf, "equal-gains", progress=seen.append, threads=2)
    assert list(alone.results) == list(together.results) and len(alone.results) > 1
    for label, r in alone.results.items():
        assert np.array_equal(r.state, together.results[label].state)
        assert np.array_equal(r.aux, together.results[label].aux)
    assert seen[-1] == 1.0 and all(a <= b for a, b in zip(seen, seen[1:]))


def test_an_error_while_a_split_run_or_a_study_runs_stops_it():
    """A progress callback that raises (as an interrupt would) ends a split run and a concurrent
    study with that error, and the split run's threads stop after their current chunk."""
    import threading
    import time

    from formflight.scenarios.files import load
    from formflight.study.experiment import run_study

    def stop(x: float) -> None:
        raise RuntimeError("stop")

    before = threading.active_count()
    with pytest.raises(RuntimeError, match="stop"):
        ff.simulate(formation_scenario(t_final=5.0), progress=stop, threads=2)
    deadline = time.monotonic() + 30.0  # each group finishes at most one chunk (1/50 of the run)
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert threading.active_count() <= before
    with pytest.raises(RuntimeError, match="stop"):
        run_study(load("paper-circle", {"sim.t_final": 1.0}), "equal-gains", progress=stop, threads=2)


def test_a_deep_formation_is_cut_into_one_group_a_thread_and_stays_bit_identical(monkeypatch):
    """Found in this work: a 1000-vehicle tree made a group per level and thread (62), each a kernel pass
    over every vehicle. Deep formations are now cut into one group a thread, in level order; each group's
    leaders are in it or before it, and the split run equals the whole one to the last bit (chain-50,
    0.3 s; the chain's tail shares its group with its leaders)."""
    from formflight.sim import engine
    levels = [[0], [1, 2], [3, 4], [5], [6, 7, 8]]
    groups = engine.split_groups(levels, 2)
    assert len(groups) == 2 and sorted(sum(groups, [])) == list(range(9))
    assert engine.split_groups([[0], [1, 2]], 2) == [[0], [1], [2]]  # shallow: a group per level and thread
    s = load("chain-50", {"sim.t_final": 0.3}).scenario
    packed_levels = engine.formation_levels(engine.pack([s]).ci)
    groups = engine.split_groups(packed_levels, 2)
    assert len(groups) == 2
    seen = set(groups[0])
    for v in groups[1]:
        leader = s.index(s.vehicles[v].follower.leader)
        assert leader in seen or leader in groups[1]
    whole = ff.simulate(s, threads=1)
    calls = []
    real = engine._run_split
    monkeypatch.setattr(engine, "_run_split", lambda *a: calls.append(1) or real(*a))
    split = ff.simulate(s, threads=2)
    assert calls and np.array_equal(split.state, whole.state) and np.array_equal(split.aux, whole.aux)
