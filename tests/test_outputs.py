"""Outputs whole or not at all, under failures, signals and a second run; one exit status per outcome.

Each test here failed on 3ee18f6, where an existing folder was merged into, a second run into the
same folder wrote beside the first, a signal during the write left a staging folder behind, and
every non-configuration failure was a traceback with exit status 1 (the code of a divergence).
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

import formflight as ff
from formflight.cli import EXIT_STATUS, main
from formflight.core.signals import STOPPING, signals_held
from formflight.sim import engine
from formflight.study import outputs

from .conftest import circle_scenario


def _leftovers(folder: Path, keep: str = "d") -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != keep)


def test_staging_replaces_nothing_until_it_succeeds(tmp_path):
    """A block that fails leaves the target as it was and no staging folder or lock beside it."""
    out = tmp_path / "d"
    with pytest.raises(RuntimeError), outputs.staging(out) as tmp:
        (tmp / "metrics.json").write_text("{}")
        raise RuntimeError("boom")
    assert not out.exists() and _leftovers(tmp_path) == []


def test_an_existing_folder_is_refused_or_replaced_whole(tmp_path):
    """A non-empty target is refused (naming --force); with force it is replaced as a whole, never merged."""
    out = tmp_path / "d"
    out.mkdir()
    (out / "old.png").write_text("old")
    with pytest.raises(ff.ConfigError, match="--out.*holds 1 entries; --force replaces it whole"):
        with outputs.staging(out):
            pass
    with outputs.staging(out, force=True) as tmp:
        (tmp / "metrics.json").write_text("{}")
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"] and _leftovers(tmp_path) == []


def test_an_empty_folder_is_filled(tmp_path):
    out = tmp_path / "d"
    out.mkdir()
    with outputs.staging(out) as tmp:
        (tmp / "a").write_text("1")
    assert (out / "a").read_text() == "1" and _leftovers(tmp_path) == []


@pytest.mark.parametrize("bad, why", [("", "a folder name"), (".", "other than the current one")])
def test_the_current_folder_is_no_target(tmp_path, monkeypatch, bad, why):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ff.ConfigError, match=why):
        outputs.check_target(bad)


def test_a_second_run_into_the_same_folder_is_refused_at_once(tmp_path):
    """While one process writes a folder, another asking for it gets a ConfigError naming that process."""
    out = tmp_path / "d"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time\nfrom pathlib import Path\nfrom formflight.study import outputs\n"
        f"with outputs.locked(Path({str(out)!r})):\n    print('held', flush=True)\n    time.sleep(30)\n")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ff.ConfigError, match=f"process {holder.pid} is writing it"):
            with outputs.staging(out):
                pass
    finally:
        holder.kill()
        holder.wait()
    with outputs.staging(out) as tmp:  # the dead holder's lock is the system's to release
        (tmp / "a").write_text("1")
    assert _leftovers(tmp_path) == []


def test_a_failed_write_is_an_environment_failure_and_leaves_nothing(tmp_path):
    """An OSError while writing (a full disk) becomes EnvironmentFailure; nothing is left in place."""
    out = tmp_path / "d"
    with pytest.raises(outputs.EnvironmentFailure, match="No space left on device"):
        with outputs.staging(out) as tmp:
            (tmp / "part").write_text("x")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp / "timeseries"))
    assert not out.exists() and _leftovers(tmp_path) == []


def _cli(args, **env):
    return CliRunner().invoke(main, args, env=env)


def test_exit_status_environment_failure(tmp_path, monkeypatch):
    """A full disk during the write: exit 3, one line naming the path and the cause, nothing written."""
    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "timeseries/nststsm.parquet")

    monkeypatch.setattr(outputs, "_export", full)
    res = _cli(["run", "paper-circle", "--out", str(tmp_path / "d"), "--t-final", "0.2", "--no-figures"])
    assert res.exit_code == EXIT_STATUS["environment failed"] == 3, res.output
    lines = [ln for ln in res.output.splitlines() if ln.startswith("formflight:")]
    assert lines == ["formflight: error: timeseries/nststsm.parquet: No space left on device (nothing was written)"]
    assert _leftovers(tmp_path, keep="") == []


def test_exit_status_internal_error_is_one_line_and_debug_shows_the_traceback(tmp_path, monkeypatch):
    def bug(*a, **k):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(outputs, "study_metrics", bug)
    args = ["run", "paper-circle", "--out", str(tmp_path / "d"), "--t-final", "0.2", "--no-figures"]
    res = _cli(args)
    assert res.exit_code == 4 and "Traceback" not in res.output
    assert "formflight: internal error: ZeroDivisionError: float division by zero (run with --debug" in res.output
    res = _cli(["--debug"] + args)
    assert isinstance(res.exception, ZeroDivisionError)
    assert _leftovers(tmp_path, keep="") == []


def test_usage_errors_are_one_line_with_status_2():
    for args in (["run", "paper-circle"], ["--bogus"], ["run", "paper-circle", "--out", "x", "--export-every", "0"]):
        res = _cli(args)
        assert res.exit_code == 2, (args, res.output)
        assert len(res.output.strip().splitlines()) == 1 and res.output.startswith("formflight: error: "), res.output


def test_the_size_check_refuses_a_run_too_large_before_it_starts(tmp_path, monkeypatch):
    """A recording over the limit is refused with the estimate and the ways out, before anything is
    allocated; the API refuses it too."""
    s = circle_scenario(t_final=10.0)
    need = engine.recording_bytes(1, 1, s.sim)
    monkeypatch.setenv(engine.MAX_MEMORY_ENV, str(need - 1))
    with pytest.raises(ff.ConfigError, match=r"sim.record_every.*needs .* GiB for 1 run\(s\) of 10000 steps"):
        ff.simulate(s)
    monkeypatch.setenv(engine.MAX_MEMORY_ENV, str(need))
    assert ff.simulate(s).ok
    res = _cli(["run", "paper-circle", "--out", str(tmp_path / "d"), "--no-figures", "--max-memory", "10M"])
    assert res.exit_code == 2 and "record every N-th step" in res.output and not (tmp_path / "d").exists()


@pytest.mark.parametrize("text, expected", [("123", 123), ("1.5K", 1536), ("8G", 8 * 2**30), ("2 MB", 2 * 2**20)])
def test_sizes_parse(text, expected):
    assert engine.parse_size(text) == expected


@pytest.mark.parametrize("text", ["", "-1", "lots", "inf", "0"])
def test_bad_sizes_are_clear_errors(text):
    with pytest.raises(ff.ConfigError, match="a size in bytes"):
        engine.parse_size(text)


STATUS_OF = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_a_signal_at_any_stage_leaves_nothing_behind(tmp_path, sig):
    """`formflight run` with figures, sent a signal at several moments (during the simulation, while
    the outputs are written, near the end): each time the exit status is the signal's, nothing but a
    whole output folder (when the run got that far) is left, and no staging folder or lock."""
    cmd = [sys.executable, "-m", "formflight.cli", "run", "paper-circle", "--t-final", "1", "--figure-format", "png"]
    t0 = time.perf_counter()
    base = subprocess.run(cmd + ["--out", str(tmp_path / "base")], capture_output=True, text=True, timeout=300)
    whole = time.perf_counter() - t0
    assert base.returncode == 0, base.stderr
    expected = sorted(p.relative_to(tmp_path / "base").as_posix() for p in (tmp_path / "base").rglob("*"))
    for k, frac in enumerate((0.3, 0.6, 0.85, 0.95)):
        where = tmp_path / f"run{k}"
        where.mkdir()
        proc = subprocess.Popen(cmd + ["--out", str(where / "d")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        time.sleep(frac * whole)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=300)
        assert proc.returncode in (STATUS_OF[sig], 0, -sig), (frac, proc.returncode, err)
        assert _leftovers(where) == [], (frac, err)
        if (where / "d").exists():  # finished before the signal, or the signal came during the commit
            got = sorted(p.relative_to(where / "d").as_posix() for p in (where / "d").rglob("*"))
            assert got == expected, frac


def test_an_interrupt_as_the_series_thread_starts_still_waits_for_it(tmp_path, monkeypatch):
    """Ctrl-C landing while the time-series thread starts (inside ``pool.submit``) kept it off the pool's
    list: the pool's shutdown did not wait for it, the staging folder was removed while it wrote, and it
    made the folder again (found by the Ctrl-C test, one run in five). The thread is now started with
    the signals held back, and waited for before the cleanup."""
    import threading

    from formflight.scenarios.files import load
    from formflight.study.experiment import run_study

    sf = load("paper-circle", {"sim.t_final": 0.2, "compare": ["nststsm"]})
    study = run_study(sf)

    def slow_export(res, base, fmt, mat):
        time.sleep(0.3)
        base.parent.mkdir(parents=True, exist_ok=True)
        base.with_suffix(".npz").write_bytes(b"x")

    real_start = threading.Thread.start

    def start_then_interrupt(self):
        real_start(self)
        if self.name.startswith("ThreadPoolExecutor"):
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(outputs, "_export", slow_export)
    monkeypatch.setattr(threading.Thread, "start", start_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        outputs.write_run(study, sf, tmp_path / "d", figures=False)
    time.sleep(0.5)  # (were the thread still running, it would write now)
    assert _leftovers(tmp_path, keep="") == []


def test_the_series_thread_imports_nothing_so_a_held_import_lock_cannot_stop_it(tmp_path):
    """A signal's exception landing inside importlib on the calling thread can leave CPython's global
    import lock held by it; the time-series thread then waited for ever importing pyarrow, and the
    run with it (found by the SIGHUP test on a fresh clone: ``formflight run`` hung for 300 s). The
    writers' modules are now imported on the calling thread first. Here the lock is held as such an
    exception leaves it, in a new process (where pyarrow is not imported yet), Parquet and .mat asked for;
    60 s is 30 times what the write takes."""
    script = tmp_path / "held_import_lock.py"
    script.write_text(
        "import _imp, sys\n"
        "from formflight.scenarios.files import load\n"
        "from formflight.study import outputs\n"
        "from formflight.study.experiment import run_study\n"
        "sf = load('paper-circle', {'sim.t_final': 0.2, 'compare': ['nststsm']})\n"
        "study = run_study(sf)\n"
        "assert 'pyarrow' not in sys.modules and 'scipy.io' not in sys.modules\n"
        "_imp.acquire_lock()  # as an exception between importlib's acquire and its try leaves it\n"
        "outputs.write_run(study, sf, __import__('pathlib').Path(sys.argv[1]), figures=False, mat=True)\n"
        "_imp.release_lock()\n"
        "print('written')\n")
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / "d")], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and proc.stdout == "written\n", proc.stderr
    assert {p.suffix for p in (tmp_path / "d" / "timeseries").iterdir()} >= {".parquet", ".mat"}


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_whose_exception_surfaces_as_another_still_exits_with_its_status(tmp_path, monkeypatch, sig):
    """A library that catches the signal's exception and fails in its cleanup (matplotlib gave "ValueError:
    Invalid bounding box" for a SIGHUP while it drew; an extension module cut in its initialisation an
    ImportError for a SIGINT) used to turn the signal into an internal error (exit 4)."""

    def metrics_cut_by_a_signal(*args, **kwargs):
        try:
            os.kill(os.getpid(), sig)
            time.sleep(5)  # the handler raises at the next bytecode
        finally:
            raise ValueError("Invalid bounding box")  # replaces the signal's exception

    monkeypatch.setattr(outputs, "study_metrics", metrics_cut_by_a_signal)
    res = CliRunner().invoke(main, ["run", "paper-circle", "--t-final", "0.2", "--no-figures", "--out",
                                    str(tmp_path / "out")])
    assert res.exit_code == 128 + sig, res.output
    assert "nothing was left behind" in res.output and "internal error" not in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_background_call_returns_its_value_and_raises_its_error():
    """The reproduction's second process (formflight.study.report.Background): the value comes back
    through the pipe; an error in the process is raised in the caller as itself (so the CLI's exit
    status for it is the same as without the process), the process's traceback in a note; stop()
    ends a running one."""
    import math
    import time

    from formflight.study.report import Background

    assert Background(math.sqrt, 4.0).result() == 2.0
    with pytest.raises(ValueError, match="math domain error") as info:
        Background(math.sqrt, -1.0).result()
    assert any("background process" in note for note in info.value.__notes__)
    sleeper = Background(time.sleep, 60.0)
    t0 = time.perf_counter()
    sleeper.stop()
    assert not sleeper._proc.is_alive() and time.perf_counter() - t0 < 30.0


def _stopping_state():
    return signal.pthread_sigmask(signal.SIG_BLOCK, ()), {s: signal.getsignal(s) for s in STOPPING}


def test_a_signal_handled_as_the_hold_begins_leaves_the_mask_as_it_was(monkeypatch):
    """Python runs a pending signal's handler inside ``pthread_sigmask`` after the mask has changed:
    an interrupt raised there, as the hold began, used to leave the stop signals blocked for good
    (every later Ctrl-C, and every process started later, held back)."""
    before = _stopping_state()
    real = signal.pthread_sigmask
    raised = []

    def raises_once_blocked(how, mask):
        old = real(how, mask)
        if how == signal.SIG_BLOCK and set(mask) == set(STOPPING) and not raised:
            raised.append(how)
            raise KeyboardInterrupt  # after the change, as a handler run at the call would
        return old

    monkeypatch.setattr(signal, "pthread_sigmask", raises_once_blocked)
    with pytest.raises(KeyboardInterrupt):
        with signals_held():
            pytest.fail("the block ran although its entry was interrupted")
    monkeypatch.setattr(signal, "pthread_sigmask", real)
    assert _stopping_state() == before


@pytest.mark.parametrize("when", ["before", "after"])
@pytest.mark.parametrize("cut", [0, 1, 2], ids=lambda k: f"handler{k}")
def test_a_signal_handled_as_the_hold_ends_still_puts_everything_back(monkeypatch, cut, when):
    """Python runs a pending signal's handler inside ``signal.signal`` before the handler changes, and
    between bytecodes, so also just after the call: an interrupt raised while the hold put the handlers
    back used to leave the rest of them noting signals that nobody would hand on, and the mask
    blocked. It is raised once all is put back."""
    before = _stopping_state()
    real = signal.signal
    restoring = []

    def raises_once(sig, handler):
        if getattr(handler, "__name__", "") != "note":  # putting a handler back
            restoring.append(sig)
            if len(restoring) == cut + 1:
                if when == "after":
                    real(sig, handler)
                raise KeyboardInterrupt  # as a handler run at the call, or just after it, would
        return real(sig, handler)

    monkeypatch.setattr(signal, "signal", raises_once)
    with pytest.raises(KeyboardInterrupt):
        with signals_held():
            pass
    monkeypatch.setattr(signal, "signal", real)
    assert _stopping_state() == before


def test_a_handler_python_did_not_install_is_left_to_the_mask(monkeypatch):
    """``signal.getsignal`` gives None for a handler installed outside Python (a host program's), and
    such a handler cannot be put back from Python: the hold used to retry putting it back for ever, the
    stop signals blocked. That signal is now held by the mask alone, its handler never replaced."""
    before = _stopping_state()
    real_get, real_set = signal.getsignal, signal.signal
    touched = []
    monkeypatch.setattr(signal, "getsignal", lambda s: None if s == signal.SIGHUP else real_get(s))
    monkeypatch.setattr(signal, "signal", lambda s, h: (touched.append(s), real_set(s, h))[1])
    with signals_held():
        assert signal.SIGHUP in signal.pthread_sigmask(signal.SIG_BLOCK, ())
    monkeypatch.undo()
    assert signal.SIGHUP not in touched and touched  # the other two were replaced and put back
    assert _stopping_state() == before
