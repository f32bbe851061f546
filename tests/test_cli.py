"""The command line on the shipped scenarios, and its answers to bad input."""

import json
import os
import subprocess
import sys
from importlib import resources

import jsonschema
import numpy as np
import pytest
from click.testing import CliRunner

from formflight.analysis.claims import CLAIM_IDS
from formflight.cli import main

SCHEMA = json.loads((resources.files("formflight") / "schemas" / "metrics.schema.json").read_text())


def invoke(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def one_line_error(res):
    text = res.output.strip()
    assert res.exit_code == 2, text
    assert "Traceback" not in text
    assert len(text.splitlines()) == 1, text
    assert text.startswith("formflight: error:")
    return text


@pytest.mark.parametrize("name", ["paper-circle", "paper-circle-disturbed", "paper-formation"])
def test_run_shipped_scenario(tmp_path, name):
    """Each shipped scenario runs (2 s), writes a schema-valid metrics.json, time series and figures."""
    out = tmp_path / "out"
    res = invoke("run", name, "--out", str(out), "--t-final", "2", "--dt", "1e-3")
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(doc, SCHEMA)
    assert doc["settings"]["dt"] == 1e-3
    assert (out / "figures" / "position_errors.png").stat().st_size > 10_000
    assert not list((out / "figures").glob("*.svg"))  # PNG only by default; SVG on request (below)
    assert list((out / "timeseries").glob("*.parquet"))
    if name.startswith("paper-circle"):
        assert (out / "tables" / "table2_position_convergence.md").exists()
        assert {r["label"] for r in doc["runs"]} == {"nststsm", "stsm", "fntsm", "tsm"}
    # the figures written are those of the run: the same scenario simulated here gives the same metrics
    from formflight.scenarios.files import load
    from formflight.study.experiment import run_study
    from formflight.study.outputs import study_metrics

    sf = load(name, {"sim.t_final": 2.0, "sim.dt": 1e-3})
    want = json.loads(json.dumps(study_metrics(run_study(sf), sf)["runs"]))
    assert doc["runs"] == want


def test_run_without_figures_with_mat(tmp_path):
    out = tmp_path / "o"
    res = invoke("run", "paper-circle", "--out", str(out), "--t-final", "0.5", "--no-figures", "--mat",
                 "--set", "compare=[\"nststsm\"]")
    assert res.exit_code == 0, res.output
    assert not (out / "figures").exists()
    from scipy.io import loadmat

    m = loadmat(out / "timeseries" / "nststsm.mat")
    assert m["time"].size == 1001


def test_a_core_install_runs_and_says_what_it_lacks(tmp_path, monkeypatch):
    """Without the optional packages (pyarrow, matplotlib, scipy): the time series go to .npz, and a
    request that needs a missing one stops first, exit 2, one line naming the package and the extra."""
    import importlib.util
    import sys

    real = importlib.util.find_spec
    missing = {"pyarrow", "matplotlib", "scipy"}
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in missing else real(name, *a))
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow raises ImportError
    out = tmp_path / "o"
    res = invoke("run", "paper-circle", "--out", str(out), "--t-final", "0.2", "--no-figures",
                 "--set", "compare=[\"nststsm\"]")
    assert res.exit_code == 0, res.output
    with np.load(out / "timeseries" / "nststsm.npz") as npz:
        assert npz["time"].size == 401 and "uav.position.x" in npz  # paper-circle: dt = 5e-4
    for args, needs in ((["run", "paper-circle"], "figures need matplotlib"),
                        (["run", "paper-circle", "--no-figures", "--mat"], "MATLAB files (--mat) need scipy"),
                        (["reproduce"], "figures of the reproduction need matplotlib")):
        text = one_line_error(invoke(*args, "--out", str(tmp_path / "x")))
        assert needs in text and "pip install 'formflight[" in text, text
        assert not (tmp_path / "x").exists()


def test_export_every_thins_time_series_only(tmp_path):
    """--export-every 10 keeps every 10th sample in the files; metrics.json is unchanged (full resolution)."""
    import pandas as pd

    a, b = tmp_path / "a", tmp_path / "b"
    common = ["--t-final", "0.5", "--no-figures", "--set", "compare=[\"nststsm\"]"]
    assert invoke("run", "paper-circle", "--out", str(a), *common).exit_code == 0
    assert invoke("run", "paper-circle", "--out", str(b), *common, "--export-every", "10").exit_code == 0
    ta = pd.read_parquet(a / "timeseries" / "nststsm.parquet")
    tb = pd.read_parquet(b / "timeseries" / "nststsm.parquet")
    assert len(ta) == 1001 and len(tb) == 101
    assert (tb["uav.position.x"].to_numpy() == ta["uav.position.x"].to_numpy()[::10]).all()
    assert json.loads((a / "metrics.json").read_text())["runs"] == json.loads((b / "metrics.json").read_text())["runs"]


def test_divergence_exits_1_and_still_writes(tmp_path):
    out = tmp_path / "d"
    res = invoke("run", "paper-circle", "--out", str(out), "--t-final", "2", "--no-figures",
                 "--set", "sim.divergence_bound=0.5", "--set", "compare=[\"nststsm\"]")
    assert res.exit_code == 1
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["runs"][0]["status"].startswith("diverged")
    assert "vehicle 'uav'" in doc["runs"][0]["message"]


def test_unknown_scenario(tmp_path):
    text = one_line_error(invoke("run", "paper-circel", "--out", str(tmp_path / "x")))
    assert "did you mean 'paper-circle'" in text
    assert not (tmp_path / "x").exists()


def test_malformed_toml(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("name = \"x\"\n[sim\n")
    assert "malformed TOML" in one_line_error(invoke("run", str(f), "--out", str(tmp_path / "x")))


def test_wrong_type(tmp_path):
    text = one_line_error(invoke("show", "paper-circle", "--set", "sim.dt=\"fast\""))
    assert "sim.dt" in text and "'fast'" in text


def test_out_of_range(tmp_path):
    text = one_line_error(invoke("run", "paper-circle", "--out", str(tmp_path / "x"), "--dt", "-1"))
    assert "sim.dt" in text and "> 0" in text


def test_unknown_key_suggests(tmp_path):
    text = one_line_error(invoke("show", "paper-circle", "--set", "sim.t_finl=3"))
    assert "sim.t_finl" in text and "did you mean 't_final'" in text


def test_bad_gain_in_file(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text(resources.files("formflight").joinpath("scenarios/paper-circle.toml").read_text()
                 .replace('gains = "paper-circle"', "gains = { preset = \"paper-circle\", p1 = 8 }"))
    text = one_line_error(invoke("show", str(f)))
    assert "p1" in text and "odd" in text


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    text = one_line_error(invoke("run", "paper-circle", "--out", str(blocker / "sub"), "--t-final", "0.1"))
    assert "--out" in text


def test_list_and_show():
    res = invoke("list")
    assert res.exit_code == 0 and "paper-formation" in res.output
    res = invoke("show", "paper-formation", "--set", "vehicle.follower1.follower.lam_x=2.0")
    cfg = json.loads(res.output)
    assert cfg["scenario"]["vehicles"][1]["follower"]["lam_x"] == 2.0


def test_help_everywhere():
    for cmd in ([], ["list"], ["show"], ["run"], ["reproduce"]):
        res = invoke(*cmd, "--help")
        assert res.exit_code == 0 and "Usage" in res.output


def test_reproduce_writes_every_claim(tmp_path):
    """reproduce writes REPORT.md and one claims.json record per listed claim, each with a verdict, and the
    same claims with the actuators a vehicle has; no run of the paper's experiments diverges (exit 0)."""
    out = tmp_path / "rep"
    res = invoke("reproduce", "--out", str(out), "--no-sensitivity")
    assert res.exit_code == 0, res.output
    for name in ("claims.json", "claims.limited.json"):
        claims = json.loads((out / name).read_text())
        assert [c["id"] for c in claims] == list(CLAIM_IDS)
        for c in claims:
            assert set(c) >= {"id", "claim", "measured", "threshold", "verdict", "why"}
            assert c["verdict"] in ("holds", "partly", "fails", "untestable")
    report = (out / "REPORT.md").read_text()
    assert all(cid in report for cid in CLAIM_IDS)
    assert (out / "figures" / "e2_formation_variables.png").exists()


def test_schema_docs_are_current():
    """docs/scenarios.md is what the schema generates (regenerate: python -m formflight.scenarios.docs)."""
    from pathlib import Path

    from formflight.scenarios.docs import render

    path = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"
    assert path.read_text() == render()


def test_json_outputs_write_never_as_null(tmp_path):
    """A claim measured as 'never' (inf) or a nan figure is written as null, not a crash or invalid JSON."""
    import numpy as np

    from formflight.study.outputs import dump_json

    dump_json(tmp_path / "c.json", {"measured": {"f1": float("inf"), "f2": np.float64(0.5)}, "x": [float("nan"), 1]})
    assert json.loads((tmp_path / "c.json").read_text()) == {"measured": {"f1": None, "f2": 0.5}, "x": [None, 1]}


def test_compile_notice_speaks_for_the_drivers_only():
    """A kernel compilation (numba's "numba:compile" event, sent on cache misses only) gives one line
    before and one after; helpers compiled inside it, and other functions, stay silent."""
    from numba.core import event as ev

    from formflight.core.jit import announce_compilation
    from formflight.sim import kernel

    lines: list[str] = []

    def send(status, dispatcher):
        ev.broadcast(ev.Event("numba:compile", status, data={"dispatcher": dispatcher, "args": (),
                                                             "return_type": None}))

    with announce_compilation(lines.append):
        send(ev.EventStatus.START, kernel.run_one)
        send(ev.EventStatus.START, kernel.summarise)  # a helper, compiled while run_one compiles
        send(ev.EventStatus.END, kernel.summarise)
        send(ev.EventStatus.END, kernel.run_one)
        send(ev.EventStatus.START, kernel.locate_divergence)  # alone: not a driver
        send(ev.EventStatus.END, kernel.locate_divergence)
    send(ev.EventStatus.START, kernel.run_one)  # after the context: nothing listens
    assert len(lines) == 2, lines
    assert "compiling the simulation kernel (run_one)" in lines[0]
    assert lines[1].startswith("formflight: kernel compiled in ")
    with announce_compilation(lines.append, "/x/_kernel_aot.so: built from other sources"):
        send(ev.EventStatus.START, kernel.run_range)
        send(ev.EventStatus.END, kernel.run_range)
    assert "(no ahead-of-time kernel to use: /x/_kernel_aot.so: built from other sources; `formflight warmup` " \
           "builds it)" in lines[2], lines


def test_info_names_the_kernel_and_why(tmp_path, monkeypatch):
    """`formflight info` says which kernel runs use; where the ahead-of-time one is not used, why."""
    from formflight.sim import loader as aot
    monkeypatch.setenv(aot.ENV_CHOICE, "auto")
    monkeypatch.setattr(aot, "_loaded", {})
    monkeypatch.setattr(aot, "locations", lambda: [tmp_path])
    res = invoke("info")
    assert res.exit_code == 0, res.output
    assert "kernel: numba's JIT" in res.output
    assert f"ahead-of-time kernel not used: {tmp_path}: not built" in res.output
    monkeypatch.setenv(aot.ENV_CHOICE, "fast")
    text = one_line_error(invoke("info"))
    assert "FORMFLIGHT_KERNEL" in text and "'fast'" in text and "'auto', 'aot' or 'jit'" in text


def test_warmup_falls_back_to_the_jit_where_the_build_fails(monkeypatch):
    """No usable module and a failing build (say, no C compiler): warmup says so, compiles the JIT
    kernel instead and exits 0; runs then use the JIT."""
    from formflight.sim import loader as aot
    monkeypatch.setenv(aot.ENV_CHOICE, "auto")  # (warmup sets it; restored after the test)
    monkeypatch.setattr(aot, "_loaded", {})
    monkeypatch.setattr(aot, "_try_load", lambda: (None, ["(no module)"]))

    def fail(dest=None, **kw):
        raise RuntimeError("building the kernel module failed (exit 1): no C compiler")

    from formflight import build

    monkeypatch.setattr(build, "build", fail)
    res = CliRunner().invoke(main, ["warmup"])
    assert res.exit_code == 0, res.output
    assert "the ahead-of-time kernel was not built, runs use numba's JIT: building the kernel module failed" \
           in res.output
    assert "just-in-time kernel ready in numba's cache" in res.output
    assert res.output.strip().endswith("runs use the just-in-time kernel")


def test_vector_figures_on_request(tmp_path):
    """`--figure-format svg --figure-format pdf`: those formats and no other, each figure once."""
    out = tmp_path / "v"
    res = invoke("run", "paper-circle", "--out", str(out), "--t-final", "0.5", "--set", "compare=[\"nststsm\"]",
                 "--figure-format", "svg", "--figure-format", "pdf")
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names and all(n.endswith((".svg", ".pdf")) for n in names)
    assert len([n for n in names if n.endswith(".svg")]) == len([n for n in names if n.endswith(".pdf")]) == 8


def test_an_interrupt_that_escaped_a_string_exec_still_exits_130(tmp_path):
    """CPython remembers a KeyboardInterrupt that escaped an ``exec`` or ``eval`` of a string
    (dataclasses, namedtuple and multiprocessing's shared values build their code that way) and, when
    the main module was run with ``-m`` (``python -m formflight.cli``), sends itself SIGINT at exit
    even though the exception was caught: a Ctrl-C that landed there ended the run by the signal
    (exit status -2 to Python's subprocess) instead of 130 (found by the Ctrl-C test, on CI, once)."""
    (tmp_path / "interrupted_in_exec.py").write_text(
        "import formflight.cli as cli, formflight.scenarios.files as files\n"
        "files.shipped = lambda: exec('raise KeyboardInterrupt')\n"
        "cli.main(['list'])\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "interrupted_in_exec"], capture_output=True, text=True,
                          timeout=120, env=env, cwd=tmp_path)
    assert proc.returncode == 130, (proc.returncode, proc.stderr)
    assert proc.stderr == "\nformflight: interrupted (SIGINT); nothing was left behind\n"
