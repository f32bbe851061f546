"""Figures drawn on every core, the progress bar over a whole run, and a real full disk.

Before this change (2b845f8) the figures were drawn one after the other on one core (``formflight
run paper-formation`` took 9.6 s with them, 1.4 s without, on the AMD EPYC), the progress bar
counted the simulation only, and a full disk was only simulated by raising ENOSPC by hand.
"""

from __future__ import annotations

import multiprocessing
import os
import pty
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from formflight.analysis import figures as F
from formflight.scenarios.files import load
from formflight.study import drawing, outputs
from formflight.study.experiment import run_study

needs_fork = pytest.mark.skipif(not drawing._can_fork(), reason="figures are drawn in forked processes on Linux only")


@pytest.fixture(scope="module")
def short_comparison():
    sf = load("paper-circle", {"sim.t_final": 1.0})
    return sf, run_study(sf)


@needs_fork
def test_figures_drawn_on_two_processes_are_those_drawn_on_one(short_comparison, tmp_path, monkeypatch):
    """The same PNG bytes and the same files, whichever process drew each figure."""
    monkeypatch.setattr(F, "FORMATS", ["png"])  # (SVG files carry the time they were written)
    sf, study = short_comparison
    got = {}
    for jobs in (1, 2):
        written: list[Path] = []
        drawing.draw(outputs.figure_tasks(study, sf, tmp_path / str(jobs)), written, jobs=jobs)
        got[jobs] = {p.name: p.read_bytes() for p in written}
    assert sorted(got[1]) == sorted(got[2]) and len(got[1]) == 8  # (no followers: no formation figures)
    assert all(got[1][name] == got[2][name] for name in got[1])
    assert multiprocessing.active_children() == []


def _slow(written):
    time.sleep(0.3)


def _fails_in_a_worker(parent: int):
    def task(written):
        time.sleep(0.3)
        if os.getpid() != parent:
            raise ValueError("boom in a worker")
    return task


@needs_fork
def test_an_error_in_a_worker_is_raised_here_and_no_worker_is_left():
    # every task fails in a worker: whichever the worker takes, it fails there
    tasks = [_fails_in_a_worker(os.getpid())] * 4
    with pytest.raises(ValueError, match="boom in a worker"):
        drawing.draw(tasks, [], jobs=2)
    assert multiprocessing.active_children() == []


@needs_fork
def test_a_worker_that_dies_is_an_error_naming_its_exit_status():
    parent = os.getpid()

    def dies(written):
        time.sleep(0.3)
        if os.getpid() != parent:
            os._exit(7)

    with pytest.raises(RuntimeError, match="exit status 7"):
        drawing.draw([dies] * 3, [], jobs=2)  # (whichever task the worker takes, it dies there)
    assert multiprocessing.active_children() == []


class _Stop(BaseException):
    pass


def _raise_stop(signum, frame):
    raise _Stop


@needs_fork
def test_a_signal_while_a_worker_is_forked_stops_that_worker_too(monkeypatch):
    """A signal that lands just after a fork (found by the signal test of a whole run: once in a few dozen,
    the new worker was not yet on the list of those to stop, drew on into the removed staging folder and
    made it again). It is held back until the worker is on the list, then stops every worker."""
    from multiprocessing.context import ForkProcess

    real_start = ForkProcess.start

    def start_then_signal(self):
        real_start(self)
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(ForkProcess, "start", start_then_signal)
    old = signal.signal(signal.SIGTERM, _raise_stop)
    try:
        with pytest.raises(_Stop):
            drawing.draw([_slow] * 6, [], jobs=2)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert multiprocessing.active_children() == []


def test_progress_counts_every_figure_once():
    seen: list[tuple[int, int]] = []
    drawing.draw([lambda w: None] * 5, [], jobs=1, progress=lambda k, n: seen.append((k, n)))
    assert seen == [(1, 5), (2, 5), (3, 5), (4, 5), (5, 5)]


@needs_fork
def test_progress_on_two_processes_never_goes_back_and_ends_at_the_total():
    seen: list[tuple[int, int]] = []
    drawing.draw([lambda w: time.sleep(0.05)] * 8, [], jobs=2, progress=lambda k, n: seen.append((k, n)))
    counts = [k for k, _ in seen]
    assert counts == sorted(counts) and counts[-1] == 8 and all(n == 8 for _, n in seen)


@needs_fork
def test_a_full_disk_in_a_worker_stays_an_oserror_here():
    """An OSError from a worker reaches this process as an OSError (exit status 3 in the CLI), even when
    wrapped in an exception that cannot be rebuilt from a pickle."""
    import errno

    from formflight.core.errors import ConfigError

    parent = os.getpid()

    def full(written):
        time.sleep(0.2)
        if os.getpid() != parent:
            try:
                raise OSError(errno.ENOSPC, "No space left on device", "figures/a.png")
            except OSError as err:
                raise ConfigError("figures", "a.png", "room on the disk") from err

    with pytest.raises(OSError, match="No space left on device"):
        drawing.draw([full] * 3, [], jobs=2)
    assert multiprocessing.active_children() == []


def _run_on_a_terminal(args: list[str]) -> tuple[int, str, str]:
    """``formflight`` with its standard error on a pseudo-terminal; (status, stdout, what the terminal got)."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "formflight.cli", *args], stdout=subprocess.PIPE,
                            stderr=slave, text=True)
    os.close(slave)
    got = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        got += chunk
    os.close(master)
    out = proc.stdout.read()
    return proc.wait(timeout=300), out, got.decode(errors="replace")


def test_one_bar_covers_the_simulation_and_every_output_on_a_terminal(tmp_path):
    status, out, terminal = _run_on_a_terminal(["run", "paper-formation", "--figure-format", "png",
                                                "--out", str(tmp_path / "d")])
    assert status == 0, terminal
    assert "simulation" in terminal, terminal[-300:]
    assert "figures 10/10" in terminal and "100%" in terminal, terminal[-300:]
    assert "files in" in out and "[#" not in out  # the bar never goes to standard output


def test_no_bar_where_standard_error_is_not_a_terminal(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "formflight.cli", "run", "paper-circle", "--t-final", "2",
                           "--figure-format", "png", "--out", str(tmp_path / "d")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "figures" not in proc.stderr and "%" not in proc.stderr


@needs_fork
def test_ctrl_c_on_the_terminal_during_the_figures_leaves_nothing(tmp_path):
    """A terminal's Ctrl-C reaches every process of the group, the figure workers too: the run
    exits 130, the workers are gone, and no staging folder or lock is left. (The whole run and three
    formats, so that the figures take several seconds: with 20 s in PNG they were done within the time a
    loaded machine took to notice they had begun, and the interrupt found the run finished.)"""
    cmd = [sys.executable, "-m", "formflight.cli", "run", "paper-formation", "--figure-format", "png",
           "--figure-format", "svg", "--figure-format", "pdf", "--out", str(tmp_path / "d")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait until the figures are being drawn
        if any(p.name.startswith(".d.tmp-") and (p / "figures").exists() for p in tmp_path.iterdir()):
            break
        time.sleep(0.02)
    else:
        proc.kill()
        pytest.fail("the figures were never started")
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    with pytest.raises(ProcessLookupError):  # nobody left in the group
        os.killpg(proc.pid, 0)


def _small_files_only():
    resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))  # 1 MiB a file: writes past it fail with EFBIG
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # (instead of killing the process)


def test_a_disk_too_small_for_the_time_series_is_exit_3_and_leaves_nothing(tmp_path):
    """A real write that fails (a file-size limit of 1 MiB; paper-circle's series are 30 MB): exit 3,
    one line naming the file and the cause, no output folder, no staging folder, no lock."""
    proc = subprocess.run([sys.executable, "-m", "formflight.cli", "run", "paper-circle", "--no-figures",
                           "--format", "npz", "--out", str(tmp_path / "d")], capture_output=True, text=True,
                          timeout=300, preexec_fn=_small_files_only)
    assert proc.returncode == 3, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("formflight: error: ") and "File too large" in lines[0], lines
    assert f"{tmp_path / 'd' / 'timeseries'}/" in lines[0] and "(nothing was written)" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == []
