"""How the claims are judged: a baseline that does not fly, the chattering claim, both readings,
events that never happened, and a report whose every setting comes from the configuration.

Each test here failed on 3ee18f6: a comparison against a baseline that never converged held
(``abstract-faster-than-TSM-20pct`` with "+100%"), a vehicle without a disturbance event passed the
event claims by a default of 0, chattering was a fixed sentence of the report, an observer
converging at 0.0 s showed as "never", and the setup's gains were typed into the report.
"""

from __future__ import annotations

import copy

import pytest

from formflight.analysis import claims as C
from formflight.analysis import evaluation as ev
from formflight.scenarios import files as scenario_file
from formflight.study import report

ANALYSIS = scenario_file.load("paper-formation").analysis


@pytest.fixture(scope="module")
def e2_metrics(e2_result):
    return [ev.run_metrics("nststsm", e2_result, ANALYSIS)]


def _e1_from(e2_metrics, **changes):
    """An experiment-1 document of four laws, each the leader of experiment 2 (same metrics), then changed."""
    base = e2_metrics[0]
    runs = []
    for k in ("nststsm", "stsm", "fntsm", "tsm"):
        r = copy.deepcopy(dict(base, label=k, vehicles={"uav": base["vehicles"]["leader"]}))
        if k in changes:
            changes[k](r)
        runs.append(r)
    return {"equal-gains": runs}


def _by_id(e1, e2):
    return {c["id"]: c for c in C.evaluate(e1, e2)}


@pytest.mark.parametrize("oks, verdict", [
    ([True, True, True], "holds"), ([True, None, True], "partly"), ([False, None, True], "partly"),
    ([False, None, False], "fails"), ([None, None, None], "untestable"), ([True], "holds"),
])
def test_verdicts_combine_over_the_rules(oks, verdict):
    assert C.combine(oks) == verdict


def _never_converges(run):
    run["vehicles"]["uav"]["position"]["convergence_time"]["z"] = None
    run["vehicles"]["uav"]["position"]["steady_state"]["norm_max"] = 31.9


def _diverged(run):
    run["status"] = "diverged"


@pytest.mark.parametrize("spoil", [_never_converges, _diverged], ids=["never-converges", "diverged"])
def test_a_claim_never_holds_because_its_baseline_fails(e2_metrics, spoil):
    """TSM that never settles (31.9 m of z error on 3ee18f6) or diverges makes both TSM claims untestable."""
    got = _by_id(_e1_from(e2_metrics, tsm=spoil), e2_metrics)
    for cid in ("abstract-faster-than-TSM-20pct", "abstract-steady-error-50pct-below-TSM"):
        assert got[cid]["verdict"] == "untestable", got[cid]["why"]
        assert got[cid]["by_rule"]["equal-gains"]["holds"] is None
        assert "tsm" in got[cid]["by_rule"]["equal-gains"]["untestable"]
    assert got["E1-faster-than-STSM-20pct"]["verdict"] != "untestable"  # the others are still tested


def test_table4_is_untestable_where_nststsm_never_settles(e2_metrics):
    """"No faster" needs NSTSTSM's own time: never settling is no time (it passed by inf >= x before)."""
    def never(run):
        for block in ("attitude", "attitude_command"):
            run["vehicles"]["uav"][block]["convergence_time"]["phi"] = None

    c = _by_id(_e1_from(e2_metrics, nststsm=never), e2_metrics)["E1-attitude-not-faster"]
    assert c["verdict"] == "untestable" and c["by_rule"]["equal-gains"]["holds"] is None


def test_chattering_is_a_claim_measured_from_the_torques(e2_metrics):
    def calm(run):  # a law whose torques barely move
        for n in ("roll_torque", "pitch_torque"):
            run["vehicles"]["uav"]["chattering"][n] = {"sign_changes_per_s": 0.1, "peak_to_peak": 0.5, "unit": "N m"}

    def wild(run):
        for n in ("roll_torque", "pitch_torque"):
            run["vehicles"]["uav"]["chattering"][n] = {"sign_changes_per_s": 900.0, "peak_to_peak": 5e3, "unit": "N m"}

    assert _by_id(_e1_from(e2_metrics, nststsm=calm), e2_metrics)["E1-chattering-reduced"]["verdict"] == "holds"
    c = _by_id(_e1_from(e2_metrics, nststsm=wild), e2_metrics)["E1-chattering-reduced"]
    assert c["verdict"] == "fails" and c["measured"]["nststsm"]["roll_torque"]["peak_to_peak"] == 5e3


def test_event_claims_are_untestable_without_events(e2_metrics):
    """No disturbance event: the x fluctuation, recovery and observer claims are untestable, not holding by a
    default of 0."""
    quiet = copy.deepcopy(e2_metrics)
    for m in quiet[0]["vehicles"].values():
        m["disturbance_response"] = []
        m["observer"]["events"] = []
    got = _by_id(_e1_from(e2_metrics), quiet)
    for cid in ("E2-x-fluctuation-below-0.01", "E2-attitude-recovers-0.5s", "E2-observer-converges-0.5s",
                "E2-observer-steady-error-0.1"):
        assert got[cid]["verdict"] == "untestable", (cid, got[cid]["why"])


def test_debatable_figures_are_read_both_ways_the_papers_reading_first(e2_metrics):
    got = _by_id(_e1_from(e2_metrics), e2_metrics)
    assert list(got["E1-attitude-not-faster"]["readings"]) == ["raw command", "filtered command"]
    assert list(got["E2-followers-converge-5s"]["readings"]) == ["internal reference", "slot in the formation"]
    form = got["abstract-formation-steady-error-0.01"]["readings"]
    assert list(form) == ["steady window (5-50 s)", "later half of it (27.5-50 s)"]
    early, late = (max(r["measured"].values()) for r in form.values())
    assert late < early  # the maximum over 5-50 s is the transient's tail
    slot = got["E2-followers-converge-5s"]["readings"]["slot in the formation"]["measured"]
    internal = got["E2-followers-converge-5s"]["readings"]["internal reference"]["measured"]
    assert all(slot[f] > internal[f] for f in slot)  # the slot is farther at first: it starts 1 m away


def test_an_observer_converging_at_once_is_not_never(e2_metrics):
    doc = {"runs": copy.deepcopy(e2_metrics)}
    for m in doc["runs"][0]["vehicles"].values():
        for e in m["observer"]["events"]:
            e["convergence_time"] = 0.0
    rows = report.e2_rows(doc)
    assert all(r[4] == 0.0 for r in rows)


def test_the_setup_is_read_from_the_configuration():
    """A gain changed in the scenario appears in the report's setup (it was typed into report.py)."""
    sf = scenario_file.load("paper-formation", {"vehicle.leader.controller.observer.kd1": 7.25,
                                                "vehicle.follower1.follower.gains.k_m2": 0.35,
                                                "vehicle.leader.limits.thrust_max": 40.0})
    text = "\n".join(report.setup_lines("Experiment 2", sf))
    assert "kd1 = 7.25" in text and "k_m2 = 0.35" in text and "thrust <= 40" in text
    assert "chattering window 40-50 s" in text
    plain = "\n".join(report.setup_lines("Experiment 2", scenario_file.load("paper-formation")))
    assert "kd1 = 4," in plain and "no thrust or torque limits" in plain


@pytest.mark.parametrize("rule", ["equal-gains", "equal-rms"])
def test_each_compared_law_is_one_variant_and_nststsm_keeps_the_papers_gains(rule):
    """One variant per entry of ``compare`` (an edit once added NSTSTSM twice, the second, tuned copy
    replacing the paper's gains), and the TSM baseline carries the file's boundary layer."""
    from formflight.study.experiment import variants

    sf = scenario_file.load("paper-circle", {"sim.t_final": 2.0})
    vs = variants(sf, rule)
    assert [v.label for v in vs] == ["nststsm", "stsm", "fntsm", "tsm"]
    assert vs[0].scenario == sf.scenario and vs[0].note == "paper gains"
    tsm = vs[3].scenario.vehicles[0].controller
    assert tsm.bands.s == (0.1,) * 6 and "boundary layer 0.1" in vs[3].note
    assert vs[1].scenario.vehicles[0].controller.bands.s == (0.0,) * 6  # the others as written


def test_the_limited_vehicle_has_the_actuators_four_rotors_give():
    """Thrust-to-weight 2 on Table 1's 2 kg: 39.2 N in all, 9.8 N a rotor; |u2|, |u3| <= one rotor (a torque of
    1.96 N m on the 0.2 m arm); |u4| <= two rotors times the drag-to-thrust ratio 0.016 m (1e-12)."""
    lim = report.actuator_limits(scenario_file.load("paper-formation"))
    for v in ("leader", "follower1", "follower2"):
        assert lim[f"vehicle.{v}.limits.thrust_max"] == pytest.approx(39.2, abs=1e-12)
        assert lim[f"vehicle.{v}.limits.roll_pitch_input_max"] == pytest.approx(9.8, abs=1e-12)
        assert lim[f"vehicle.{v}.limits.yaw_torque_max"] == pytest.approx(2 * 0.016 * 9.8, abs=1e-12)
    sf = scenario_file.load("paper-circle", report.actuator_limits(scenario_file.load("paper-circle")))
    assert sf.scenario.vehicles[0].limits.thrust_max == pytest.approx(39.2, abs=1e-12)
