"""The operation counter behind the bench's ceiling (benchmarks/op_count.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import op_count  # noqa: E402
from formflight.model.formation import to_body_frame  # noqa: E402


def test_the_counter_counts_what_a_function_does():
    """to_body_frame is ``(x c + y s, -x s + y c)``: four multiplies, two adds, one negation."""
    op_count.COUNT.clear()
    c = op_count.Counted
    out = to_body_frame.__wrapped__(c(1.0), c(2.0), c(0.6), c(0.8))
    assert dict(op_count.COUNT) == {"mul": 4, "add": 2, "neg": 1}
    assert all(isinstance(v, c) for v in out) and out == (1.0 * 0.6 + 2.0 * 0.8, -1.0 * 0.8 + 2.0 * 0.6)


def test_a_vehicle_step_of_the_kernel_has_its_thirty_powers(tmp_path):
    """Counted at t = 10 s of paper-circle-disturbed (the observer working): one pow a channel in the
    update's six law terms (34) and in each derivative's six observer channels (21), three sin/cos pairs a
    derivative (the thrust direction), and the attitude extraction's asin and atan once."""
    import formflight as ff
    from formflight.scenarios.files import load

    res = ff.simulate(load("paper-circle-disturbed", {"sim.t_final": 10.0}).scenario)
    path = tmp_path / "state.npz"
    np.savez(path, x=res.state[-1].reshape(-1), scenario="paper-circle-disturbed",
             overrides=json.dumps({"sim.t_final": 10.0}))
    proc = subprocess.run([sys.executable, str(BENCH / "op_count.py"), str(path)], capture_output=True, text=True,
                          env={**os.environ, "NUMBA_DISABLE_JIT": "1"}, check=True)
    parts = json.loads(proc.stdout.strip().splitlines()[-1])
    assert parts["update"]["pow"] == 6 and parts["derivative"]["pow"] == 6
    assert parts["derivative"]["sin"] == parts["derivative"]["cos"] == 3
    assert parts["update"]["asin"] == parts["update"]["atan"] == 1
