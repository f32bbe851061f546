"""The paper's experiment-2 claims as named regression checks (dt = 1e-3, laws as written).

Each threshold is the paper's own; the measured values at the time of writing are in
the docstrings, so a change that moves them is seen here before it reaches the report.
"""

import pytest

from formflight.analysis import claims as C
from formflight.analysis import evaluation as ev
from formflight.scenarios import files as scenario_file

ANALYSIS = scenario_file.load("paper-formation").analysis


@pytest.fixture(scope="module")
def verdicts(e2_result):
    e2 = [ev.run_metrics("nststsm", e2_result, ANALYSIS)]
    e1 = {"equal-gains": [dict(e2[0], label=k, vehicles={"uav": e2[0]["vehicles"]["leader"]})
                          for k in ("nststsm", "stsm", "fntsm", "tsm")]}
    return {c["id"]: c for c in C.evaluate(e1, e2)}


# claim id -> what was measured when this check was written (dt = 1e-3)
HOLDING = {
    "E2-leader-converges-2s": "1.14 s (0.01 m band)",
    "E2-followers-converge-5s": "0.91 s for both followers",
    "E2-x-fluctuation-below-0.01": "at most 1.1e-3 m after the disturbance events",
    "E2-observer-converges-0.5s": "0.12-0.22 s into the 0.1 band",
    "E2-observer-steady-error-0.1": "at most 4.4e-4",
    "E2-formation-within-5s": "offset inside 0.01 m from 3.26 s",
    "abstract-formation-steady-error-0.01": "1.8e-3 m over 5-50 s",
}


@pytest.mark.parametrize("claim_id", list(HOLDING))
def test_claim_holds(verdicts, claim_id):
    """Each experiment-2 claim listed in HOLDING holds (measured values next to it)."""
    assert verdicts[claim_id]["verdict"] == "holds", verdicts[claim_id]["why"]


def test_claim_E2_leader_tracking_within_1s_does_not_hold(verdicts):
    """The leader needs 1.08 s to come within 2% of its initial error: the paper's 1 s does not hold here."""
    c = verdicts["E2-leader-tracks-1s"]
    assert c["verdict"] == "fails" and 1.0 < c["measured"] < 1.2


def test_attitude_recovery_holds_against_the_filtered_command_only(verdicts):
    """Against the filtered command the law tracks, roll and pitch are back inside 0.01 rad within 0.08-0.18 s
    of the 10 s step; against the raw command of (4) (the paper's phi_d, theta_d, its likely reading) they never
    are: the raw command carries a 21 Hz limit cycle of about 0.025 rad."""
    c = verdicts["E2-attitude-recovers-0.5s"]
    raw, filtered = c["readings"]["raw command"], c["readings"]["filtered command"]
    assert c["verdict"] == raw["verdict"] == "fails" and filtered["verdict"] == "holds"
    assert all(x == float("inf") for x in raw["measured"].values())
    assert max(filtered["measured"].values()) < 0.25


# ------------------------------------------------------------------ experiment 1, every rule

@pytest.fixture(scope="module")
def e1_verdicts():
    """Experiment 1 as `formflight reproduce` runs it (the file's dt = 5e-4 s), under the three rules."""
    from formflight.study.experiment import run_study
    from formflight.study.outputs import study_metrics

    sf = scenario_file.load("paper-circle")
    runs = {rule: study_metrics(run_study(sf, rule), sf)["runs"] for rule in ("equal-gains", "equal-peak",
                                                                               "equal-rms")}
    return {c["id"]: c for c in C.evaluate_e1(runs)}


# rule -> (measured, holds) when this was written (None: the baseline does not fly under that rule).
# A time saved is pinned to +-0.01 (a few samples of a 1.1 s convergence time), a ratio to +-2%.
E1_PINNED = {
    "E1-faster-than-STSM-20pct": {"equal-gains": (0.1352, False), "equal-peak": (0.2379, True),
                                  "equal-rms": (0.1931, False)},
    "E1-faster-than-FNTSM": {"equal-gains": (-0.0845, False), "equal-peak": (0.2574, True),
                             "equal-rms": (0.1436, True)},
    "abstract-faster-than-TSM-20pct": {"equal-gains": (-0.046, False), "equal-peak": (None, None),
                                       "equal-rms": (0.338, True)},
    "E1-steady-error-50pct-below-STSM": {"equal-gains": (0.4136, True), "equal-peak": (0.7235, False),
                                         "equal-rms": (0.561, False)},
    "E1-steady-error-50pct-below-FNTSM": {"equal-gains": (1.1909, False), "equal-peak": (1.5104, False),
                                          "equal-rms": (1.6414, False)},
    "abstract-steady-error-50pct-below-TSM": {"equal-gains": (0.0076, True), "equal-peak": (None, None),
                                              "equal-rms": (0.0844, True)},
}
E1_VERDICTS = {"E1-faster-than-STSM-20pct": "partly", "E1-faster-than-FNTSM": "partly",
               "abstract-faster-than-TSM-20pct": "partly", "E1-steady-error-50pct-below-STSM": "partly",
               "E1-steady-error-50pct-below-FNTSM": "fails", "abstract-steady-error-50pct-below-TSM": "partly",
               "E1-attitude-steady-error-far-smaller": "fails", "E1-chattering-reduced": "partly"}


@pytest.mark.parametrize("claim_id", list(E1_PINNED))
def test_e1_comparative_claims_under_each_rule(e1_verdicts, claim_id):
    """Each rule's measured margin and verdict, and how the three combine."""
    c = e1_verdicts[claim_id]
    for rule, (value, holds) in E1_PINNED[claim_id].items():
        got = c["by_rule"][rule]
        assert got["holds"] is holds, (rule, got)
        if value is None:
            assert got["measured"] is None and "tsm" in got["untestable"]
        elif "faster" in claim_id:
            assert got["measured"] == pytest.approx(value, abs=0.01), rule
        else:
            assert got["measured"] == pytest.approx(value, rel=0.02), rule
    assert c["verdict"] == E1_VERDICTS[claim_id]


def test_e1_attitude_and_chattering_verdicts(e1_verdicts):
    """Table 5 fails on both readings (NSTSTSM's roll-pitch steady error is 1.24-1.32 times FNTSM's); NSTSTSM's
    roll torque swings 157 N m peak to peak against STSM's 1182 and FNTSM's 170 under equal gains (holds there),
    but FNTSM's 96-110 under the tuned rules (partly)."""
    for cid in ("E1-attitude-steady-error-far-smaller", "E1-chattering-reduced"):
        assert e1_verdicts[cid]["verdict"] == E1_VERDICTS[cid], e1_verdicts[cid]["why"]
    ch = e1_verdicts["E1-chattering-reduced"]["by_rule"]
    assert [ch[r]["holds"] for r in ("equal-gains", "equal-peak", "equal-rms")] == [True, False, False]
    m = ch["equal-gains"]["measured"]
    assert m["nststsm"]["roll_torque"]["peak_to_peak"] == pytest.approx(157, rel=0.02)
    assert m["stsm"]["roll_torque"]["peak_to_peak"] == pytest.approx(1182, rel=0.02)
    readings = e1_verdicts["E1-attitude-steady-error-far-smaller"]["readings"]
    assert all(r["verdict"] == "fails" for r in readings.values())
