"""Monte-Carlo sweeps: seeded draws, rows equal to single runs, resuming, Dask."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import formflight as ff
from formflight.cli import main
from formflight.scenarios.files import load
from formflight.study import sweep as S

VARY = ("vehicle.0.params.mass=uniform(1.6,2.4)", "vehicle.0.position=choice([0.1,0,0],[0.5,0.5,0])")


def _spec(runs=40, seed=3):
    return S.SweepSpec("paper-circle", runs, seed, tuple(S.parse_vary(v) for v in VARY),
                       overrides=(("sim.t_final", 2.0), ("sim.dt", 1e-3)))


def _rows(out):
    import pyarrow.parquet as pq

    return pq.read_table(out / "rows.parquet").to_pylist()


def test_the_distributions_draw_what_they_say_and_bad_ones_are_refused():
    """10,000 draws of each: means and spreads within 3 % (the standard error of 10,000 draws is about
    1 % of the spread), every uniform and loguniform draw inside its range, choice's values equally likely."""
    specs = [S.parse_vary(t) for t in ("a=uniform(2,4)", "b=normal(1,0.5)", "c=loguniform(0.01,1)", "d=choice(x,2,true)")]
    d = [S.draws(specs, 11, k) for k in range(10_000)]
    a, b, c = (np.array([r[k] for r in d]) for k in "abc")
    assert a.min() >= 2 and a.max() < 4 and abs(a.mean() - 3) < 0.03 and abs(a.std() - 2 / math.sqrt(12)) < 0.02
    assert abs(b.mean() - 1) < 0.015 and abs(b.std() - 0.5) < 0.015
    assert c.min() >= 0.01 and c.max() < 1 and abs(np.log(c).mean() - np.log(0.1)) < 0.04
    counts = {v: sum(1 for r in d if r["d"] == v) for v in ("x", 2, True)}
    assert all(abs(n - 10_000 / 3) < 200 for n in counts.values())
    assert S.draws(specs, 11, 5) == d[5]  # a run's draws depend on the seed and its index only
    for bad in ("a=uniform(4,2)", "a=gauss(0,1)", "a", "a=loguniform(0,1)", "a=normal(0,-1)", "a=choice()"):
        with pytest.raises(ff.ConfigError, match="--vary"):
            S.parse_vary(bad)


def test_a_row_equals_a_single_run_of_its_draws(tmp_path):
    """Run 7's row: its online summary figures equal a plain simulate() of the scenario with run 7's draws
    (the scalar kernel against the lanes: to 1e-9 relative, the lanes' agreement with the scalar kernel)."""
    spec = _spec()
    S.run_sweep(spec, tmp_path / "s")
    row = next(r for r in _rows(tmp_path / "s") if r["run"] == 7)
    over = {k: v for k, v in spec.overrides}
    over.update(S.draws(spec.varies, spec.seed, 7))
    res = ff.simulate(load("paper-circle", over).scenario)
    s = res.summary["uav"] if "uav" in res.summary else next(iter(res.summary.values()))
    name = res.vehicles[0]
    assert row["vary.vehicle.0.params.mass"] == over["vehicle.0.params.mass"]
    np.testing.assert_allclose(row[f"{name}.steady_max"], s["steady_max"], rtol=1e-9)
    np.testing.assert_allclose(row[f"{name}.peak_thrust"], s["peak_thrust"], rtol=1e-9)
    assert row[f"{name}.convergence_time"] == pytest.approx(max(s["convergence_time"].values()), abs=1e-12)


def test_an_interrupted_sweep_resumed_equals_the_sweep_run_at_once(tmp_path):
    """The same seed gives the same rows; a sweep of 40 stopped after its first batch of 16 and then continued
    gives exactly the rows of the 40 run at once, recomputing none of the first 16 (their part file unchanged)."""
    spec = _spec()
    whole = tmp_path / "whole"
    S.run_sweep(spec, whole, batch=16)
    part = tmp_path / "part"
    S.run_sweep(_spec(runs=16), part, batch=16)  # "interrupted": only the first batch finished
    first = sorted((part / "parts").iterdir())[0]
    stamp = first.stat().st_mtime_ns
    S.run_sweep(spec, part, batch=16)
    assert first.stat().st_mtime_ns == stamp
    assert _rows(part) == _rows(whole)
    again = tmp_path / "again"
    S.run_sweep(spec, again, batch=7)  # other batches, same rows
    assert _rows(again) == _rows(whole)


def test_a_folder_of_another_sweep_is_refused(tmp_path):
    S.run_sweep(_spec(runs=4), tmp_path / "s")
    with pytest.raises(ff.ConfigError, match="same sweep"):
        S.run_sweep(_spec(runs=4, seed=4), tmp_path / "s")


def test_the_command_line_writes_its_outputs_and_says_what_is_wrong(tmp_path):
    out = tmp_path / "cli"
    args = ["sweep", "paper-circle", "--runs", "8", "--seed", "1", "--set", "sim.t_final=3", "--out", str(out)]
    res = CliRunner().invoke(main, [*args, "--vary", VARY[0]])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 8 and summary["succeeded"] == 8
    assert (out / "summary.md").exists() and any((out / "figures").glob("cdf.*"))  # (the formats of the process)
    for bad, key in ((["--vary", "vehicle.0.params.mass=uniform(-1,-0.5)"], "params.mass"),
                     (["--vary", "nope=uniform(1,2)"], "nope"), (["--law", "pd"], "--law")):
        res = CliRunner().invoke(main, ["sweep", "paper-circle", "--runs", "2", "--out", str(tmp_path / "bad"), *bad])
        assert res.exit_code == 2 and key in res.output, res.output
        assert not (tmp_path / "bad").exists()


def test_dask_with_two_workers_gives_the_local_rows(tmp_path):
    pytest.importorskip("dask.distributed")
    spec = _spec(runs=24)
    S.run_sweep(spec, tmp_path / "local", batch=8)
    S.run_sweep(spec, tmp_path / "dask", batch=8, workers=2)
    assert _rows(tmp_path / "dask") == _rows(tmp_path / "local")


def test_choices_keep_their_types_and_each_run_has_its_own_seed():
    """Found in review: the draws were rebuilt from their display text, so choice(true,false) came back as
    the strings 'True' and 'False'; and every run had the scenario's one seed (the same noise in all)."""
    spec = S.SweepSpec("crazyflie-step", 4, 2, (S.parse_vary('vehicle.cf.controller.anti_windup=choice(true,false)'),
                                                S.parse_vary('vehicle.cf.position=choice([0,0,1],[0.1,0,1])')))
    back = S.spec_from_json(json.loads(json.dumps(spec.to_json())))
    assert back.varies == spec.varies and back.varies[0].args == (True, False)
    seeds = {S.scenario_of(back, S._base(back), k)[1].seed for k in range(4)}
    assert len(seeds) == 4


def test_a_varied_formation_size_is_summarised_over_every_runs_vehicles(tmp_path):
    """Found in review: the summary took the vehicles of the first row only (KeyError for a larger run)."""
    spec = S.SweepSpec("wedge-10", 4, 0, (S.parse_vary("formation.count=choice(2,3)"),),
                       overrides=(("sim.t_final", 1.0), ("sim.dt", 2e-3)))
    summary = S.run_sweep(spec, tmp_path / "s")
    assert summary["runs"] == 4
    rows = _rows(tmp_path / "s")
    assert {r["vary.formation.count"] for r in rows} <= {2, 3} and all("f1.steady_max" in r for r in rows)
