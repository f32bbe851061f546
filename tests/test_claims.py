"""The paper's experiment-2 claims as named regression checks (dt = 1e-3, laws as written).

Each threshold is the paper's own; the measured values at the time of writing are in
the docstrings, so a change that moves them is seen here before it reaches the report.
"""

import pytest

from formflight import claims as C
from formflight import evaluation as ev
from formflight import scenario_file

ANALYSIS = scenario_file.load("paper-formation").analysis


@pytest.fixture(scope="module")
def verdicts(e2_result):
    e2 = [ev.run_metrics("nststsm", e2_result, ANALYSIS)]
    e1 = {"equal-gains": [dict(e2[0], label=k, vehicles={"uav": e2[0]["vehicles"]["leader"]})
                          for k in ("nststsm", "stsm", "fntsm", "tsm")]}
    return {c["id"]: c for c in C.evaluate(e1, e2)}


def test_claim_E2_leader_converges_within_2s(verdicts):
    """Measured 1.14 s (0.01 m band)."""
    assert verdicts["E2-leader-converges-2s"]["verdict"] == "holds"


def test_claim_E2_followers_converge_within_5s(verdicts):
    """Measured 0.91 s for both followers."""
    assert verdicts["E2-followers-converge-5s"]["verdict"] == "holds"


def test_claim_E2_x_error_fluctuates_below_1cm(verdicts):
    """Measured at most 1.1e-3 m after the disturbance events."""
    assert verdicts["E2-x-fluctuation-below-0.01"]["verdict"] == "holds"


def test_claim_E2_attitude_recovers_within_half_second(verdicts):
    """Measured at most 0.07 s after the 10 s step."""
    assert verdicts["E2-attitude-recovers-0.5s"]["verdict"] == "holds"


def test_claim_E2_observers_converge_about_half_second(verdicts):
    """Measured 0.12-0.22 s into the 0.1 band."""
    assert verdicts["E2-observer-converges-0.5s"]["verdict"] == "holds"


def test_claim_E2_observer_steady_error_below_0p1(verdicts):
    """Measured at most 4.4e-4."""
    assert verdicts["E2-observer-steady-error-0.1"]["verdict"] == "holds"


def test_claim_E2_formation_within_5s(verdicts):
    """Measured offset inside 0.01 m from 3.26 s."""
    assert verdicts["E2-formation-within-5s"]["verdict"] == "holds"


def test_claim_abstract_formation_steady_error_below_1cm(verdicts):
    """Measured 1.8e-3 m over 5-50 s."""
    assert verdicts["abstract-formation-steady-error-0.01"]["verdict"] == "holds"


def test_claim_E2_leader_tracking_within_1s_does_not_hold(verdicts):
    """The leader needs 1.08 s to come within 2% of its initial error: the paper's 1 s does not hold here."""
    c = verdicts["E2-leader-tracks-1s"]
    assert c["verdict"] == "fails" and 1.0 < c["measured"] < 1.2
