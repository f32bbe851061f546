"""The ``formflight`` command line: list, show, run, reproduce, warmup, info.

Exit status, one per outcome (:data:`EXIT_STATUS`): 0 success; 1 a simulation diverged (outputs
still written, with the status); 2 bad input or usage; 3 the environment failed (disk full, out of
memory, permission while writing: nothing half-written); 4 an internal error (a bug); 129, 130, 143
hung up (SIGHUP), interrupted (SIGINT), terminated (SIGTERM), with nothing left behind. Every
failure is one line on stderr; ``--debug`` (or ``FORMFLIGHT_DEBUG=1``) shows the traceback.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

import click

from .core.errors import ConfigError

PROGRESS_MIN_SECONDS = 2.0  # runs expected to take longer show a progress bar (on a terminal)
SIMULATION_RATE = 5e5  # vehicle-steps a second, one core: a low estimate (make bench measures 6e5)
OUTPUT_RATE = 2e6  # vehicle-steps of recording written a second (metrics and time series)
FIGURES_SECONDS = 3.0  # the figure set, about (make bench: within 3 s of the run without figures)


#: The exit status of each outcome (also in ``formflight --help`` and the README).
EXIT_STATUS = {"success": 0, "diverged": 1, "bad input or usage": 2, "environment failed": 3, "internal error": 4,
               "hung up (SIGHUP)": 129, "interrupted (SIGINT)": 130, "terminated (SIGTERM)": 143}
DEBUG_ENV = "FORMFLIGHT_DEBUG"
STOP_OUTCOME = {"SIGINT": "interrupted", "SIGTERM": "terminated", "SIGHUP": "hung up"}


def _forget_interrupts() -> None:
    """Make the process end with the status it exits with, even after a caught KeyboardInterrupt.

    CPython (3.8 and later) remembers a KeyboardInterrupt that escaped an ``exec`` or ``eval`` of a
    string, which dataclasses, namedtuple and multiprocessing's shared values use to build their code,
    and, where the main module was run with ``-m`` (``python -m formflight.cli``), sends itself SIGINT
    at exit although the exception was caught: a Ctrl-C that landed there ended the process by the
    signal, not with the status the command line promises. Running an empty string first clears
    that memory.
    """
    exec("")


def _exit(status: int) -> None:
    """End the process with ``status`` (see :func:`_forget_interrupts`)."""
    _forget_interrupts()
    sys.exit(status)


class _Fail(click.ClickException):
    exit_code = 2

    def show(self, file=None) -> None:  # one line, no traceback
        click.echo(f"formflight: error: {self.message}", err=True)


class _Group(click.Group):
    """The command group, with one exit status per outcome and one line per failure (see the module
    docstring); ``CliRunner`` and the console script both go through :meth:`main`."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        from .study.outputs import EnvironmentFailure, Terminated, signal_received

        argv = list(sys.argv[1:] if args is None else args)
        debug = "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")

        def fail(status: int, line: str):
            click.echo(f"formflight: {line}", err=True)
            _exit(status)

        def stopped() -> None:  # a signal's exception that surfaced as another one: the signal's status
            sig = signal_received()
            if sig is not None and not debug:
                name = signal.Signals(sig).name
                fail(128 + sig, f"{STOP_OUTCOME.get(name, 'stopped')} ({name}); nothing was left behind")

        try:
            status = super().main(argv, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.Exit as e:
            status = e.exit_code
        except SystemExit:  # a command's own status (1: a simulation diverged)
            _forget_interrupts()
            raise
        except click.ClickException as e:  # usage errors (and _Fail): one line, exit 2
            if isinstance(e, _Fail):
                e.show()
                _exit(2)
            sub = e.ctx.command_path.partition(" ")[2] if getattr(e, "ctx", None) else ""  # (prog name aside)
            fail(2, f"error: {e.format_message()} (formflight {sub + ' ' if sub else ''}--help)")
        except (click.exceptions.Abort, KeyboardInterrupt):
            fail(130, "interrupted (SIGINT); nothing was left behind")
        except Terminated as t:
            fail(128 + t.signum, f"{t.outcome} ({t}); nothing was left behind")
        except EnvironmentFailure as e:
            stopped()
            if debug:
                raise
            fail(3, f"error: {e}")
        except MemoryError:
            stopped()
            if debug:
                raise
            fail(3, "error: out of memory (see the size check: `formflight run --help`, --max-memory)")
        except OSError as e:
            stopped()
            if debug:
                raise
            fail(3, f"error: {e.filename or ''}{': ' if e.filename else ''}{e.strerror or e}")
        except Exception as e:  # a bug: one line, the traceback on request
            stopped()
            if debug:
                raise
            fail(4, f"internal error: {type(e).__name__}: {e} (run with --debug for the traceback, and report it)")
        _exit(status or 0)


def _guard(fn):
    """Turn configuration errors into exit status 2 with a one-line message."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except ConfigError as err:
            raise _Fail(str(err)) from None
        except (FileNotFoundError, PermissionError, IsADirectoryError) as err:
            raise _Fail(f"{err.filename}: {err.strerror}") from None

    return wrapper


def _to_stderr(line: str) -> None:
    click.echo(line, err=True)


def announce_compilation(echo):
    """Report kernel compilations through ``echo``: where the engine runs the JIT kernel only (the
    ahead-of-time one, :mod:`formflight.sim.loader`, compiles nothing and needs no numba)."""
    import contextlib

    from .sim import loader

    k = loader.kernel()
    if k.kind == "aot":
        return contextlib.nullcontext()
    from .core.jit import announce_compilation as announce

    return announce(echo, "; ".join(k.passed_over))


def _overrides(dt: float | None, t_final: float | None, sets: tuple[str, ...]) -> dict:
    from .scenarios.files import parse_value

    out: dict = {}
    if dt is not None:
        out["sim.dt"] = dt
    if t_final is not None:
        out["sim.t_final"] = t_final
    for item in sets:
        if "=" not in item:
            raise ConfigError("--set", item, "key=value, e.g. sim.dt=1e-3 or vehicle.uav.controller.kind=stsm")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


LAW_OPTION = click.option(
    "--law", "law_files", multiple=True, type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="A Python file that registers a law of your own (formflight.register_law), to name in the scenario's "
         "controller.kind or compare (repeatable).")


def _load_laws(paths: tuple[Path, ...]) -> None:
    """Import each file of ``--law`` (each registers its laws); a ConfigError naming the file if one fails."""
    import importlib.util

    from .core.errors import ConfigError

    for k, path in enumerate(paths):
        name = f"formflight_user_law_{k}_{''.join(c if c.isalnum() else '_' for c in path.stem)}"
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise ConfigError("--law", str(path), "a Python source file (.py)")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except ConfigError:
            raise
        except Exception as err:  # the user's file: say which and why, in one line
            del sys.modules[name]
            line = next((ln for ln in str(err).splitlines() if ln.strip()), "")
            raise ConfigError("--law", str(path), "a Python file that runs and registers its law "
                              f"({type(err).__name__}: {line[:200]})") from None


def _require(module: str, extra: str, what: str, instead: str = "") -> None:
    """Stop with exit status 2, before anything runs, where an optional dependency is missing."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise _Fail(f"{what} need {module}, which is not installed: pip install 'formflight[{extra}]'"
                    + (f", or {instead}" if instead else ""))


def _set_formats(formats: tuple[str, ...]) -> None:
    from .analysis import figures

    if formats:
        figures.FORMATS[:] = list(dict.fromkeys(formats))


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]},
             epilog="Exit status: 0 success; 1 a simulation diverged (outputs written); 2 bad input or usage; "
                    "3 the environment failed (disk full, out of memory, permission); 4 internal error; "
                    "129 hung up; 130 interrupted; 143 terminated.")
@click.version_option(package_name="formflight")
@click.option("--debug", is_flag=True, help=f"Show the traceback of a failure (or set {DEBUG_ENV}=1).")
def main(debug: bool) -> None:
    """Quadrotor trajectory tracking and formation flight with sliding-mode control (Dou et al. 2025)."""


@main.command("list")
@_guard
def list_cmd() -> None:
    """List the shipped scenarios."""
    from .scenarios.files import load, shipped

    for name in sorted(shipped()):
        click.echo(f"{name:26s} {load(name).description}")


@main.command()
@click.argument("scenario")
@click.option("--dt", type=float, help="Override sim.dt (s).")
@click.option("--t-final", type=float, help="Override sim.t_final (s).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override any key (repeatable).")
@LAW_OPTION
@_guard
def show(scenario: str, dt: float | None, t_final: float | None, sets: tuple[str, ...],
         law_files: tuple[Path, ...]) -> None:
    """Print the resolved configuration of SCENARIO (a shipped name or a .toml path) as JSON."""
    from .scenarios.files import load
    from .sim.engine import resolved_config

    _load_laws(law_files)
    sf = load(scenario, _overrides(dt, t_final, sets))
    cfg = {"name": sf.name, "description": sf.description, "source": sf.source, "compare": sf.compare,
           "baseline_rule": sf.baseline_rule, "analysis": sf.analysis, "scenario": resolved_config(sf.scenario)}
    click.echo(json.dumps(cfg, indent=2))


class RunProgress:
    """One bar over a whole run: the simulation, then the metrics, time series and figures.

    Shown on standard error, and only when that is a terminal and the run is expected to take
    longer than :data:`PROGRESS_MIN_SECONDS`; each part gets the share of the bar its expected
    time has. Reports may come from several threads (the variants of a comparison).
    """

    def __init__(self, label: str, simulation_s: float, outputs_s: float) -> None:
        import threading

        total = simulation_s + outputs_s
        self.share = simulation_s / total if total > 0 else 1.0
        self.shown = total >= PROGRESS_MIN_SECONDS and sys.stderr.isatty()
        self._bar = (click.progressbar(length=1000, label=label, file=sys.stderr, item_show_func=lambda s: s)
                     if self.shown else None)
        self._at = 0
        self._lock = threading.Lock()

    def __enter__(self) -> RunProgress:
        if self._bar is not None:
            self._bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def simulation(self, fraction: float) -> None:
        self._to(self.share * fraction, "simulation")

    def outputs(self, stage: str, fraction: float) -> None:
        self._to(self.share + (1 - self.share) * fraction, stage)

    def _to(self, fraction: float, stage: str) -> None:
        with self._lock:
            k = min(1000, int(1000 * fraction))
            if self._bar is not None and k >= self._at:
                self._bar.update(k - self._at, stage)
                self._at = k


@main.command()
@click.argument("scenario")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option("--dt", type=float, help="Override sim.dt (s).")
@click.option("--t-final", type=float, help="Override sim.t_final (s).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override any key (repeatable).")
@click.option("--rule", type=click.Choice(["equal-gains", "equal-peak", "equal-rms"]),
              help="Baseline-gain rule for a comparison (default: the file's).")
@click.option("--no-figures", is_flag=True, help="Skip the figures (scripted use).")
@click.option("--figure-format", "figure_formats", multiple=True, type=click.Choice(["png", "svg", "pdf"]),
              help="Figure formats (repeatable; default png; svg or pdf for print, about twice the time).")
@click.option("--mat", is_flag=True, help="Also write MATLAB .mat time series.")
@click.option("--format", "fmt", type=click.Choice(["parquet", "csv", "npz"]), default="parquet", show_default=True,
              help="Time-series format (parquet needs pyarrow; without it, npz).")
@click.option("--export-every", type=click.IntRange(min=1), default=1, show_default=True,
              help="Keep every N-th recorded sample in the time-series files (metrics use them all).")
@click.option("--force", is_flag=True, help="Replace an existing OUT whole (never merged; without it, a non-empty OUT "
              "is refused).")
@click.option("--max-memory", metavar="SIZE", help="The largest recording a run may allocate, e.g. 8G (default: half "
              "this machine's memory; or FORMFLIGHT_MAX_MEMORY).")
@LAW_OPTION
@_guard
def run(scenario: str, out: Path, dt, t_final, sets, rule, no_figures: bool, figure_formats, mat: bool,
        fmt: str, export_every: int, force: bool, max_memory: str | None, law_files: tuple[Path, ...]) -> None:
    """Run SCENARIO and write metrics.json, time series, tables and figures into OUT, whole or not at all."""
    _load_laws(law_files)
    if not no_figures:
        _require("matplotlib", "plot", "figures", "pass --no-figures")
    if mat:
        _require("scipy", "mat", "MATLAB files (--mat)")
    _set_formats(figure_formats)
    from .scenarios.files import load
    from .sim import engine
    from .study.experiment import run_study
    from .study.outputs import output_target, write_run

    if max_memory is not None:
        os.environ[engine.MAX_MEMORY_ENV] = str(engine.parse_size(max_memory, "--max-memory"))
    sf = load(scenario, _overrides(dt, t_final, sets))
    if mat:  # the vehicles' .mat field names, before the run
        from .sim.result import matlab_names

        matlab_names([v.name for v in sf.scenario.vehicles])
    runs = max(1, len(sf.compare))
    engine.check_size(runs, len(sf.scenario.vehicles), sf.scenario.sim)  # the variants run at once
    with output_target(out, force) as target:
        n = sf.scenario.sim.n_steps * len(sf.scenario.vehicles) * runs
        bar = RunProgress(sf.name, n / SIMULATION_RATE, n / OUTPUT_RATE + (0 if no_figures else FIGURES_SECONDS))
        t0 = time.perf_counter()
        with bar, announce_compilation(_to_stderr):
            study = run_study(sf, rule, progress=bar.simulation if bar.shown else None)
            write_run(study, sf, target, figures=not no_figures, mat=mat, fmt=fmt, export_every=export_every,
                      force=force, progress=bar.outputs if bar.shown else None)
    n_files = sum(1 for f in target.rglob("*") if f.is_file())
    bad = [r for r in study.results.values() if not r.ok]
    click.echo(f"{sf.name}: {len(study.results)} run(s) in {time.perf_counter() - t0:.2f} s, "
               f"dt = {sf.scenario.sim.dt:g} s ({sf.scenario.sim.integrator.value}); {n_files} files in {out}")
    for label, r in study.results.items():
        if not r.ok:
            click.echo(f"  {label}: {r.message}", err=True)
    _report_separation(target / "metrics.json")
    if bad:
        sys.exit(1)


def _report_separation(metrics: Path) -> None:
    """A line on standard error for each run in which two vehicles came closer than the safety distance."""
    import json

    try:
        runs = json.loads(metrics.read_text())["runs"]
    except (OSError, ValueError, KeyError):
        return
    for r in runs:
        sep = (r.get("formation") or {}).get("separation") or {}
        if sep.get("breach_at_s") is not None:
            a, b = sep["breach_pair"]
            click.echo(f"  {r['label']}: {a} and {b} came closer than the safety distance "
                       f"({sep['safety_distance_m']:g} m) at t = {sep['breach_at_s']:g} s; closest approach "
                       f"{sep['closest_m']:.3g} m at t = {sep['closest_at_s']:g} s ({' and '.join(sep['closest_pair'])})",
                       err=True)


@main.command()
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option("--sensitivity/--no-sensitivity", default=True, show_default=True,
              help="Also sweep the step and the command-filter bandwidth.")
@click.option("--figure-format", "figure_formats", multiple=True, type=click.Choice(["png", "svg", "pdf"]),
              help="Figure formats (repeatable; default png; svg or pdf for print, about twice the time).")
@click.option("--force", is_flag=True, help="Replace an existing OUT whole (without it, a non-empty OUT is refused).")
@_guard
def reproduce(out: Path, sensitivity: bool, figure_formats, force: bool) -> None:
    """Reproduce both experiments: figures, Tables 2-5, REPORT.md and claims.json in OUT."""
    _require("matplotlib", "plot", "the figures of the reproduction")
    _set_formats(figure_formats)
    from .study.outputs import output_target
    from .study.report import reproduce as do

    t0 = time.perf_counter()
    with output_target(out, force) as target, announce_compilation(_to_stderr):
        claims, diverged = do(target, sensitivity=sensitivity, log=_to_stderr, force=force)
    counts = {k: sum(c["verdict"] == k for c in claims) for k in ("holds", "partly", "fails", "untestable")}
    click.echo(f"reproduced in {time.perf_counter() - t0:.1f} s: {counts['holds']} claims hold, "
               f"{counts['partly']} partly, {counts['fails']} fail, {counts['untestable']} untestable; report in "
               f"{out / 'REPORT.md'}")
    if diverged:
        sys.exit(1)


@main.command()
@click.argument("scenario")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option("--factor", "factors", multiple=True, help="A factor to vary (repeatable; default all: "
              "formflight.study.robustness.FACTORS).")
@click.option("--law", "laws", multiple=True, help="A law to fly (repeatable; default nststsm, stsm, fntsm, pd, "
              "geometric).")
@click.option("--levels", type=click.IntRange(min=1, max=10), help="The first N levels of each factor's grid "
              "(default all ten).")
@click.option("--bound", type=click.FloatRange(min=0, min_open=True), default=0.1, show_default=True,
              help="The steady maximum position error (m) within which a run succeeds.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override any key of the scenario first.")
@click.option("--no-figures", is_flag=True, help="Skip the figures.")
@click.option("--force", is_flag=True, help="Replace an existing OUT whole.")
@_guard
def robustness(scenario: str, out: Path, factors, laws, levels, bound: float, sets, no_figures: bool,
               force: bool) -> None:
    """How each law holds up on SCENARIO (one vehicle): one factor at a time over its grid, every law;
    rows, tables, survival and figures into OUT, whole or not at all."""
    if not no_figures:
        _require("matplotlib", "plot", "figures", "pass --no-figures")
    from .scenarios.files import load
    from .study.outputs import output_target
    from .study.robustness import run_robustness, write_robustness

    sf = load(scenario, _overrides(None, None, sets))
    with output_target(out, force) as target:
        t0 = time.perf_counter()
        with announce_compilation(_to_stderr):
            rows = run_robustness(sf, factors or None, laws or None, levels, bound)
        write_robustness(rows, sf, target, figures=not no_figures, force=force, bound=bound)
    ok = sum(r.success for r in rows)
    click.echo(f"{sf.name}: {len(rows)} runs in {time.perf_counter() - t0:.1f} s, {ok} within {bound:g} m; "
               f"survival in {out / 'survival.md'}")


@main.command()
@click.argument("scenario")
@click.option("--runs", type=click.IntRange(min=1), required=True, help="Runs of the sweep.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of every draw.")
@click.option("--vary", "varies", multiple=True, metavar="KEY=DISTRIBUTION",
              help="A key and its distribution: uniform(LO,HI), normal(MU,SIGMA), loguniform(LO,HI) or choice(A,B,...) "
                   "(repeatable).")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Output folder (the same command again continues an interrupted sweep there).")
@click.option("--law", help="One law of the scenario's compare list (default: the scenario's own controller).")
@click.option("--bound", type=click.FloatRange(min=0, min_open=True), default=0.1, show_default=True,
              help="A run succeeds when it does not diverge and every vehicle's steady maximum error is within this (m).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override any key of the scenario first.")
@click.option("--scheduler", help="A Dask scheduler's address (dask.distributed), e.g. tcp://10.0.0.5:8786.")
@click.option("--workers", type=click.IntRange(min=1), help="A Dask LocalCluster of N worker processes.")
@_guard
def sweep(scenario: str, runs: int, seed: int, varies, out: Path, law: str | None, bound: float, sets,
          scheduler: str | None, workers: int | None) -> None:
    """Monte-Carlo sweep of SCENARIO: each run's keys drawn from the --vary distributions (seeded per run), a row
    of metrics per run (rows.parquet), a summary (summary.md, summary.json) and the distributions' plots."""
    from .study.sweep import SweepSpec, parse_vary, run_sweep

    if scheduler and workers:
        raise ConfigError("--workers", workers, "either --scheduler or --workers, not both")
    over = _overrides(None, None, sets)
    spec = SweepSpec(scenario, runs, seed, tuple(parse_vary(v) for v in varies), law, bound, tuple(over.items()))
    tty = sys.stderr.isatty()

    def progress(done: int, total: int, elapsed: float) -> None:
        if tty:
            left = elapsed / max(done, 1) * (total - done)
            click.echo(f"\rsweep: {done:,}/{total:,} runs, {elapsed:.0f} s, about {left:.0f} s left  ", err=True,
                       nl=False)

    t0 = time.perf_counter()
    summary = run_sweep(spec, out, scheduler=scheduler, workers=workers, progress=progress)
    if tty:
        click.echo("", err=True)
    click.echo(f"{scenario}: {summary['runs']:,} runs in {time.perf_counter() - t0:.1f} s, {summary['succeeded']:,} "
               f"succeeded ({summary['success_rate']:.1%}); {out / 'summary.md'}")


@main.command()
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path),
              help="The animation: .gif (default RUN_DIR/animation.gif) or .mp4 (needs ffmpeg).")
@click.option("--run", "label", help="Which run of a comparison (a time series' name; default the first).")
@click.option("--fps", type=click.IntRange(1, 60), default=20, show_default=True, help="Frames per second.")
@click.option("--seconds", type=click.FloatRange(min=0, min_open=True),
              help="Length of the animation (default the run's, up to 20 s).")
@click.option("--trail", type=click.FloatRange(min=0), default=2.0, show_default=True,
              help="Seconds of past path shown behind each vehicle.")
@_guard
def animate(run_dir: Path, out: Path | None, label: str | None, fps: int, seconds: float | None, trail: float) -> None:
    """Write an animation of the vehicles of RUN_DIR (a folder of formflight run) in motion: a top view with
    the formation's links and a 3-D view, the time and the largest formation error shown."""
    _require("matplotlib", "plot", "the animation")
    from .study.animation import animate as draw

    t0 = time.perf_counter()
    path = draw(run_dir, out, label, fps=fps, seconds=seconds, trail=trail)
    click.echo(f"{path} written in {time.perf_counter() - t0:.1f} s")


@main.command()
@click.option("--jit/--no-jit", "also_jit", default=False, show_default=True,
              help="Also compile numba's just-in-time kernel into its cache (the fallback, and what the tests use).")
@click.option("--rebuild", is_flag=True, help="Build the ahead-of-time kernel even where a valid one exists.")
@_guard
def warmup(also_jit: bool, rebuild: bool) -> None:
    """Build the compiled kernel now (once per install or update, 10-40 s), so that runs start at once.

    The kernel is compiled ahead of time into an extension module (see formflight.sim.loader); where
    that build fails (e.g. no C compiler), numba's just-in-time kernel is compiled into its cache.
    """
    import subprocess

    from . import build
    from .scenarios import files as scenario_file
    from .sim import engine, loader

    t0 = time.perf_counter()
    os.environ[loader.ENV_CHOICE] = "auto"
    k = loader.kernel()
    if k.kind != "aot" or rebuild:
        try:
            path = build.build(fill_jit_cache=True)
            click.echo(f"ahead-of-time kernel built in {time.perf_counter() - t0:.1f} s: {path}")
        except build.Unavailable as err:
            click.echo(f"formflight: {err}", err=True)
            also_jit = True
        except (RuntimeError, OSError, subprocess.SubprocessError) as err:
            click.echo(f"formflight: the ahead-of-time kernel was not built, runs use numba's JIT: {err}", err=True)
            also_jit = True
        k = loader.kernel()
    else:
        click.echo(f"ahead-of-time kernel up to date: {k.origin}")
    if also_jit:
        t1 = time.perf_counter()
        os.environ[loader.ENV_CHOICE] = "jit"
        sf = scenario_file.load("paper-formation", {"sim.t_final": 0.01, "sim.dt": 1e-3})
        # (no announce_compilation here: compiling is what warmup is for, and it reports its time)
        engine.simulate(sf.scenario, threads=1)  # run_one
        engine.simulate_batch([sf.scenario, sf.scenario], threads=2)  # run_range
        circle = scenario_file.load("paper-circle", {"sim.t_final": 0.01}).scenario
        engine.simulate_batch([circle, circle], threads=2, lanes=True)  # run_range_lanes (formflight.sim.lanes)
        build.stepper_outputs(2)  # tracking_step: the step-by-step controller (its first call, then one with h > 0)
        flight = scenario_file.load("crazyflie-circle", {"sim.t_final": 0.01}).scenario
        engine.simulate(flight)  # formflight.sim.flight.fly: the full rigid body (JIT only)
        click.echo(f"just-in-time kernel ready in numba's cache in {time.perf_counter() - t1:.1f} s")
    click.echo(f"runs use the {'ahead-of-time' if k.kind == 'aot' else 'just-in-time'} kernel")


@main.command()
@_guard
def info() -> None:
    """Say which compiled kernel runs use here, where it lies, and why the ahead-of-time one is not used
    where it is not (builds nothing; ``formflight warmup`` does)."""
    import platform

    from .core.version import __version__
    from .sim import loader

    k = loader.kernel()
    click.echo(f"formflight {__version__}, Python {platform.python_version()}")
    if k.kind == "aot":
        m = k.meta
        click.echo(f"kernel: ahead of time, {k.origin} (built {m.get('built_utc')} by numba {m.get('numba')} "
                   f"for {m.get('cpu_name')}, compiled in {m.get('compile_s')} s); numba is not imported")
    else:
        click.echo("kernel: numba's JIT (compiled on first use into numba's cache, then loaded from it)")
        for why in k.passed_over:
            click.echo(f"  ahead-of-time kernel not used: {why}")
        if k.passed_over:
            click.echo("  `formflight warmup` builds it")


if __name__ == "__main__":  # pragma: no cover
    main()
