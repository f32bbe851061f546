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
