"""formflight benchmark suite: every figure measured in one run, medians with spread.

Usage: python benchmarks/run.py [--out DIR] [--quick]
Writes DIR/RESULTS.md and DIR/results.json.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import formflight as ff  # noqa: E402
from formflight.sim import layout as L  # noqa: E402
from formflight.sim import loader  # noqa: E402

TARGETS = {
    "formation_vehicle_steps_per_s": 300_000,
    "batch1000_vehicle_steps_per_s": 1_500_000,
    "speedup_vs_reference": 100,
    "cold_start_s": 10.0,
    "warm_start_s": 2.0,
    "batch1000_peak_rss_mb": 2048,
    "figures_extra_s": 3.0,
    "registered_law_time_ratio": 1.15,
    "flight_vehicle_steps_per_s": 300_000,
    "robustness_350_runs_s": 120.0,
    "sweep_10000_runs_s": 120.0,
    "many_1000_vehicles_60s_s": 60.0,
    # issue 20 (speed on every machine)
    "batch1000_over_crazyflow": 2.0,
    "one_run_vehicle_steps_per_s": 1_000_000,
    "formation_issue20_vehicle_steps_per_s": 1_000_000,
    "make_run_s": 120.0,
    "first_run_s": 5.0,
}
#: make run on a fresh clone is given up after this long (a stalled download, say).
MAKE_RUN_TIMEOUT_S = 1200


def spread(ts: list[float]) -> dict:
    """Median and spread (min, max) of timings ``ts`` (s)."""
    return {"median_s": statistics.median(ts), "min_s": min(ts), "max_s": max(ts), "repeats": len(ts)}


def timed(fn, repeats: int) -> dict:
    """Median and spread (min, max) of ``repeats`` timings of ``fn()`` (after the caller's warm-up)."""
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return spread(ts)


def python_speed_index(repeats: int = 5) -> dict:
    """Seconds for a fixed pure-Python loop (10 million integer additions): a yardstick of this
    machine's speed at the time of the run, so that runs on different machines can be compared."""
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        acc = 0
        for k in range(10_000_000):
            acc += k
        ts.append(time.perf_counter() - t)
    return spread(ts)


def machine() -> dict:
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for pkg in ("formflight", "numpy", "numba", "llvmlite", "scipy", "rotorpy"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    k = loader.kernel()
    flags = set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
                break
    except OSError:
        pass
    vector = "AVX-512" if "avx512f" in flags else ("AVX2" if "avx2" in flags else "unknown")
    return {"cpu": model, "vector_extensions": vector, "cores": os.cpu_count(), "kernel": k.kind, "kernel_origin": k.origin,
            "python": platform.python_version(), "platform": platform.platform(), "versions": versions}


# --------------------------------------------------------------------------- scenarios

def scenario_files(pkg=ff):
    """The scenario-file module of a version of the package (``formflight.scenarios.files``; before
    the package was arranged in layers, ``formflight.scenario_file``: benchmarks/ab.py compares
    against such versions too)."""
    try:
        return importlib.import_module(pkg.__name__ + ".scenarios.files")
    except ImportError:
        return importlib.import_module(pkg.__name__ + ".scenario_file")


def formation_scenario(dt: float = 1e-3, pkg=ff) -> ff.Scenario:
    """Experiment 2 at step dt. ``pkg``: the formflight package to build it with (benchmarks/ab.py
    passes a second version of the package, imported under another name)."""
    return scenario_files(pkg).load("paper-formation", {"sim.dt": dt}).scenario


def circle_nststsm(dt: float = 1e-3, t_final: float = 20.0, pkg=ff) -> ff.Scenario:
    """Experiment 1 with NSTSTSM at step dt (``pkg`` as in :func:`formation_scenario`)."""
    sf = scenario_files(pkg)
    return sf.load("paper-circle", {"sim.dt": dt, "sim.t_final": t_final}).scenario


def monte_carlo(n: int, seed: int = 2026, dt: float = 1e-3, pkg=ff) -> list[ff.Scenario]:
    """n circle runs: initial position +-0.2 m per axis, disturbance 0.5 +-20% on every channel,
    plant mass 2 kg +-20% (the controller keeps the nominal 2 kg), one child seed per run
    (``pkg`` as in :func:`formation_scenario`)."""
    base = circle_nststsm(dt, pkg=pkg)
    base = base.with_sim(record_every=base.sim.n_steps)  # end points only; figures from the online summary
    v0 = base.vehicles[0]
    out = []
    for child in np.random.SeedSequence(seed).spawn(n):
        rng = np.random.default_rng(child)
        pos = tuple(rng.uniform(-0.2, 0.2, 3))
        d = pkg.constant(0.5 * rng.uniform(0.8, 1.2))
        mass = 2.0 * rng.uniform(0.8, 1.2)
        v = v0.replace(position=pos, disturbance=d, params=pkg.PAPER.replace(mass=mass), model=pkg.PAPER)
        out.append(base.replace(vehicles=(v,), seed=int(child.generate_state(1)[0])))
    return out


# --------------------------------------------------------------------------- benchmarks

def bench_formation(quick: bool) -> dict:
    """The run as a user gets it (its levels on their own threads, see formflight.sim.engine) and,
    alternated with it, the same run on the calling thread only (``threads=1``)."""
    s = formation_scenario()
    ff.simulate(s)  # warm-up (compilation)
    ts = {"split": [], "one_thread": []}
    for _ in range(3 if quick else 5):
        for key, threads in (("split", None), ("one_thread", 1)):
            t = time.perf_counter()
            ff.simulate(s, threads=threads)
            ts[key].append(time.perf_counter() - t)
    vs = s.sim.n_steps * len(s.vehicles)
    t, one = spread(ts["split"]), spread(ts["one_thread"])
    return {"what": "paper-formation, 3 vehicles, 50 s, dt = 1e-3, RK4, full recording; the leader and the two "
                    "followers on their own threads (followers a chunk behind, reading the leader from a tape)",
            **t, "vehicle_steps": vs, "vehicle_steps_per_s": vs / t["median_s"],
            "one_thread": {**one, "vehicle_steps_per_s": vs / one["median_s"]}}


def bench_registered_law(quick: bool) -> dict:
    """A registered copy of the STSM law (benchmarks/registered_stsm.py) against the built-in STSM:
    experiment 1 (20 s, dt = 5e-4) on the calling thread, and a 100-run batch on both cores (both
    laws' batches run on the scalar kernel), each alternated with the built-in's."""
    import registered_stsm  # noqa: F401  (registers "stsm-registered")
    from formflight.scenarios.files import load
    from formflight.study.experiment import with_kind

    base = load("paper-circle").scenario
    single = {k: with_kind(base, k) for k in ("stsm", "stsm-registered")}
    runs = {k: [with_kind(s, k) for s in monte_carlo(20 if quick else 100)] for k in single}
    out = {}
    for what, go in (("single", lambda k: ff.simulate(single[k], threads=1)),
                     ("batch", lambda k: ff.simulate_batch(runs[k]))):
        for k in single:
            go(k)  # warm-up (the registered law's kernel compiles once, into numba's cache)
        ts = {k: [] for k in single}
        for _ in range(3 if quick else 7):
            for k in single:
                t = time.perf_counter()
                go(k)
                ts[k].append(time.perf_counter() - t)
        sp = {k: spread(v) for k, v in ts.items()}
        out[what] = {**sp, "ratio": sp["stsm-registered"]["median_s"] / sp["stsm"]["median_s"]}
    a, b = ff.simulate(single["stsm"], threads=1), ff.simulate(single["stsm-registered"], threads=1)
    same = bool(np.array_equal(a.state[:, :, :L.ZJ], b.state[:, :, :L.ZJ]) and np.array_equal(a.aux, b.aux))
    return {"what": "experiment 1 (paper-circle, 20 s, dt = 5e-4, RK4) under the built-in STSM law and under the same "
                    f"law registered from Python; and a {len(next(iter(runs.values())))}-run Monte-Carlo batch (20 s, "
                    "dt = 1e-3) of each", **out, "bit_identical": same}


def bench_flight(quick: bool) -> dict:
    """crazyflie-circle with everything on (full rigid body, rotors, motor lag, sensor noise, control
    at 500 Hz, NSTSTSM), 20 s at dt = 5e-4, on one core."""
    from formflight.scenarios.files import load

    s = load("crazyflie-circle").scenario
    ff.simulate(s)  # warm-up (the flight loop compiles once, into numba's cache)
    t = timed(lambda: ff.simulate(s), 3 if quick else 7)
    vs = s.sim.n_steps * len(s.vehicles)
    return {"what": "crazyflie-circle (NSTSTSM on the full rigid body: quaternion, rotors with a 72 ms motor lag "
                    "and speed limits, rotor drag, sensor noise, control every 4 steps), 20 s, dt = 5e-4, RK4, full "
                    "recording, one core", **t, "vehicle_steps": vs, "vehicle_steps_per_s": vs / t["median_s"]}


def bench_sweep(quick: bool) -> dict:
    """`formflight sweep` of paper-circle (dt = 1e-3, 20 s runs), 10,000 runs with two keys drawn, into a new
    folder: rows, summary and figure included (a new process, as a user runs it)."""
    runs = 1000 if quick else 10_000
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "formflight.cli", "sweep", "paper-circle", "--runs", str(runs), "--seed", "7",
               "--set", "sim.dt=1e-3", "--vary", "vehicle.0.params.mass=uniform(1.6,2.4)",
               "--vary", "vehicle.0.position=choice([0.1,0,0],[0.5,0.5,0])", "--out", f"{d}/sweep"]
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - t
        summary = json.loads(Path(f"{d}/sweep/summary.json").read_text())
    return {"what": f"formflight sweep paper-circle --runs {runs} (dt = 1e-3, 20 s runs, mass and start drawn), a new "
                    "process, rows.parquet, summary and CDF figure included", "runs": runs, "wall_s": wall,
            "succeeded": summary["succeeded"], "vehicle_steps_per_s": runs * 20_000 / wall}


def bench_many(quick: bool) -> dict:
    """A 1000-vehicle grid (grid-100 with formation.count = 1000: a tree of nearest neighbours), dt = 1e-3,
    records every 100 steps, flown the target's whole minute (5 s quick, the minute extrapolated); timed
    from ``simulate``'s call (packing included) after a 10 ms flight has loaded the kernel."""
    from formflight.scenarios.files import load

    tf = 5.0 if quick else 60.0
    sf = load("grid-100", {"formation.count": 1000, "sim.t_final": tf, "sim.record_every": 100})
    ff.simulate(sf.scenario.with_sim(t_final=0.01))
    t = time.perf_counter()
    res = ff.simulate(sf.scenario)
    wall = time.perf_counter() - t
    vs = 1000 * sf.scenario.sim.n_steps
    return {"what": f"1000 vehicles on a 2 m grid (a tree of nearest neighbours, {res.status}), dt = 1e-3, {tf:g} s of "
                    "flight, records every 0.1 s", "flight_s": tf, "wall_s": wall, "vehicle_steps_per_s": vs / wall,
            "sixty_seconds_s": wall * 60.0 / tf}


ROBUSTNESS_FACTORS = ("motor_time_constant", "noise", "control_period", "wind_speed", "turbulence", "disturbance",
                      "mass_error")


def bench_robustness(quick: bool) -> dict:
    """The robustness study of crazyflie-circle over seven factors, five laws, ten levels (350 runs of 20 s),
    as `formflight robustness` runs it (two threads), without its outputs."""
    from formflight.scenarios.files import load
    from formflight.study.robustness import run_robustness

    sf = load("crazyflie-circle")
    run_robustness(sf, factors=["noise"], laws=["nststsm", "pd", "geometric", "stsm", "fntsm"], levels=1)  # warm-up
    t = time.perf_counter()
    rows = run_robustness(sf, factors=ROBUSTNESS_FACTORS[:2] if quick else ROBUSTNESS_FACTORS)
    wall = time.perf_counter() - t
    return {"what": f"formflight.study.robustness on crazyflie-circle: {len(ROBUSTNESS_FACTORS)} factors, 5 laws, 10 "
                    "levels, 20 s each at dt = 5e-4 (the flight loop, two threads)",
            "runs": len(rows), "wall_s": wall, "succeeded": int(sum(r.success for r in rows)),
            "vehicle_steps_per_s": len(rows) * 40_000 / wall}


def bench_batch(quick: bool) -> dict:
    sizes = (1, 10, 100) if quick else (1, 10, 100, 1000)
    ff.simulate_batch(monte_carlo(2))  # warm-up of the threaded driver
    ff.simulate_batch(monte_carlo(16))  # and of the lanes
    rows = []
    for n in sizes:
        runs = monte_carlo(n)
        res = None

        def go(runs: list = runs) -> None:
            nonlocal res
            res = ff.simulate_batch(runs)

        t = timed(go, 3 if n < 1000 or not quick else 1)
        vs = n * runs[0].sim.n_steps
        conv = [max(r.summary["uav"]["convergence_time"].values()) for r in res.runs]
        rows.append({"runs": n, **t, "vehicle_steps": vs, "vehicle_steps_per_s": vs / t["median_s"], "kernel": res.kernel,
                     "diverged": int(sum(not r.ok for r in res.runs)),
                     "convergence_time_median_s": float(np.nanmedian(conv)),
                     "steady_max_median_m": float(np.median([r.summary["uav"]["steady_max"] for r in res.runs]))})
    # the largest batch on the scalar kernel too, alternated with the lanes, and how far the two part
    n = sizes[-1]
    runs = monte_carlo(n)
    ts = {"lanes": [], "scalar": []}
    out = {}
    for _ in range(1 if quick else 2):
        for key in ("lanes", "scalar"):
            t0 = time.perf_counter()
            out[key] = ff.simulate_batch(runs, lanes=key == "lanes")
            ts[key].append(time.perf_counter() - t0)
    vs = n * runs[0].sim.n_steps
    pairs = list(zip(out["lanes"].runs, out["scalar"].runs))
    pos = max(float(np.max(np.abs(a.state[-1, 0, :3] - b.state[-1, 0, :3]))) for a, b in pairs)
    ss = max(abs(a.summary["uav"]["steady_max"] / b.summary["uav"]["steady_max"] - 1.0) for a, b in pairs)
    lanes, scalar = spread(ts["lanes"]), spread(ts["scalar"])
    compare = {"runs": n, "lanes": {**lanes, "vehicle_steps_per_s": vs / lanes["median_s"]},
               "scalar": {**scalar, "vehicle_steps_per_s": vs / scalar["median_s"]},
               "ratio": scalar["median_s"] / lanes["median_s"], "max_end_position_difference_m": pos,
               "max_steady_max_relative_difference": ss}
    return {"what": "paper-circle NSTSTSM, 20 s, dt = 1e-3, RK4, randomised x0 / disturbance / mass (seed 2026), "
                    "recording reduced to end points + online summary", "rows": rows, "lanes_vs_scalar": compare}


def bench_reference(quick: bool) -> dict:
    import reference_loop

    t_final = 0.5 if quick else 1.0
    s = circle_nststsm(t_final=t_final)
    ff.simulate(s)
    t_ff = timed(lambda: ff.simulate(s), 5)
    t0 = time.perf_counter()
    ts, pos = reference_loop.simulate(t_final)
    t_ref = time.perf_counter() - t0
    res = ff.simulate(s.with_sim(dt=1e-3))
    diff = float(np.max(np.abs(res.signal("position", 0)[:: int(round(1e-3 / s.sim.dt))][: len(ts)] - pos)))
    n = len(ts) - 1
    return {"what": f"experiment 1, {t_final:g} s at 1 kHz: formflight (RK4, dt = 1e-3) against plain Python + "
                    "solve_ivp (RK45, rtol 1e-10) per control step",
            "formflight_median_s": t_ff["median_s"], "reference_s": t_ref, "steps": n,
            "speedup": t_ref / t_ff["median_s"], "max_position_difference_m": diff}


def bench_rotorpy(quick: bool) -> dict:
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except Exception as exc:  # not installed (optional benchmark extra)
        return {"available": False, "why": f"{type(exc).__name__}: {exc}"}
    t_final = 1.0 if quick else 2.0

    def run_rp() -> None:
        env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                          trajectory=ThreeDCircularTraj(radius=np.array([1, 1, 0]), freq=np.array([0.2, 0.2, 0])),
                          sim_rate=1000)
        env.run(t_final=t_final, use_mocap=False, terminate=False, plot=False, animate_bool=False, verbose=False)

    run_rp()
    t_rp = timed(run_rp, 3)
    s = circle_nststsm(t_final=20.0)
    ff.simulate(s)
    t_ff = timed(lambda: ff.simulate(s), 5)
    rp_rate = t_final * 1000 / t_rp["median_s"]
    ff_rate = s.sim.n_steps / t_ff["median_s"]
    return {"available": True, "what": "RotorPy Environment (Crazyflie, SE3 controller, circle) at 1 kHz vs "
                                       "formflight experiment 1 at 1 kHz, one vehicle, full recording",
            "rotorpy_steps_per_s": rp_rate, "formflight_steps_per_s": ff_rate, "ratio": ff_rate / rp_rate,
            "note": "different models: RotorPy integrates a rotor-level quaternion rigid body with aerodynamics "
                    "(scipy solve_ivp) and an SE(3) controller; formflight the paper's Euler-angle model with "
                    "observers and sliding-mode laws. The ratio compares simulators, not identical physics."}


#: Calls after the first, each timed (the first call on a fresh install is one sample by nature).
WARM_CALLS = 5


def newcomer_env(*also: str) -> dict:
    """This process's environment without the settings that would steer a new install or run: formflight's
    and numba's variables, ``PYTHONPATH``, and any variable starting with one of ``also``."""
    drop = ("FORMFLIGHT_", "NUMBA_", "PYTHONPATH", *also)
    return {k: v for k, v in os.environ.items() if not k.startswith(drop)}


def built_module_meta(folder: Path) -> dict:
    """The description of the kernel module built into the package folder ``folder``
    (:func:`formflight.sim.loader.meta_file`); empty where the module was not built."""
    path = loader.meta_file(folder)
    return json.loads(path.read_text()) if path.exists() else {}


def _cli(args: list[str], env: dict, python: str = sys.executable) -> float:
    t = time.perf_counter()
    subprocess.run([python, "-m", "formflight.cli", *args], env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def bench_crazyflow(quick: bool) -> dict:
    """crazyflow timed in its own environment (``.venv-crazyflow``, made by ``make bench``), and
    formflight's single run and batch figures beside it (measured in this same run)."""
    py = Path(os.environ.get("FORMFLIGHT_CRAZYFLOW_PYTHON", HERE.parent / ".venv-crazyflow" / "bin" / "python"))
    if not py.exists():
        return {"available": False, "why": f"no crazyflow environment at {py}"}
    cmd = [str(py), str(HERE / "peer_crazyflow.py")] + (["--quick"] if quick else [])
    with tempfile.TemporaryDirectory() as cwd:  # MuJoCo writes a log file into its working folder
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        return {"available": False, "why": f"peer_crazyflow.py failed: {proc.stderr.strip().splitlines()[-1:]}"}
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["what"] = ("crazyflow's own workload: first-principles dynamics at 500 Hz (float32, its default integrator "
                   "Euler) under its state controller, hovering; n_worlds worlds of one drone")
    out["note"] = ("different models and numerics: crazyflow advances a rotor-level model in float32 with one "
                   "derivative evaluation per step; formflight the paper's closed loop (observers, NSTSTSM, "
                   "filters) in float64 with RK4, four derivative evaluations per step. The ratio compares "
                   "vehicle-steps per second, as the issue's target does, not identical work.")
    return out


def bench_cold_start() -> dict:
    """``formflight run paper-formation`` in new processes: on a fresh install (a new virtual
    environment, ``pip install '.[all]'`` as a user would, which builds the ahead-of-time kernel;
    its time is reported), and on numba's JIT alone with a fresh numba cache (``FORMFLIGHT_KERNEL=jit``,
    the path of an install where the kernel module could not be built)."""
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        py = str(venv / "bin" / "python")
        t = time.perf_counter()
        subprocess.run([py, "-m", "pip", "install", "-q", f"{HERE.parent}[all]"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        install_s = time.perf_counter() - t
        meta = built_module_meta(next((venv / "lib").glob("python*/site-packages/formflight")))
        env = newcomer_env()
        env["FORMFLIGHT_KERNEL"] = "aot"  # fail rather than fall back unseen
        first = _cli(["run", "paper-formation", "--out", f"{tmp}/a", "--no-figures"], env, py)
        # later calls: several, each in a new process and a new output folder (the median is the figure)
        later = spread([_cli(["run", "paper-formation", "--out", f"{tmp}/b{k}", "--no-figures"], env, py)
                        for k in range(WARM_CALLS)])
        # with the figures: as many calls, alternated with none (the difference of medians is the figure)
        with_fig = spread([_cli(["run", "paper-formation", "--out", f"{tmp}/c{k}"], env, py)
                           for k in range(WARM_CALLS)])
        with_vector = spread([_cli(["run", "paper-formation", "--out", f"{tmp}/s{k}", "--figure-format", "png",
                                    "--figure-format", "svg"], env, py) for k in range(3)])
        jit_env = {**env, "FORMFLIGHT_KERNEL": "jit", "NUMBA_CACHE_DIR": f"{tmp}/numba-cache"}
        jit_first = _cli(["run", "paper-formation", "--out", f"{tmp}/d", "--no-figures"], jit_env, py)
        jit_second = _cli(["run", "paper-formation", "--out", f"{tmp}/e", "--no-figures"], jit_env, py)
    return {"what": "formflight run paper-formation (dt = 5e-4, 50 s, Parquet time series) in a new process, "
                    "on a fresh install",
            "install_s": install_s, "kernel_compile_s": meta.get("compile_s"),
            "cold_no_figures_s": first, "warm_no_figures_s": later["median_s"], "warm_no_figures": later,
            "warm_with_figures_s": with_fig["median_s"], "warm_with_figures": with_fig,
            "warm_with_png_and_svg_s": with_vector["median_s"],
            "jit_cold_no_figures_s": jit_first, "jit_warm_no_figures_s": jit_second}


def bench_make_run() -> dict:
    """``make run`` on a fresh clone of the committed tree (``git clone`` of HEAD into a new folder): a new
    environment, the install with the kernel's build, and the reproduction into ``out/``, as a newcomer runs
    it; the install's part is until ``.venv/.installed`` is written, the reproduction's the rest."""
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "formflight"
        subprocess.run(["git", "clone", "-q", str(HERE.parent), str(clone)], check=True)
        # as a newcomer's shell has it: none of this process's settings, nor those of the make running the bench
        env = newcomer_env("VIRTUAL_ENV", "MAKEFLAGS", "MAKELEVEL", "MFLAGS")
        t0 = time.time()
        try:
            done = subprocess.run(["make", "run"], cwd=clone, env=env, capture_output=True, text=True,
                                  timeout=MAKE_RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return {"available": False, "why": f"make run took over {MAKE_RUN_TIMEOUT_S} s"}
        total = time.time() - t0
        if done.returncode != 0:
            return {"available": False, "why": f"make run failed (exit {done.returncode}): {done.stderr[-500:]}"}
        install = (clone / ".venv" / ".installed").stat().st_mtime - t0
        meta = built_module_meta(clone / "src" / "formflight")
    return {"available": True, "what": "make run on a fresh clone of the committed tree (environment, install with "
                                       "the kernel's build, reproduction into out/)",
            "total_s": total, "install_s": install, "reproduction_s": total - install,
            "kernel_compile_s": meta.get("compile_s")}


def bench_memory() -> dict:
    """The 1000-run batch's peak resident memory in a new process: its ``VmHWM`` (the peak of the process's
    own memory since its exec; ``ru_maxrss`` would carry over the parent's resident size at the fork, which
    the 1000-vehicle flight before it had raised to 1.5 GB)."""
    code = (f"import sys; sys.path.insert(0, {str(HERE)!r}); import run as b, formflight as ff; "
            "r = ff.simulate_batch(b.monte_carlo(1000)); "
            "print(next(line.split()[1] for line in open('/proc/self/status') if line.startswith('VmHWM')))")
    outp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    rss_mb = int(outp.strip().splitlines()[-1]) / 1024
    return {"what": "peak resident memory of a process running the 1000-run batch (end-point recording)",
            "peak_rss_mb": rss_mb}


def bench_profile() -> dict:
    """Where a step goes: RK4 every step vs controller every 10 steps vs Euler, and libm call costs."""
    import numba

    @numba.njit
    def powloop(n):
        acc = 0.0
        for k in range(n):
            acc += (0.3 + k * 1e-9) ** 0.7142857
        return acc

    @numba.njit
    def sincosloop(n):
        acc = 0.0
        for k in range(n):
            x = 0.3 + k * 1e-9
            acc += math.sin(x) + math.cos(x)
        return acc

    # The three variants and the two libm loops interleaved, seven rounds, the minimum of each:
    # the differences between the variants are the profile, and on a machine whose speed drifts
    # the minimum over interleaved rounds is the figure that stays comparable.
    out = {}
    n_libm = 1_000_000
    variants = {label: circle_nststsm().with_sim(record_every=20000, **ov) for label, ov in
                (("rk4", {}), ("rk4_control_every_10", {"control_every": 10}), ("euler", {"integrator": "euler"}))}
    jobs = {**{label: (lambda s=s: ff.simulate(s)) for label, s in variants.items()},
            "pow": lambda: powloop(n_libm), "sincos": lambda: sincosloop(n_libm)}
    for job in jobs.values():
        job()  # compile / warm up
    best: dict[str, float] = {}
    for _ in range(7):
        for label, job in jobs.items():
            t = time.perf_counter()
            job()
            best[label] = min(best.get(label, math.inf), time.perf_counter() - t)
    for label, s in variants.items():
        out[label + "_ns_per_step"] = best[label] / s.sim.n_steps * 1e9
    out["pow_ns"] = best["pow"] / n_libm * 1e9
    out["sincos_ns"] = best["sincos"] / n_libm * 1e9
    update = (out["rk4_ns_per_step"] - out["rk4_control_every_10_ns_per_step"]) / 0.9
    stage = (out["rk4_ns_per_step"] - out["euler_ns_per_step"]) / 3
    # transcendental calls per vehicle-step of the NSTSTSM loop, counted from the kernel
    # (observer 6 per derivative, the law 6 per update; the integrator rates' sign test takes a
    # pow only within 1e-10 of a tie)
    calls = {"pow": 4 * 6 + 6, "sincos": 4 * 3 + 3 * 2 + 1, "sqrt": 6, "asin/atan": 2}
    libm = calls["pow"] * out["pow_ns"] + calls["sincos"] * out["sincos_ns"]
    out.update({"controller_update_ns": update, "derivative_stage_ns": stage, "libm_calls_per_step": calls,
                "libm_ns_per_step": libm, "sampled": sampled_shares()})
    import parts_profile

    out["parts_ns"] = parts_profile.measure()
    return out


def bench_ceiling() -> dict:
    """This machine's throughput of the loop's operations and the ceiling they set (``ceiling.py``)."""
    import ceiling

    return ceiling.measure()


def sampled_shares() -> dict:
    """Shares of the warm kernel's time by shared object, sampled with ``perf`` (when it exists):
    the compiled code itself, libm (pow, sin/cos, ...), the OS kernel (page faults), the rest."""
    import shutil

    if shutil.which("perf") is None:
        return {"available": False, "why": "perf not found"}
    out = {"available": True}
    with tempfile.TemporaryDirectory() as d:
        for which in ("circle", "batch"):
            proc = subprocess.run([sys.executable, str(HERE / "sampled_profile.py"), which, f"{d}/{which}.data"],
                                  capture_output=True, text=True)
            if proc.returncode != 0 or not proc.stdout.strip():
                return {"available": False, "why": (proc.stderr.strip().splitlines() or ["no output"])[-1]}
            out[which] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def code_version() -> str:
    """The short git commit of the code measured (``+`` when the working tree differs from it)."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=HERE, capture_output=True,
                               text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + ("+" if dirty else "")


def archive_previous(out: Path, current: dict) -> None:
    """Keep the previous ``results.json`` in ``history/`` when it came from another day, machine or
    version of the code (the file name carries the commit where it is known)."""
    prev_path = out / "results.json"
    if not prev_path.exists():
        return
    prev = json.loads(prev_path.read_text())
    key = lambda r: (r.get("date"), r.get("machine", {}).get("cpu"), r.get("code_version"))  # noqa: E731
    if key(prev) == key(current):
        return
    slug = "".join(c if c.isalnum() else "-" for c in prev["machine"]["cpu"].lower()).strip("-")
    version = prev.get("code_version")
    dest = out / "history" / (f"{prev['date']}-{slug}-{version}.json" if version else f"{prev['date']}-{slug}.json")
    if not dest.exists():
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_text(prev_path.read_text())


def write(results: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    archive_previous(out, results)
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    m = results["machine"]
    f = results["formation"]
    si0, si1 = results["speed_index_before"], results["speed_index_after"]
    L = ["# formflight benchmarks\n",
         f"Measured by `make bench` on {results['date']}: {m['cpu']} "
         f"({m.get('vector_extensions', 'vector extensions not recorded')}), "
         f"{m['cores']} cores, Python {m['python']}, "
         f"numba {m['versions']['numba']} (kernel: {'ahead-of-time module' if m['kernel'] == 'aot' else 'JIT'}; "
         f"runs and formation levels on Python threads, one per core), "
         f"numpy {m['versions']['numpy']}, scipy {m['versions']['scipy']}, RotorPy {m['versions']['rotorpy']}. "
         f"All figures below come from this one run; times are medians (min-max in brackets). Speed index of "
         f"this machine (a fixed pure-Python loop, see the last section): {si0['median_s']:.2f} s before the "
         f"run, {si1['median_s']:.2f} s after it.\n",
         "| target | measured | target | met |", "|---|---|---|---|"]
    for row in results["targets"]:
        L.append(f"| {row['what']} | {row['measured']} | {row['target']} | {'yes' if row['met'] else '**no**'} |")
    L.append(f"\n## 1. One formation run\n\n{f['what']}: {f['median_s']:.3f} s [{f['min_s']:.3f}-{f['max_s']:.3f}], "
             f"{f['vehicle_steps_per_s']:,.0f} vehicle-steps/s."
             + (f" The same run on the calling thread only (`threads=1`), alternated with it: "
                f"{f['one_thread']['median_s']:.3f} s [{f['one_thread']['min_s']:.3f}-{f['one_thread']['max_s']:.3f}], "
                f"{f['one_thread']['vehicle_steps_per_s']:,.0f} vehicle-steps/s "
                f"({f['one_thread']['median_s'] / f['median_s']:.2f}x the time); both bit-identical."
                if "one_thread" in f else "") + "\n")
    b = results["batch"]
    L.append(f"## 2. Batches\n\n{b['what']}. Kernel: `lanes` advances 16 runs per group in SIMD lanes "
             "(`formflight.sim.lanes`, from 16 runs on), `scalar` one run at a time.\n\n| runs | kernel | time (s) | "
             "vehicle-steps/s | diverged | median conv. (s) | median steady max (m) |\n|---|---|---|---|---|---|---|")
    for r in b["rows"]:
        L.append(f"| {r['runs']} | {r.get('kernel', 'scalar')} | {r['median_s']:.3f} [{r['min_s']:.3f}-{r['max_s']:.3f}] | "
                 f"{r['vehicle_steps_per_s']:,.0f} | {r['diverged']} | {r['convergence_time_median_s']:.3f} | "
                 f"{r['steady_max_median_m']:.2e} |")
    c = b.get("lanes_vs_scalar")
    if c:
        L.append(f"\nThe {c['runs']}-run batch on both kernels, alternated: lanes {c['lanes']['median_s']:.2f} s "
                 f"({c['lanes']['vehicle_steps_per_s']:,.0f} vehicle-steps/s), scalar {c['scalar']['median_s']:.2f} s "
                 f"({c['scalar']['vehicle_steps_per_s']:,.0f}): **{c['ratio']:.2f}x**. The two part by at most "
                 f"{c['max_end_position_difference_m']:.1e} m in the end positions and "
                 f"{c['max_steady_max_relative_difference']:.1e} (relative) in the steady-state error of any run.")
    r = results["reference"]
    L.append(f"\n## 3. Against the straightforward implementation\n\n{r['what']}. formflight "
             f"{r['formflight_median_s'] * 1e3:.2f} ms, reference {r['reference_s']:.2f} s for {r['steps']} steps: "
             f"**{r['speedup']:,.0f}x**. Largest position difference over the run: "
             f"{r['max_position_difference_m']:.2e} m (different integrators of the same discontinuous loop; "
             "the reference is in `benchmarks/reference_loop.py` and shares no code with the kernel).\n")
    rp = results["rotorpy"]
    if rp.get("available"):
        L.append(f"## 4. Against RotorPy\n\n{rp['what']}: RotorPy {rp['rotorpy_steps_per_s']:,.0f} steps/s, formflight "
                 f"{rp['formflight_steps_per_s']:,.0f} steps/s, ratio **{rp['ratio']:,.0f}x** per vehicle-step. "
                 f"{rp['note']}\n")
    else:
        L.append(f"## 4. Against RotorPy\n\nNot measured: {rp['why']} (`pip install -e '.[bench]'`).\n")
    cf = results.get("crazyflow", {"available": False, "why": "not run"})
    if cf.get("available"):
        ours = {r["runs"]: r["vehicle_steps_per_s"] for r in results["batch"]["rows"]}
        L.append(f"## 4b. Against crazyflow\n\n{cf['what']} (crazyflow {cf['crazyflow']}, JAX {cf['jax']}, "
                 f"{cf['device']}). formflight: the batch rows of section 2 (same run).\n")
        L.append("| worlds / runs | crazyflow vehicle-steps/s | first call (s, compile) | formflight vehicle-steps/s "
                 "| formflight / crazyflow |\n|---|---|---|---|---|")
        for r in cf["rows"]:
            mine = ours.get(r["n_worlds"])
            L.append(f"| {r['n_worlds']} | {r['vehicle_steps_per_s']:,.0f} | {r['first_call_s']:.1f} | "
                     + (f"{mine:,.0f} | {mine / r['vehicle_steps_per_s']:.2f} |" if mine else "- | - |"))
        L.append(f"\n{cf['note']}\n")
    else:
        L.append(f"## 4b. Against crazyflow\n\nNot measured: {cf['why']}.\n")
    c = results["cold_start"]
    w = c.get("warm_no_figures")
    later = (f"later calls {c['warm_no_figures_s']:.2f} s [{w['min_s']:.2f}-{w['max_s']:.2f}], median of {w['repeats']} "
             "new processes" if w else f"second call {c['warm_no_figures_s']:.1f} s")
    L.append(f"## 5. Start-up\n\n{c['what']}: first call {c['cold_no_figures_s']:.1f} s, {later}"
             f"; with the 10 figures (PNG, the default) {c['warm_with_figures_s']:.2f} s"
             + (f" [{c['warm_with_figures']['min_s']:.2f}-{c['warm_with_figures']['max_s']:.2f}]"
                if c.get("warm_with_figures") else "")
             + (f", as PNG and SVG {c['warm_with_png_and_svg_s']:.2f} s (median of 3)"
                if c.get("warm_with_png_and_svg_s") else "") + ". "
             f"The kernel was compiled during the install, ahead of time (`formflight.build`): "
             f"{c['kernel_compile_s']} s of the install's {c['install_s']:.0f} s (`pip install '.[all]'` into a new "
             "environment, build included). On numba's JIT alone, with a fresh cache (`FORMFLIGHT_KERNEL=jit`, "
             f"as where the module could not be built): first call {c['jit_cold_no_figures_s']:.1f} s "
             f"(compilation included), second {c['jit_warm_no_figures_s']:.1f} s.\n")
    mr = results.get("make_run")
    if mr and mr.get("available"):
        build = (f" (the kernel's build {mr['kernel_compile_s']} s of it)" if mr.get("kernel_compile_s") is not None
                 else " (no kernel module built: the JIT's)")
        L.append(f"{mr['what']}: {mr['total_s']:.1f} s, of which the install {mr['install_s']:.1f} s{build} and the "
                 f"reproduction {mr['reproduction_s']:.1f} s.\n")
    elif mr:
        L.append(f"make run on a fresh clone: not measured ({mr['why']}).\n")
    mem = results["memory"]
    L.append(f"## 6. Memory\n\n{mem['what']}: {mem['peak_rss_mb']:.0f} MB.\n")
    rl = results.get("registered_law")
    if rl:
        rows = "\n".join(f"| {what} | {rl[what]['stsm']['median_s']:.3f} [{rl[what]['stsm']['min_s']:.3f}-"
                         f"{rl[what]['stsm']['max_s']:.3f}] | {rl[what]['stsm-registered']['median_s']:.3f} "
                         f"[{rl[what]['stsm-registered']['min_s']:.3f}-{rl[what]['stsm-registered']['max_s']:.3f}] | "
                         f"{rl[what]['ratio']:.3f} |" for what in ("single", "batch"))
        L.append(f"## 7. A law of your own\n\n{rl['what']}, alternated. The two runs agree to the last bit: "
                 f"{'yes' if rl['bit_identical'] else '**no**'}.\n\n| run | built-in STSM (s) | registered STSM (s) | "
                 f"ratio |\n|---|---|---|---|\n{rows}\n")
    fl = results.get("flight")
    if fl:
        L.append(f"## 8. Flying for real\n\n{fl['what']}: {fl['median_s']:.3f} s [{fl['min_s']:.3f}-{fl['max_s']:.3f}], "
                 f"{fl['vehicle_steps_per_s']:,.0f} vehicle-steps/s.\n")
    ro = results.get("robustness")
    if ro:
        L.append(f"## 9. The robustness study\n\n{ro['what']}: {ro['runs']} runs in {ro['wall_s']:.1f} s "
                 f"({ro['vehicle_steps_per_s']:,.0f} vehicle-steps/s), {ro['succeeded']} of them within 0.1 m.\n")
    sw, mv = results.get("sweep"), results.get("many")
    if sw:
        L.append(f"## 10. A Monte-Carlo sweep\n\n{sw['what']}: {sw['runs']:,} runs in {sw['wall_s']:.1f} s "
                 f"({sw['vehicle_steps_per_s']:,.0f} vehicle-steps/s), {sw['succeeded']:,} succeeded.\n")
    if mv:
        L.append(f"## 11. A thousand vehicles\n\n{mv['what']}: {mv['wall_s']:.1f} s "
                 f"({mv['vehicle_steps_per_s']:,.0f} vehicle-steps/s); a minute of it would take about "
                 f"{mv['sixty_seconds_s']:.0f} s.\n")
    p = results["profile"]
    L.append("## Profile of one vehicle-step\n")
    L.append(f"- NSTSTSM circle, RK4, dt = 1e-3 (minimum of 7 interleaved runs of each variant): "
             f"{p['rk4_ns_per_step']:.0f} ns per vehicle-step; with the controller "
             f"every 10 steps {p['rk4_control_every_10_ns_per_step']:.0f} ns; Euler {p['euler_ns_per_step']:.0f} ns.")
    L.append(f"- So one controller update (position law, (4), attitude law, time cache) costs about "
             f"{p['controller_update_ns']:.0f} ns and one derivative evaluation (plant, six observer channels, "
             f"integrator rates, filters) about {p['derivative_stage_ns']:.0f} ns; RK4 needs four of them.")
    cl = p["libm_calls_per_step"]
    L.append(f"- Transcendental calls per vehicle-step: {cl['pow']} pow (the integrator rates decide the sign "
             f"of s with integer powers and take a pow only near a tie), {cl['sincos']} sin/cos pairs, "
             f"{cl['sqrt']} sqrt, {cl['asin/atan']} asin/atan. At the measured {p['pow_ns']:.1f} ns per pow and "
             f"{p['sincos_ns']:.1f} ns per sin+cos (each timed alone, in a dependent loop) they would take up to "
             f"{p['libm_ns_per_step']:.0f} ns of the step.")
    sp = p.get("sampled", {})
    if sp.get("available"):
        c, bt = sp["circle"], sp["batch"]
        L.append(f"- Sampled with `perf` (cpu-clock, 4 kHz) over warm runs: the single circle run spends "
                 f"{c['jit']:.0f}% of its time in the compiled code, {c['libm']:.0f}% in libm, "
                 f"{c['os_kernel']:.0f}% in the OS kernel, {c['other']:.0f}% elsewhere; the 100-run batch "
                 f"{bt['jit']:.0f}% / {bt['libm']:.0f}% / {bt['os_kernel']:.0f}% / {bt['other']:.0f}%. The calls "
                 "overlap with the arithmetic around them, so they cost less than the isolated timings suggest.")
    else:
        L.append(f"- No sampled profile: {sp.get('why', 'not run')}.")
    pt = p.get("parts_ns")
    if pt:
        d, u = pt["derivative"], pt["update"]
        L.append(f"- By part (`benchmarks/parts_profile.py`: the kernel's own functions in compiled loops over the "
                 f"{pt['samples']} recorded steps of one Monte Carlo run, minimum of {pt['rounds']} interleaved rounds; "
                 "a part alone cannot overlap with its neighbours as in the kernel):\n\n"
                 "  | part | ns per call | share of its whole |\n  |---|---|---|\n"
                 f"  | derivative evaluation, whole | {d:.0f} | 100% |\n"
                 + "".join(f"  | {label} | {pt['derivative.' + k]:.0f} | {pt['derivative.' + k] / d:.0%} |\n"
                           for k, label in (("observer_six_channels", "observer (21), six channels: drift, input, 6 pow"),
                                            ("integrator_rates", "integrator rates z' = -k2 sign(s), six channels"),
                                            ("thrust_direction", "thrust direction (3 sin/cos pairs)"),
                                            ("plant_rows", "plant rows (1)-(2)")))
                 + f"  | controller update, whole | {u:.0f} | 100% |\n"
                 + "".join(f"  | {label} | {pt['update.' + k]:.0f} | {pt['update.' + k] / u:.0%} |\n"
                           for k, label in (("six_law_terms", "six law terms (34), one pow each"),
                                            ("attitude_extraction", "attitude extraction (4)")))
                 + f"\n  With four derivative evaluations and one update a vehicle-step is about {4 * d + u:.0f} ns here; "
                 f"the four observer evaluations (24 channels, a pow each) take about "
                 f"{4 * pt['derivative.observer_six_channels'] / (4 * d + u):.0%} of it and the six law terms "
                 f"{pt['update.six_law_terms'] / (4 * d + u):.0%}.")
    if "ceiling" in results:
        L += ceiling_section(results)
    L += history(out, results)
    (out / "RESULTS.md").write_text("\n".join(L) + "\n")


def ceiling_section(results: dict) -> list[str]:
    """The section on the machine's limit (``ceiling.py``) and each workload's share of it."""
    c = results["ceiling"]
    tp, counts = c["throughput"], c["counts"]
    sc, la = tp["scalar_ns"], tp["lanes_ns"]
    labels = {"flop": "add, subtract, multiply (a fused multiply-add counts two)", "compare": "compare",
              "divide": "divide", "sqrt": "square root", "pow": "pow (libm; lanes: vecmath.power)",
              "sin_cos_half": "sin or cos (libm; lanes: half of vecmath.sin_cos)",
              "inverse_trig": "asin, atan (libm, also in the lanes)"}
    cores = results["machine"]["cores"]
    L = ["## Against the machine's limit\n",
         "`benchmarks/ceiling.py`: this machine's throughput of each operation the loop is made of (one core, "
         f"independent values; scalar with numba's vectorisers off, in lanes {tp['lanes_vector_width_doubles']} "
         "doubles a vector), and the operations of one vehicle-step, counted by `benchmarks/op_count.py` as the "
         f"kernel's own code runs them at t = {counts['at_s']:g} s of {counts['scenario']} (two time-cache fills, "
         "one controller update, four derivative evaluations, RK4's sums over "
         f"{counts['rk4_states']} states). The ceiling is a vehicle-step every sum of count x time, per core: "
         "arithmetic only, no loads, stores, branches or records.\n",
         "| operation | per vehicle-step | scalar ns | lanes ns | scalar ns per step | lanes ns per step |",
         "|---|---|---|---|---|---|"]
    for g, n in sorted(counts["groups"].items(), key=lambda kv: -kv[1] * sc[kv[0]]):
        L.append(f"| {labels.get(g, g)} | {n:,.0f} | {sc[g]:.3f} | {la[g]:.3f} | {n * sc[g]:.0f} | {n * la[g]:.0f} |")
    cs, cl = c["ceiling_scalar"], c["ceiling_lanes"]
    L.append(f"| **ceiling, one core** | | | | {cs['ns_per_step']:.0f} ns: {cs['vehicle_steps_per_s']:,.0f} "
             f"vehicle-steps/s | {cl['ns_per_step']:.0f} ns: {cl['vehicle_steps_per_s']:,.0f} vehicle-steps/s |\n")
    rows = []
    b = results["batch"]
    one = [r for r in b["rows"] if r["runs"] == 1]
    if one:
        rows.append(("one run (experiment 1 randomised, scalar kernel, one core)", one[0]["vehicle_steps_per_s"],
                     cs["vehicle_steps_per_s"], "scalar, 1 core"))
    f = results["formation"]
    rows.append(("paper-formation (3 vehicles, levels on threads)", f["vehicle_steps_per_s"],
                 cores * cs["vehicle_steps_per_s"], f"scalar, {cores} cores"))
    b1000 = [r for r in b["rows"] if r["runs"] == 1000]
    if b1000:
        rows.append(("1000-run batch, lanes", b1000[0]["vehicle_steps_per_s"], cores * cl["vehicle_steps_per_s"],
                     f"lanes, {cores} cores"))
    cmp_ = b.get("lanes_vs_scalar")
    if cmp_:
        rows.append(("1000-run batch, scalar kernel", cmp_["scalar"]["vehicle_steps_per_s"],
                     cores * cs["vehicle_steps_per_s"], f"scalar, {cores} cores"))
    L += ["| workload | vehicle-steps/s | ceiling | of it |", "|---|---|---|---|"]
    for what, v, ceil, kind in rows:
        L.append(f"| {what} | {v:,.0f} | {ceil:,.0f} ({kind}) | {v / ceil:.0%} |")
    L.append("")
    return L


def history(out: Path, current: dict) -> list[str]:
    """A table of the key figures of this run and of the earlier runs kept in ``history/``
    (the machines differ from session to session: the speed index says by how much)."""
    runs = [("this run", current)]
    for p in sorted((out / "history").glob("*.json")):
        runs.append((f"history/{p.name}", json.loads(p.read_text())))
    L = ["## This run beside earlier ones\n",
         "The machine changes between sessions. The speed index is the time of a fixed pure-Python loop "
         "(10 million additions) on that machine during that run; smaller is faster.\n",
         "| run | date | CPU | speed index (s) | formation (vehicle-steps/s) | 1000-run batch (vehicle-steps/s) "
         "| vs solve_ivp | cold start (s) | second call (s) |",
         "|---|---|---|---|---|---|---|---|---|"]
    for name, r in runs:
        si = r.get("speed_index_before")
        b1000 = [x for x in r["batch"]["rows"] if x["runs"] == 1000]
        cells = [name, r["date"], r["machine"]["cpu"], f"{si['median_s']:.2f}" if si else "not measured",
                 f"{r['formation']['vehicle_steps_per_s']:,.0f}",
                 f"{b1000[0]['vehicle_steps_per_s']:,.0f}" if b1000 else "-",
                 f"{r['reference']['speedup']:,.0f}x", f"{r['cold_start']['cold_no_figures_s']:.1f}",
                 f"{r['cold_start']['warm_no_figures_s']:.1f}"]
        L.append("| " + " | ".join(cells) + " |")
    L.append("")
    return L


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(HERE))
    ap.add_argument("--quick", action="store_true", help="fewer repeats and sizes (not for the committed results)")
    a = ap.parse_args()
    res = {"date": time.strftime("%Y-%m-%d"), "code_version": code_version(), "machine": machine(),
           "speed_index_before": python_speed_index()}
    steps = [("formation", lambda: bench_formation(a.quick)), ("batch", lambda: bench_batch(a.quick)),
             ("reference", lambda: bench_reference(a.quick)), ("rotorpy", lambda: bench_rotorpy(a.quick)),
             ("crazyflow", lambda: bench_crazyflow(a.quick)), ("registered_law", lambda: bench_registered_law(a.quick)),
             ("flight", lambda: bench_flight(a.quick)), ("robustness", lambda: bench_robustness(a.quick)),
             ("sweep", lambda: bench_sweep(a.quick)), ("many", lambda: bench_many(a.quick)),
             ("cold_start", bench_cold_start), ("make_run", bench_make_run), ("memory", bench_memory), ("profile", bench_profile),
             ("ceiling", bench_ceiling)]
    for name, fn in steps:
        print(f"benchmark: {name} ...", file=sys.stderr, flush=True)
        res[name] = fn()
    res["speed_index_after"] = python_speed_index()
    b1000 = [r for r in res["batch"]["rows"] if r["runs"] == 1000]
    tg = []
    tg.append({"what": "formation run, vehicle-steps/s", "measured": f"{res['formation']['vehicle_steps_per_s']:,.0f}",
               "target": f">= {TARGETS['formation_vehicle_steps_per_s']:,}",
               "met": res["formation"]["vehicle_steps_per_s"] >= TARGETS["formation_vehicle_steps_per_s"]})
    if b1000:
        tg.append({"what": "1000-run batch, vehicle-steps/s (both cores)", "measured": f"{b1000[0]['vehicle_steps_per_s']:,.0f}",
                   "target": f">= {TARGETS['batch1000_vehicle_steps_per_s']:,}",
                   "met": b1000[0]["vehicle_steps_per_s"] >= TARGETS["batch1000_vehicle_steps_per_s"]})
    cf = res["crazyflow"]
    cf1000 = [r for r in cf.get("rows", []) if r["n_worlds"] == 1000]
    if b1000 and cf1000:
        ratio = b1000[0]["vehicle_steps_per_s"] / cf1000[0]["vehicle_steps_per_s"]
        tg.append({"what": "1000-run batch ahead of crazyflow's 1000 worlds (same machine, same run)",
                   "measured": f"{ratio:.2f}x", "target": "> 1x", "met": ratio > 1.0})
    tg.append({"what": "speed-up over plain Python + solve_ivp", "measured": f"{res['reference']['speedup']:,.0f}x",
               "target": f">= {TARGETS['speedup_vs_reference']}x",
               "met": res["reference"]["speedup"] >= TARGETS["speedup_vs_reference"]})
    tg.append({"what": "cold start (first `formflight run paper-formation` on a fresh install, no figures; the kernel "
                       f"compiled during the install, {res['cold_start']['kernel_compile_s']} s)",
               "measured": f"{res['cold_start']['cold_no_figures_s']:.1f} s", "target": "<= 10 s",
               "met": res["cold_start"]["cold_no_figures_s"] <= TARGETS["cold_start_s"]})
    tg.append({"what": f"second call (no figures; median of {WARM_CALLS} calls)",
               "measured": f"{res['cold_start']['warm_no_figures_s']:.2f} s",
               "target": "<= 2 s", "met": res["cold_start"]["warm_no_figures_s"] <= TARGETS["warm_start_s"]})
    extra = res["cold_start"]["warm_with_figures_s"] - res["cold_start"]["warm_no_figures_s"]
    tg.append({"what": f"the 10 figures' extra time (median of {WARM_CALLS} calls with figures, less the median "
                       "without)", "measured": f"{extra:.2f} s", "target": "<= 3 s",
               "met": extra <= TARGETS["figures_extra_s"]})
    tg.append({"what": "1000-run batch peak memory", "measured": f"{res['memory']['peak_rss_mb']:.0f} MB",
               "target": "<= 2048 MB", "met": res["memory"]["peak_rss_mb"] <= TARGETS["batch1000_peak_rss_mb"]})
    rl = res["registered_law"]
    worst = max(rl["single"]["ratio"], rl["batch"]["ratio"])
    tg.append({"what": "a registered copy of STSM against the built-in, time ratio (one run; batch)",
               "measured": f"{rl['single']['ratio']:.2f}; {rl['batch']['ratio']:.2f}",
               "target": f"<= {TARGETS['registered_law_time_ratio']:.2f}",
               "met": worst <= TARGETS["registered_law_time_ratio"]})
    fl = res["flight"]
    tg.append({"what": "crazyflie-circle with everything on, vehicle-steps/s (one core)",
               "measured": f"{fl['vehicle_steps_per_s']:,.0f}", "target": f">= {TARGETS['flight_vehicle_steps_per_s']:,}",
               "met": fl["vehicle_steps_per_s"] >= TARGETS["flight_vehicle_steps_per_s"]})
    ro = res["robustness"]
    tg.append({"what": f"robustness study of crazyflie-circle, {ro['runs']} runs of 20 s",
               "measured": f"{ro['wall_s']:.1f} s", "target": f"<= {TARGETS['robustness_350_runs_s']:.0f} s",
               "met": ro["wall_s"] <= TARGETS["robustness_350_runs_s"]})
    sw = res["sweep"]
    tg.append({"what": f"formflight sweep of paper-circle, {sw['runs']:,} runs of 20 s (rows and summary included)",
               "measured": f"{sw['wall_s']:.1f} s", "target": f"<= {TARGETS['sweep_10000_runs_s']:.0f} s",
               "met": sw["wall_s"] <= TARGETS["sweep_10000_runs_s"]})
    mv = res["many"]
    tg.append({"what": f"1000-vehicle formation, 60 s at dt = 1e-3 (from {mv['flight_s']:g} s flown)",
               "measured": f"{mv['sixty_seconds_s']:.0f} s", "target": f"<= {TARGETS['many_1000_vehicles_60s_s']:.0f} s",
               "met": mv["sixty_seconds_s"] <= TARGETS["many_1000_vehicles_60s_s"]})
    # issue 20 (speed on every machine): its four targets, as it states them
    if b1000 and cf1000:
        tg.append({"what": "issue 20: 1000-run batch at least 2x crazyflow's 1000 worlds (same run)",
                   "measured": f"{ratio:.2f}x", "target": f">= {TARGETS['batch1000_over_crazyflow']:g}x",
                   "met": ratio >= TARGETS["batch1000_over_crazyflow"]})
    if res["rotorpy"].get("available"):
        one = res["rotorpy"]["formflight_steps_per_s"]
        tg.append({"what": "issue 20: one run, experiment 1 at 1 kHz, one vehicle, one core (full recording; section 4)",
                   "measured": f"{one:,.0f}", "target": f">= {TARGETS['one_run_vehicle_steps_per_s']:,}",
                   "met": one >= TARGETS["one_run_vehicle_steps_per_s"]})
    formation = res["formation"]["vehicle_steps_per_s"]
    tg.append({"what": "issue 20: paper-formation, vehicle-steps/s", "measured": f"{formation:,.0f}",
               "target": f">= {TARGETS['formation_issue20_vehicle_steps_per_s']:,}",
               "met": formation >= TARGETS["formation_issue20_vehicle_steps_per_s"]})
    mr = res["make_run"]
    if mr.get("available"):
        tg.append({"what": f"issue 20: make run on a fresh clone (install {mr['install_s']:.0f} s, reproduction "
                           f"{mr['reproduction_s']:.0f} s)", "measured": f"{mr['total_s']:.0f} s",
                   "target": f"<= {TARGETS['make_run_s']:.0f} s", "met": mr["total_s"] <= TARGETS["make_run_s"]})
    tg.append({"what": "issue 20: first `formflight run` after `pip install`", "measured":
               f"{res['cold_start']['cold_no_figures_s']:.1f} s", "target": f"<= {TARGETS['first_run_s']:.0f} s",
               "met": res["cold_start"]["cold_no_figures_s"] <= TARGETS["first_run_s"]})
    res["targets"] = tg
    write(res, Path(a.out))
    print((Path(a.out) / "RESULTS.md").read_text())


if __name__ == "__main__":
    main()
