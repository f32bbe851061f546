"""The simulation kernel compiled ahead of time: an extension module that needs no numba to run.

numba compiles the kernel (:func:`formflight.kernel.run_one`, :func:`formflight.kernel.run_range`,
the step-by-step controller's :func:`formflight.kernel.tracking_step` and the batched
:func:`formflight.lanes.run_range_lanes`) just in time, 60-90 s on a 2-core machine, and even
a warm start from its cache costs about 1.3 s (importing numba, then setting up its typing
and lowering registries, which imports ``scipy.linalg``). Here
numba's ahead-of-time compiler (``numba.pycc``) builds the same four functions once into
``_kernel_aot.<ext>``, a plain extension module that depends on libm only; the engine (and
the stepper) then call it, and the engine never imports numba.

Faithfulness. The exported entry points are thin wrappers that call the jitted functions
themselves, so every function of the kernel is compiled with the project's options
(:data:`formflight._jit.OPTIONS`: ``error_model="numpy"``, ``fastmath={"contract"}``) by the
same LLVM, for this machine's CPU. The build then runs a short formation run, a batch and a
batch on the lanes with both kernels and keeps the module only if their recordings are equal
to the last bit (``tests/test_aot.py`` checks the same for the shipped scenarios).

Validity. Beside the module, ``_kernel_aot.json`` records a SHA-256 of the source files compiled
into it (:data:`SOURCES`) and the CPU flags of the machine that built it. The module is used
only while both still hold: an edited kernel, or a CPU without one of those flags, falls back
to the JIT. ``FORMFLIGHT_KERNEL`` = ``auto`` (default), ``aot`` (fail with the reason if it
cannot be used) or ``jit`` chooses.

Where. :func:`build` (``formflight warmup``) builds into the package folder
where that is writable, else into the user cache folder (``FORMFLIGHT_CACHE_DIR``, or
``$XDG_CACHE_HOME/formflight``, default ``~/.cache/formflight``); both are searched, in that
order.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ConfigError

MODULE = "_kernel_aot"
PACKAGE_DIR = Path(__file__).resolve().parent
#: Every module whose code numba compiles into the kernel, and the compile options: a change to
#: any of them makes a built module stale.
SOURCES = ("_jit.py", "controllers.py", "disturbances.py", "dynamics.py", "formation.py", "kernel.py", "lanes.py",
           "layout.py", "mathfn.py", "observers.py", "trajectories.py", "vecmath.py")
#: The kernel's argument types, as numba spells them: ``(dtype, ndim)`` for a C-contiguous
#: array, a bare dtype for a scalar. ``tests/test_aot.py`` checks them against the signature
#: the JIT infers from the engine's calls.
#: The first of them, up to t_steady, are also the lanes' (which allocate their own scratch).
RUN_ONE_SHARED_ARGS = (
    ("f8", 2), ("f8", 2), ("f8", 2), ("f8", 2), ("i8", 2), ("f8", 2), ("f8", 3), ("f8", 4), ("f8", 3),  # X .. dsamp
    "f8", "i8", "i8", "i8", "i8", "i8", "i8", "f8",  # dt, k0, k1, nsteps, ctrl_every, rec_every, method, bound
    ("f8", 3), ("f8", 3), ("i8", 1), ("f8", 2), "f8", "f8",  # rec_state, rec_aux, status, summ, band, t_steady
)
RUN_ONE_ARGS = RUN_ONE_SHARED_ARGS + (
    ("f8", 1), ("f8", 2), ("f8", 2), ("f8", 3), ("f8", 2), ("f8", 3), ("f8", 3), ("f8", 3), ("f8", 3),  # scratch
    ("i8", 1), ("i8", 1), ("i8", 1), ("f8", 4),  # active, role, tslot, tape
)
#: Arguments of run_range: two run indices, then run_one's with one more (leading) run axis on
#: the per-run arrays.
PER_RUN = (0, 1, 2, 3, 5, 6, 7, 17, 18, 19, 20, 23, 24, 25, 26, 27, 28, 29, 30, 31)
#: Arguments of tracking_step (the step-by-step controller, :mod:`formflight.stepper`).
TRACKING_STEP_ARGS = ("f8", "f8", ("f8", 2), ("f8", 2), ("i8", 2), ("f8", 2), ("f8", 3), ("f8", 4), ("f8", 3),
                      ("f8", 2), ("f8", 2), ("i8", 1), ("f8", 2), ("f8", 2), ("f8", 1), ("f8", 2))
ENV_CHOICE = "FORMFLIGHT_KERNEL"


def run_range_args() -> tuple:
    """:data:`RUN_ONE_ARGS` as :func:`formflight.kernel.run_range` takes them."""
    batched = tuple((a[0], a[1] + 1) if k in PER_RUN else a for k, a in enumerate(RUN_ONE_ARGS))
    return ("i8", "i8") + batched


def run_range_lanes_args() -> tuple:
    """The arguments of :func:`formflight.lanes.run_range_lanes`: run_range's without the scratch
    (the lanes allocate their own)."""
    return run_range_args()[:2 + len(RUN_ONE_SHARED_ARGS)]


def source_digest(folder: Path = PACKAGE_DIR) -> str:
    """SHA-256 over the kernel's source files (:data:`SOURCES`), in order."""
    h = hashlib.sha256()
    for name in SOURCES:
        h.update(name.encode() + b"\0")
        h.update((folder / name).read_bytes())
    return h.hexdigest()


def cpu_flags() -> list[str]:
    """This machine's CPU flags (Linux: ``/proc/cpuinfo``; elsewhere the processor's name)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return sorted(set(line.split(":", 1)[1].split()))
    except OSError:
        pass
    import platform

    return [f"{platform.machine()}:{platform.processor()}"]


def cache_dir() -> Path:
    """The user cache folder the module is built into where the package folder is read-only."""
    if os.environ.get("FORMFLIGHT_CACHE_DIR"):
        return Path(os.environ["FORMFLIGHT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "formflight"


def locations() -> list[Path]:
    """The folders searched for a built module, in order."""
    return [PACKAGE_DIR, cache_dir()]


def module_file(folder: Path) -> Path:
    """Where the module built into ``folder`` lies (its name carries this Python's ABI tag)."""
    return folder / (MODULE + importlib.machinery.EXTENSION_SUFFIXES[0])


def meta_file(folder: Path) -> Path:
    """The description (source digest, CPU flags, build) of the module built into ``folder``."""
    return folder / (MODULE + ".json")


@dataclass(frozen=True)
class Kernel:
    """The compiled entry points the engine and the stepper call, and where they came from."""

    kind: str  # "aot" or "jit"
    run_one: Any
    run_range: Any
    tracking_step: Any
    run_range_lanes: Any  # a batch's single-vehicle runs, W at a time (formflight.lanes)
    origin: str  # the module's path, or "numba JIT"
    meta: dict = field(default_factory=dict)  # the module's description (``_kernel_aot.json``); empty for the JIT
    passed_over: tuple[str, ...] = ()  # why no built module is used (empty where one is, or the JIT was asked for)


_loaded: dict[str, Kernel] = {}
_lock = threading.RLock()  # the engine's threads may ask for the kernel at the same moment


def _try_load() -> tuple[Kernel | None, list[str]]:
    """The built module, where one is valid here (else None), and why each folder's was passed over."""
    reasons: list[str] = []
    digest, flags = None, None
    for folder in locations():
        so, meta = module_file(folder), meta_file(folder)
        if not so.exists() or not meta.exists():
            reasons.append(f"{folder}: not built")
            continue
        try:
            info = json.loads(meta.read_text())
        except (OSError, ValueError) as err:
            reasons.append(f"{meta}: unreadable ({err})")
            continue
        digest = digest or source_digest()
        if info.get("source_digest") != digest:
            reasons.append(f"{so}: built from other sources (the kernel changed since)")
            continue
        flags = flags or set(cpu_flags())
        missing = sorted(set(info.get("cpu_flags", ["?"])) - flags)
        if missing:
            reasons.append(f"{so}: built for another CPU (this one lacks {', '.join(missing[:5])})")
            continue
        spec = importlib.util.spec_from_file_location(f"formflight.{MODULE}", so)
        try:
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)  # type: ignore[union-attr]
        except ImportError as err:
            reasons.append(f"{so}: does not load ({err})")
            continue
        return _module_kernel(mod, str(so), info), reasons
    return None, reasons


def _module_kernel(mod, origin: str, meta: dict | None = None) -> Kernel:
    """The entry points of a loaded ahead-of-time module."""
    return Kernel("aot", mod.run_one, mod.run_range, mod.tracking_step, mod.run_range_lanes, origin, meta or {})


def _jit_kernel(passed_over: tuple[str, ...] = ()) -> Kernel:
    """numba's JIT entry points (importing numba, and the kernel's modules)."""
    from . import kernel as jit_kernel
    from . import lanes

    return Kernel("jit", jit_kernel.run_one, jit_kernel.run_range, jit_kernel.tracking_step, lanes.run_range_lanes,
                  "numba JIT", passed_over=passed_over)


def kernel() -> Kernel:
    """The kernel the engine calls: ``FORMFLIGHT_KERNEL`` = ``auto`` (the built module where it is
    valid, else the JIT), ``aot`` or ``jit``. Loaded once per process and choice."""
    choice = os.environ.get(ENV_CHOICE, "auto").strip().lower() or "auto"
    if choice not in ("auto", "aot", "jit"):
        raise ConfigError(ENV_CHOICE, choice, "'auto', 'aot' or 'jit'")
    k = _loaded.get(choice)
    if k is not None:
        return k
    with _lock:
        return _choose(choice)


def _choose(choice: str) -> Kernel:
    if choice in _loaded:
        return _loaded[choice]
    k, reasons = _loaded.get("aot"), []
    if choice != "jit" and k is None:
        k, reasons = _try_load()
        if k is None and choice == "aot":
            raise ConfigError(ENV_CHOICE, "aot", "a built kernel module; none is usable here: "
                              + "; ".join(reasons) + " (build it: formflight warmup)")
    if k is None or choice == "jit":
        k = _jit_kernel(tuple(reasons))
    _loaded[choice] = k
    if k.kind == "aot":
        _loaded["aot"] = k
    return k


def why_not() -> list[str]:
    """Why the kernel runs use is not a built module (empty where it is, or the JIT was asked for)."""
    return list(kernel().passed_over)


def writable_target() -> Path:
    """The folder a build goes into: the package folder where writable, else :func:`cache_dir`."""
    return PACKAGE_DIR if os.access(PACKAGE_DIR, os.W_OK) else cache_dir()


def build(dest: Path | None = None, *, timeout: float = 1800.0) -> Path:
    """Build the module into ``dest`` (default :func:`writable_target`) in a fresh Python process
    and return its path. Raises RuntimeError, with the build's own output, if it fails."""
    import subprocess

    dest = Path(dest) if dest is not None else writable_target()
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="formflight-aot-") as tmp:
        env = dict(os.environ)
        # an empty numba cache: numba checks a cached function against its own source file only, so
        # a cached kernel compiled against an older callee would be built into a module whose digest
        # says it is current (with a warm, valid cache the build takes 9 s instead of 30 s)
        env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba-cache")
        env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE_DIR.parent)] + [p for p in [env.get("PYTHONPATH")] if p])
        cmd = "import sys; from formflight.aot import _main; sys.exit(_main(sys.argv[1:]))"
        proc = subprocess.run([sys.executable, "-c", cmd, "--out", str(dest), "--work", tmp], env=env,
                              capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"building the kernel module failed (exit {proc.returncode}):\n{proc.stdout}{proc.stderr}")
    _loaded.clear()
    return module_file(dest)


def _signature(args) -> Any:
    from numba import types

    kinds = {"f8": types.float64, "i8": types.int64}
    return types.void(*[types.Array(kinds[a[0]], a[1], "C") if isinstance(a, tuple) else kinds[a] for a in args])


def _entry(name: str, target, n_args: int):
    """A Python function ``name(a0, ..., an)`` that calls ``target`` with its arguments (pycc compiles it
    with its own default options; ``target``, a jitted function, keeps the project's)."""
    names = ", ".join(f"a{k}" for k in range(n_args))
    ns = {"target": target}
    exec(f"def {name}({names}):\n    target({names})\n", ns)
    return ns[name]


def _verify(path: Path) -> None:
    """Run a short formation run (split over threads and whole) and a batch with the built module and
    with the JIT; raise if a recording differs in any bit."""
    import numpy as np

    from . import engine
    from .scenario_file import load

    spec = importlib.util.spec_from_file_location(f"formflight.{MODULE}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    s = load("paper-formation", {"sim.t_final": 0.5}).scenario
    c = load("paper-circle", {"sim.t_final": 0.5}).scenario
    results = {}
    batch = [c.replace(seed=k) for k in range(20)]
    for kind, k in (("aot", _module_kernel(mod, str(path))), ("jit", _jit_kernel())):
        _loaded["auto"] = k
        os.environ[ENV_CHOICE] = "auto"
        runs = [engine.simulate(s, threads=1), engine.simulate(s, threads=3)]
        runs += list(engine.simulate_batch([c, c.replace(seed=1)], threads=2).runs)
        runs += list(engine.simulate_batch(batch, threads=2, lanes=True).runs)
        results[kind] = runs
        results[kind + " stepper"] = _stepper_outputs()
    _loaded.clear()
    for a, b in zip(results["aot"], results["jit"]):
        if not (np.array_equal(a.state, b.state, equal_nan=True) and np.array_equal(a.aux, b.aux, equal_nan=True)):
            raise RuntimeError("the built module's recordings differ from the JIT's: not kept")
    if not np.array_equal(results["aot stepper"], results["jit stepper"]):
        raise RuntimeError("the built module's step-by-step controller differs from the JIT's: not kept")


def _stepper_outputs(steps: int = 300):
    """The commands of a step-by-step controller (:mod:`formflight.stepper`) flying a plant on the
    circle at 1 kHz under a constant disturbance of 0.5 on every channel (RK4 outside the engine),
    one row per call."""
    import numpy as np

    from .dynamics import plant_rhs
    from .params import PAPER
    from .stepper import TrackingController
    from .trajectories import circle

    ctrl, ref, x, dt, dist = TrackingController(), circle(), np.zeros(12), 1e-3, np.full(6, 0.5)
    out = np.empty((steps, 4))
    for k in range(steps):
        u = out[k] = ctrl.update(k * dt, x, ref)
        k1 = plant_rhs(x, u, dist, PAPER)
        k2 = plant_rhs(x + dt / 2 * k1, u, dist, PAPER)
        k3 = plant_rhs(x + dt / 2 * k2, u, dist, PAPER)
        k4 = plant_rhs(x + dt * k3, u, dist, PAPER)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return out


def _main(argv: list[str]) -> int:
    """The build process (see :func:`build`), arguments ``--out DIR --work TMP``: compile, verify,
    then move the module into DIR."""
    import argparse
    import platform
    import shutil
    import warnings

    ap = argparse.ArgumentParser(prog="formflight.aot", description="Build the kernel module.")
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--work", type=Path, default=None)
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    digest = source_digest()  # of the sources as they are compiled now, not as they may be after the build
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc announces its pending deprecation
        import llvmlite.binding as llb
        import numba
        import numba.pycc.compiler as pycc_compiler
        from numba.pycc import CC

    from . import kernel as K

    class _GilFreeFlags(pycc_compiler.Flags):
        """pycc's entry flags, releasing the GIL in the entry's wrapper (the engine calls the
        kernel from several threads at once, as it does the jitted one, compiled ``nogil``)."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True

    pycc_compiler.Flags = _GilFreeFlags
    work = Path(a.work or tempfile.mkdtemp(prefix="formflight-aot-"))
    cc = CC(MODULE, source_module=__name__)
    cc.output_dir = str(work)
    cc.target_cpu = llb.get_host_cpu_name()  # as the JIT (pycc's default is a generic x86-64)
    cc.export("run_one", _signature(RUN_ONE_ARGS))(_entry("run_one", K.run_one, len(RUN_ONE_ARGS)))
    cc.export("run_range", _signature(run_range_args()))(_entry("run_range", K.run_range, len(run_range_args())))
    cc.export("tracking_step", _signature(TRACKING_STEP_ARGS))(_entry("tracking_step", K.tracking_step,
                                                                     len(TRACKING_STEP_ARGS)))
    from . import lanes

    cc.export("run_range_lanes", _signature(run_range_lanes_args()))(
        _entry("run_range_lanes", lanes.run_range_lanes, len(run_range_lanes_args())))
    cc.compile()
    built = work / cc.output_file
    t_compile = time.perf_counter() - t0
    _verify(built)
    if source_digest() != digest:
        raise RuntimeError("the kernel's sources changed during the build: not kept (build again)")
    a.out.mkdir(parents=True, exist_ok=True)
    target = module_file(a.out)
    tmp_target = target.with_name(target.name + ".tmp")
    shutil.copyfile(built, tmp_target)
    os.replace(tmp_target, target)  # (a process that has the old module loaded keeps its mapping)
    meta = {"source_digest": digest, "cpu_flags": cpu_flags(), "cpu_name": cc.target_cpu,
            "numba": numba.__version__, "python": platform.python_version(), "compile_s": round(t_compile, 1),
            "built_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    meta_path = meta_file(a.out)
    meta_path.with_suffix(".json.tmp").write_text(json.dumps(meta, indent=1))
    os.replace(meta_path.with_suffix(".json.tmp"), meta_path)
    print(f"kernel module {target}: compiled in {t_compile:.1f} s, verified against the JIT in "
          f"{time.perf_counter() - t0 - t_compile:.1f} s")
    return 0

