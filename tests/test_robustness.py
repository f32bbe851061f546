"""The robustness study: its rows are the runs a user would get, seeded."""

from __future__ import annotations

import math

import pytest

import formflight as ff
from formflight.scenarios.files import load
from formflight.study.experiment import with_kind
from formflight.study.robustness import FACTORS, level_overrides, run_robustness, survival, table


def _sf():
    return load("crazyflie-circle", {"sim.t_final": 2.0})


def test_a_row_is_the_run_of_the_same_overrides():
    """The wind factor's 2 m/s row for PD: the steady RMS error equals that of ``simulate`` of the scenario
    loaded with the row's overrides (exact: the same configuration, the same seed)."""
    sf = _sf()
    rows = run_robustness(sf, factors=["wind_speed"], laws=["nststsm", "pd"], levels=5)
    row = next(r for r in rows if r.level == 2.0 and r.law == "pd")
    res = ff.simulate(with_kind(load("crazyflie-circle", {"sim.t_final": 2.0, **row.overrides}).scenario, "pd"))
    import numpy as np

    e = np.linalg.norm(res.signal("position_error"), axis=1)[res.time >= 1.0]
    assert row.steady_rms == float(np.sqrt(np.mean(e ** 2)))
    assert row.overrides == level_overrides(sf, FACTORS["wind_speed"], 2.0)


def test_the_same_seed_gives_the_same_rows():
    a = run_robustness(_sf(), factors=["noise"], laws=["nststsm"], levels=3)
    b = run_robustness(_sf(), factors=["noise"], laws=["nststsm"], levels=3)
    assert [(r.steady_rms, r.steady_max, r.chattering) for r in a] == [(r.steady_rms, r.steady_max, r.chattering)
                                                                      for r in b]


def test_survival_is_the_last_level_before_the_first_failure():
    """Hand-made rows: successes at 0 and 1, a failure at 2, a success at 3 -> survives 1; a first
    failure -> None."""
    from formflight.study.robustness import Row

    def row(level, ok, law="a"):
        return Row("f", level, law, "ok", ok, 0.0, 0.0, 0.0, 0.0, 0.0, {})

    rows = [row(0, True), row(1, True), row(2, False), row(3, True), row(0, False, "b"), row(1, True, "b")]
    assert survival(rows) == {"a": {"f": 1}, "b": {"f": None}}
    assert table(rows, "f")[2][1] == "fails"


def test_the_study_refuses_an_unknown_factor_and_a_formation():
    with pytest.raises(ff.ConfigError, match="robustness.factor"):
        run_robustness(_sf(), factors=["wind"])
    with pytest.raises(ff.ConfigError, match="one vehicle"):
        run_robustness(load("paper-formation"))
    assert all(len(f.levels) == 10 and not math.isnan(sum(f.levels)) for f in FACTORS.values())


def test_the_command_writes_its_folder_and_refuses_a_bad_factor_with_status_2(tmp_path):
    from click.testing import CliRunner

    from formflight.cli import main

    out = tmp_path / "rob"
    res = CliRunner().invoke(main, ["robustness", "crazyflie-circle", "--out", str(out), "--factor", "wind_speed",
                                    "--law", "nststsm", "--levels", "2", "--no-figures", "--set", "sim.t_final=1.0"])
    assert res.exit_code == 0, res.output
    assert (out / "survival.md").is_file() and (out / "tables" / "wind_speed.md").is_file()
    assert (out / "rows.parquet").is_file() or (out / "rows.csv").is_file()
    bad = CliRunner().invoke(main, ["robustness", "crazyflie-circle", "--out", str(tmp_path / "b"), "--factor", "wind"])
    assert bad.exit_code == 2 and "robustness.factor" in bad.output and not (tmp_path / "b").exists()
