"""Writing a run's outputs (metrics, time series, figures, tables) whole or not at all."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable
from contextlib import contextmanager, suppress
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import evaluation as ev
from ..analysis import figures as F
from ..analysis import formations
from ..analysis import tables as T
from ..core.errors import ConfigError
from ..core.signals import signals_held
from ..scenarios.files import ScenarioFile
from ..sim import result as R
from . import drawing
from .experiment import Study


class EnvironmentFailure(Exception):
    """The machine failed a run while its outputs were written (disk full, permission, read-only
    file system): nothing of the run is left in place. ``formflight`` exits with status 3."""

    def __init__(self, path: object, cause: str) -> None:
        super().__init__(f"{path}: {cause} (nothing was written)")
        self.path, self.cause = path, cause


class Terminated(BaseException):
    """SIGTERM or SIGHUP while an output folder is being written: raised in the main thread, so that
    the staging folder and the lock are removed as for an exception (``formflight`` then exits with
    status 128 + the signal's number)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def outcome(self) -> str:
        """``"terminated"`` or ``"hung up"``."""
        return {signal.SIGTERM: "terminated", signal.SIGHUP: "hung up"}.get(self.signum, "stopped")


def check_writable(out: Path) -> None:
    """Fail early (as bad input) when ``out`` cannot be created or written."""
    out = Path(out)
    parent = out if out.exists() else out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", str(out), "a folder (it is a file)")
    if not parent.is_dir():
        raise ConfigError("--out", str(out), f"a folder that can be created ({parent} is a file)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError("--out", str(out), f"a writable folder ({parent} is not writable)")


def check_target(out: Path | str, force: bool = False) -> Path:
    """The output folder ``out`` as an absolute path, where a run may write it whole.

    Raises
    ------
    ConfigError
        ``out`` is empty, the current folder or one above it, a file, not writable, or an existing
        folder with entries (unless ``force``: the run then replaces it whole, never merges).
    """
    if not str(out).strip():
        raise ConfigError("--out", str(out), "a folder name (an empty one would write into the current folder)")
    path = Path(out).absolute()
    cwd = Path.cwd().absolute()
    if path == cwd or path in cwd.parents:
        raise ConfigError("--out", str(out), "a folder other than the current one and those above it")
    check_writable(path)
    if path.is_dir() and not force:
        entries = sum(1 for _ in path.iterdir())
        if entries:
            raise ConfigError("--out", str(out), f"a new or empty folder (it holds {entries} entries; --force "
                              "replaces it whole)")
    return path


_held: dict[Path, int] = {}  # the output folders this process holds the lock of, and how often
_held_lock = threading.Lock()


def lock_file(out: Path) -> Path:
    """The lock beside output folder ``out``: ``.<name>.lock`` in its parent."""
    return out.parent / f".{out.name}.lock"


@contextmanager
def locked(out: Path):
    """Hold the lock of output folder ``out`` (absolute) for the duration: a second process that asks
    for it gets a ConfigError at once, naming the process that holds it. Re-entrant within a process.
    The lock file is removed on leaving; the operating system releases the lock of a process that dies."""
    import fcntl

    with _held_lock:
        if out in _held:
            _held[out] += 1
            reentered = True
        else:
            reentered = False
    if reentered:
        try:
            yield
        finally:
            with _held_lock:
                _held[out] -= 1
        return
    path = lock_file(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        other = os.read(fd, 64).decode(errors="replace").strip() or "another process"
        os.close(fd)
        raise ConfigError("--out", str(out), f"a folder no other run is writing (process {other} is writing it; "
                          f"its lock: {path})") from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        with _held_lock:
            _held[out] = 1
        yield
    finally:
        with _held_lock:
            _held.pop(out, None)
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        os.close(fd)


#: The signals that clean up an output folder being written instead of killing the process at once.
CLEANUP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


_pending: list[int] = []  # signals received while an output folder is written (see raise_pending)
_received: list[int] = []  # every stopping signal received while one was written, kept after it (signal_received)


def _raise_terminated(signum, frame):
    _pending.append(signum)  # kept: an exception raised inside a finaliser is printed and dropped
    _received.append(signum)
    raise Terminated(signum)


def _raise_interrupt(signum, frame):
    _received.append(signum)
    raise KeyboardInterrupt


def signal_received() -> int | None:
    """The first stopping signal (SIGINT, SIGTERM, SIGHUP) received while an output folder was being
    written, or None. The exception a signal raises can surface as another one (a library that
    catches it and fails in its cleanup, an extension module cut in its initialisation): the
    command line asks this to exit with the signal's status all the same."""
    return _received[0] if _received else None


def raise_pending() -> None:
    """Raise :class:`Terminated` for a signal whose exception was swallowed (it arrived inside a
    finaliser or a callback, where Python prints an exception and goes on)."""
    if _pending:
        raise Terminated(_pending[0])


@contextmanager
def terminations_raise():
    """In the main thread, SIGTERM and SIGHUP raise :class:`Terminated` for the duration (SIGINT raises
    KeyboardInterrupt as always), so that cleanups run; elsewhere, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _pending.clear()
    _received.clear()
    previous = {s: signal.signal(s, _raise_terminated) for s in CLEANUP_SIGNALS}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # Python's own: noted, then as always
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _raise_interrupt)
    try:
        yield
        raise_pending()
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        _pending.clear()


@contextmanager
def output_target(out: Path | str, force: bool = False):
    """The whole life of an output folder: checked (:func:`check_target`), locked (:func:`locked`),
    with SIGTERM and SIGHUP raising :class:`Terminated` (:func:`terminations_raise`). Yields the
    folder's absolute path; :func:`staging` writes it."""
    path = check_target(out, force)
    with terminations_raise(), locked(path):
        yield path


@contextmanager
def staging(out: Path | str, force: bool = False):
    """A staging folder beside ``out`` that becomes ``out`` in one rename when the block succeeds.

    An existing ``out`` is refused unless it is empty or ``force`` (then it is replaced whole).
    On any exception or signal (SIGINT, SIGTERM, SIGHUP) the staging folder is removed and ``out``
    is left as it was; an OSError while writing (disk full, permission) is raised as
    :class:`EnvironmentFailure`.
    """
    with output_target(out, force) as path:
        tmp = None
        try:
            with signals_held():
                tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
            try:
                yield tmp
            except OSError as err:  # named as the output it was for (the staging folder is about to go)
                where = str(err.filename or tmp).replace(str(tmp), str(path), 1)
                raise EnvironmentFailure(where, err.strerror or str(err)) from err
            with signals_held():
                raise_pending()
                _commit(tmp, path)
                tmp = None
        finally:
            if tmp is not None:
                with signals_held():
                    shutil.rmtree(tmp, ignore_errors=True)


def _commit(tmp: Path, out: Path) -> None:
    """``tmp`` becomes ``out``; an existing ``out`` (empty, or replaced by --force) goes as a whole."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.rename(out, old / "out")
    try:
        os.rename(tmp, out)
    except OSError as err:
        if old is not None:
            os.rename(old / "out", out)
            shutil.rmtree(old, ignore_errors=True)
        raise EnvironmentFailure(out, err.strerror or str(err)) from err
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def dump_json(path: Path, data: Any) -> None:
    """Write strict JSON: numpy scalars as numbers, nan/inf as null ("never converged", "no data")."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_ready(data), indent=2, allow_nan=False) + "\n")


def _json_ready(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _json_ready(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_ready(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def study_metrics(study: Study, sf: ScenarioFile) -> dict[str, Any]:
    runs = [ev.run_metrics(v.label, study.results[v.label], sf.analysis,
                           {"baseline_scale": v.scale, "baseline_note": v.note}) for v in study.variants]
    first = study.results[study.variants[0].label]
    return ev.document(sf.name, runs, ev.settings_of(first), study.rule if sf.compare else None, sf.analysis)


def series_of(study: Study) -> F.Series:
    if len(study.variants) > 1:
        return [(v.label, study.results[v.label], study.results[v.label].vehicles[0]) for v in study.variants]
    res = study.results[study.variants[0].label]
    return [(name, res, name) for name in res.vehicles]


def follower_series(study: Study) -> F.Series:
    """Every follower of every variant, labelled by its name (and the variant's, where there are several)."""
    out = []
    for v in study.variants:
        r = study.results[v.label]
        for name in r.vehicles:
            if r.config["vehicles"][r.vehicles.index(name)].get("follower"):
                out.append((name if len(study.variants) == 1 else f"{v.label}: {name}", r, name))
    return out


def figure_tasks(study: Study, sf: ScenarioFile, out: Path, prefix: str = "") -> list[drawing.FigureTask]:
    """The figure set of a run, one task a figure, the costliest first (see :mod:`.drawing`).

    Trajectories in 3-D and in x-y, per-axis position and attitude tracking and errors, the
    observer's estimates, the inputs and, where there are followers, the formation variables
    and errors.
    """
    s = series_of(study)
    dt = study.results[study.variants[0].label].dt
    tag = f"{sf.name}, dt = {dt:g} s"
    w0, w1 = sf.analysis["steady_window"]
    c0 = sf.analysis["chatter_window"][0]
    pos = [(0, "x", "m"), (1, "y", "m"), (2, "z", "m")]
    att = [(0, "phi", "rad"), (1, "theta", "rad"), (2, "psi", "rad")]
    tasks: list[drawing.FigureTask] = [
        partial(F.inputs, s, f"Thrust and torques ({tag})", out, f"{prefix}inputs", zoom=(c0, min(c0 + 1.0, w1))),
        partial(F.observer, s, f"Disturbance observer: estimate vs true and error ({tag})", out, f"{prefix}observer"),
        partial(F.channels, s, "position_error", None, pos, f"Position errors ({tag})", out,
                f"{prefix}position_errors", zoom=(w0, w1)),
        partial(F.channels, s, "attitude_error", None, att, f"Attitude errors ({tag})", out,
                f"{prefix}attitude_errors", zoom=(w0, w1)),
    ]
    followers = follower_series(study)
    if followers:
        lam = [(0, "lambda_x", "m"), (1, "lambda_y", "m"), (2, "e_psi", "rad")]
        errors = [(0, "lambda_x error", "m"), (1, "lambda_y error", "m")]
        tasks += [
            partial(_formation_errors, followers, errors, f"Formation errors, measured positions ({tag})", out,
                    f"{prefix}formation_errors", zoom=(w0, w1)),
            partial(F.channels, followers, "formation", None, lam, f"Formation variables ({tag})", out,
                    f"{prefix}formation_variables"),
        ]
    if any(len(c) > 2 for v in study.variants for c in formations.chains(study.results[v.label])):
        tasks.append(partial(_chains_and_separation, study, sf.analysis, f"String stability and separation ({tag})",
                             out, f"{prefix}string_stability"))
    tasks += [
        partial(F.channels, s, "attitude", "attitude_reference", att, f"Attitude tracking ({tag})", out,
                f"{prefix}attitude_tracking"),
        partial(F.channels, s, "position", "reference_position", pos, f"Position tracking ({tag})", out,
                f"{prefix}position_tracking"),
        partial(F.trajectories_3d, s, f"3-D trajectories ({tag})", out, f"{prefix}trajectories_3d"),
        partial(F.xy_projection, s, f"x-y projection ({tag})", out, f"{prefix}xy_projection"),
    ]
    return tasks


def _chains_and_separation(study: Study, analysis: dict, title: str, out: Path, name: str, written: list[Path]) -> None:
    """The string-stability figure (:func:`formflight.analysis.figures.string_stability`) of every variant."""
    chains, seps = [], []
    safety = analysis.get("safety_distance")
    for v in study.variants:
        r = study.results[v.label]
        if not r.ok:
            continue
        s = formations.string_stability(r, tuple(analysis["steady_window"]))
        chains.append((v.label, [c["vehicles"] for c in s["chains"]], [c["rms_m"] for c in s["chains"]]))
        stride = max(1, -(-len(r.time) // formations.SEPARATION_SAMPLES))
        seps.append((v.label, formations.separation(r, safety, stride), safety))
    F.string_stability(chains, seps, title, out, name, written)


def _formation_errors(followers: F.Series, comps, title: str, out: Path, name: str, written: list[Path],
                      zoom: tuple[float, float]) -> None:
    arrays = [ev.measured_formation_error(r, v) for _, r, v in followers]
    F.derived_channels(followers, arrays, comps, title, out, name, written, zoom=zoom)


def study_figures(study: Study, sf: ScenarioFile, out: Path, written: list[Path], prefix: str = "",
                  meanwhile: Callable[[], None] | None = None, progress: drawing.Progress | None = None) -> None:
    """Draw the figure set of a run (:func:`figure_tasks`) into ``out``, on every core (:func:`.drawing.draw`)."""
    F.prepare()  # matplotlib imported once, before the workers are forked (0.4 s each otherwise)
    out.mkdir(parents=True, exist_ok=True)
    drawing.draw(figure_tasks(study, sf, out, prefix), written, meanwhile=meanwhile, progress=progress)


def _export(res, base: Path, fmt: str, mat: bool) -> None:
    """One run's time series as Parquet (``.npz`` where pyarrow is not installed), CSV or ``.npz`` on
    request, and optionally .mat."""
    base.parent.mkdir(parents=True, exist_ok=True)
    try:
        _write_series(res, base, fmt, mat)
    except OSError as err:
        if err.filename is not None:
            raise
        raise OSError(err.errno, err.strerror or str(err), str(base.with_suffix(f".{fmt}"))) from err


def _write_series(res, base: Path, fmt: str, mat: bool) -> None:
    if fmt == "parquet":
        try:
            res.to_parquet(base.with_suffix(".parquet"))
        except ImportError:  # a core install: numpy's own format, as fast (CSV would take 15 s for experiment 2)
            res.to_npz(base.with_suffix(".npz"))
    elif fmt == "npz":
        res.to_npz(base.with_suffix(".npz"))
    else:
        res.to_csv(base.with_suffix(".csv"))
    if mat:
        res.to_mat(base.with_suffix(".mat"))


def _import_writers(fmt: str, mat: bool) -> None:
    """Import, on the calling thread, the modules :func:`_write_series` imports on first use, so that
    the thread writing the time series imports nothing.

    A signal's exception raised on the calling thread inside an import can leave CPython's global
    import lock held by that thread (importlib takes it a few bytecodes before the ``try`` that
    releases it); a thread importing afterwards waits for it for ever, and so does the join that
    waits for that thread. Where a module is missing, the writer falls back or says so, as before.
    """
    import zipfile  # noqa: F401  (numpy's .npz writer, also Parquet's fallback, imports it on first use)

    for load in ([R.parquet_modules] if fmt == "parquet" else []) + ([R.mat_writer] if mat else []):
        with suppress(ImportError):
            load()


FIGURE_SHARE = 0.8  # of the time writing a run's outputs takes, about the figures' (measured, paper-formation)


def write_run(study: Study, sf: ScenarioFile, out: Path, *, figures: bool = True, mat: bool = False,
              fmt: str = "parquet", export_every: int = 1, force: bool = False,
              progress: Callable[[str, float], None] | None = None) -> list[Path]:
    """Everything ``formflight run`` writes, into ``out`` (staged, so whole or not at all).

    The figures are drawn on every core (:mod:`.drawing`); this process, once the others are
    started, hands the time series to a thread (pyarrow encodes and compresses without the
    GIL), writes the metrics and tables, and then draws figures too. Everything is waited for
    before the staged folder is moved into place, and an error anywhere is raised here.
    ``progress`` is told the stage and the fraction of the outputs written: the metrics and
    time series first, then each figure.
    """
    from concurrent.futures import ThreadPoolExecutor

    def report(stage: str, fraction: float) -> None:
        if progress is not None:
            progress(stage, fraction)

    with staging(out, force) as tmp:
        pool = ThreadPoolExecutor(max_workers=1)
        try:
            return _write_run(study, sf, tmp, pool, figures, mat, fmt, export_every, report)
        finally:
            # waited for whatever arrives meanwhile: an interrupt during a plain join would let the
            # staging folder be removed while the thread still writes into it (found by the Ctrl-C test)
            with signals_held():
                pool.shutdown(wait=True)


def _write_run(study: Study, sf: ScenarioFile, tmp: Path, pool, figures: bool, mat: bool, fmt: str,
               export_every: int, report: Callable[[str, float], None]) -> list[Path]:
    """The body of :func:`write_run`, into the staging folder ``tmp``, the time series on ``pool``."""
    written: list[Path] = []
    exports = []

    def metrics_and_series() -> None:
        report("metrics and time series", 0.0)
        _import_writers(fmt, mat)  # (here, once the figure workers are forked: it overlaps their drawing)
        with signals_held():  # an interrupt inside submit, as its thread starts, would keep it off the pool's list
            exports.extend(pool.submit(_export, study.results[v.label].thinned(export_every),
                                       tmp / "timeseries" / v.label, fmt, mat) for v in study.variants)
        doc = study_metrics(study, sf)
        dump_json(tmp / "metrics.json", doc)
        if len(study.variants) > 1:
            T.write(T.paper_tables(doc["runs"], study.results[study.variants[0].label].vehicles[0]),
                    tmp / "tables", written)

    if figures:
        def figure_done(k: int, n: int) -> None:
            report(f"figures {k}/{n}", FIGURE_SHARE * k / n + (1 - FIGURE_SHARE))

        study_figures(study, sf, tmp / "figures", written, meanwhile=metrics_and_series, progress=figure_done)
    else:
        metrics_and_series()
    for f in exports:
        f.result()
    report("done", 1.0)
    return written
