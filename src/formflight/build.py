"""Build the ahead-of-time kernel: ``python -m formflight.build --out DIR`` (run by the install and
by ``formflight warmup``; nothing imports this module at run time).

numba's ahead-of-time compiler (``numba.pycc``) compiles the kernel's four entry points
(:func:`formflight.sim.kernel.run_one`, :func:`formflight.sim.kernel.run_range`,
:func:`formflight.sim.kernel.tracking_step`, :func:`formflight.sim.lanes.run_range_lanes`) into
``_kernel_aot.<ext>``, a plain extension module that depends on libm only;
:mod:`formflight.sim.loader` finds and loads it.

Faithfulness. The exported entry points are thin wrappers that call the jitted functions
themselves, so every function of the kernel is compiled with the project's options
(:data:`formflight.core.jit.OPTIONS`) by the same LLVM, for this machine's CPU. The build then
runs a short formation run, a batch, a batch on the lanes and the step-by-step controller with
both kernels and keeps the module only if every output equals the JIT's to the last bit.

Isolation. ``numba.pycc`` is an accelerator, not a requirement: numba announces its
deprecation, and the entry points must release the GIL (the engine calls the kernel from
several threads at once), for which pycc has no public switch. The build needs one
attribute of pycc's compiler (its ``Flags`` class and the flag ``release_gil``) and sets it
for its own compilation only, in its own process. Where numba lacks either, :func:`build`
raises :class:`Unavailable` with one line saying so, the install goes on without the module,
and the package runs numba's cached JIT.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from .sim import loader

#: Exit status of the build process when numba cannot build the module here (:class:`Unavailable`).
EXIT_UNAVAILABLE = 3

#: The kernel's bundles (:mod:`formflight.sim.bundles`), field by field, as ``(dtype, ndim)`` of a
#: C-contiguous array or a bare dtype for a scalar, for one run; ``tests/test_aot.py`` checks the
#: signatures built from them against those the JIT infers from the engine's calls.
BUNDLES = {
    "RunState": (("f8", 2), ("f8", 2), ("i8", 1), ("f8", 2)),
    "Inputs": (("f8", 2), ("f8", 2), ("i8", 2), ("f8", 2), ("f8", 3), ("f8", 4), ("f8", 3)),
    "Schedule": ("f8", "i8", "i8", "i8", "i8", "i8", "i8", "f8", "f8", "f8"),
    "Recording": (("f8", 3), ("f8", 3)),
    "Scratch": (("f8", 1), ("f8", 2), ("f8", 2), ("f8", 3), ("f8", 2), ("f8", 3), ("f8", 3), ("f8", 3), ("f8", 3)),
    "Split": (("i8", 1), ("i8", 1), ("i8", 1), ("f8", 4)),
    "Stepwise": (("f8", 2), ("f8", 2), ("f8", 2), ("f8", 2), ("f8", 2), ("f8", 2), ("i8", 1), ("f8", 1)),
}
#: The bundles whose arrays carry a leading run axis in a batch (run_range, run_range_lanes), and
#: the fields shared by the runs of a batch instead.
BATCHED = {"RunState": (), "Inputs": ("settings", "sampled"), "Recording": (), "Scratch": ()}


def _bundle_type(name: str, batched: bool = False):
    """numba's type of a bundle, as ``numba.typeof`` gives it for the engine's arrays."""
    import numba
    import numpy as np

    from .sim import bundles

    cls = getattr(bundles, name)
    values = []
    for field, spec in zip(cls._fields, BUNDLES[name]):
        if isinstance(spec, str):
            values.append(0.0 if spec == "f8" else 0)
            continue
        dtype, ndim = spec
        if batched and field not in BATCHED[name]:
            ndim += 1
        values.append(np.zeros((0,) * ndim, dtype=np.float64 if dtype == "f8" else np.int64))
    return numba.typeof(cls(*values))


def entry_signatures() -> dict:
    """The kernel's four entry points and their argument types (numba types)."""
    from numba import types

    run_args = ("RunState", "Inputs", "Schedule", "Recording", "Scratch", "Split")
    one = [_bundle_type(n) for n in run_args]
    batch = [_bundle_type(n, n in BATCHED) for n in run_args]
    i8, f8 = types.int64, types.float64
    return {"run_one": types.void(*one),
            "run_range": types.void(i8, i8, *batch),
            "run_range_lanes": types.void(i8, i8, *batch[:4]),
            "tracking_step": types.void(f8, f8, _bundle_type("Stepwise"), _bundle_type("Inputs"))}


#: The entry points compiled by numba's JIT ahead of the module's compilation, a process each
#: (:func:`build`): the lanes' one alone takes about as long as the other three together.
PRECOMPILE = {"scalar": ("run_one", "run_range", "tracking_step"), "lanes": ("run_range_lanes",)}


#: The flight part's niceness (:func:`precompile`): on two cores it then gets about 0.4 of one while the
#: two other parts compile (CFS weights 526 against 1024 each), so that what is left of it fills the
#: module's compilation.
FLIGHT_NICENESS = 3


def entry_targets() -> dict:
    """The jitted functions the module's entry points call, by entry name."""
    from .sim import kernel as K
    from .sim import lanes

    return {"run_one": K.run_one, "run_range": K.run_range, "tracking_step": K.tracking_step,
            "run_range_lanes": lanes.run_range_lanes}


def precompile(part: str) -> None:
    """Compile the entry points of ``part`` (:data:`PRECOMPILE`) with numba's JIT for their module
    signatures, into numba's cache (the build's own, ``NUMBA_CACHE_DIR``); ``part = "flight"``: the
    full rigid body's loop, by a short flight of ``crazyflie-circle`` under each law of the robustness
    study (one compiled loop serves built-in and registered laws, see :func:`formflight.sim.flight.fly`)."""
    if part == "flight":
        # the module's compilation waits for the other parts, not for this one: at a lower priority this
        # part takes a core's leftovers while they compile, and the core the module's compilation (one
        # process) leaves free after them
        if hasattr(os, "nice"):
            os.nice(FLIGHT_NICENESS)
        from .scenarios.files import load
        from .sim import engine
        from .study.experiment import with_kind
        from .study.robustness import LAWS

        base = load("crazyflie-circle", {"sim.t_final": 0.01}).scenario
        for law in LAWS:
            engine.simulate(with_kind(base, law))
        return
    targets, signatures = entry_targets(), entry_signatures()
    for name in PRECOMPILE[part]:
        targets[name].compile(signatures[name].args)


class Unavailable(RuntimeError):
    """numba cannot build the module here (no ``numba.pycc``, or not the compiler hook it needs)."""


def build(dest: Path | None = None, *, timeout: float = 1800.0, fill_jit_cache: bool = False) -> Path:
    """Build the module into ``dest`` and return its path: the JIT's entry points compiled by parts in
    processes of their own (:data:`PRECOMPILE`), then the module in a fresh process that takes them up
    and checks it against the JIT.

    Parameters
    ----------
    dest : Path, optional
        The folder (default :func:`formflight.sim.loader.writable_target`).
    timeout : float
        Seconds the build may take.
    fill_jit_cache : bool
        Also compile what the module does not hold (the full rigid body's loop,
        :func:`formflight.sim.flight.fly`) into numba's own cache meanwhile, in a process of its own:
        for a package that runs from where it is built (an editable install, ``formflight warmup``).

    Returns
    -------
    Path
        The built module.

    Raises
    ------
    Unavailable
        numba cannot build the module here (its one-line reason as the message).
    RuntimeError
        The build failed or its module differed from the JIT (with the build's own output).
    """
    from .study.drawing import cores

    _pycc()  # where numba cannot build the module, say so before compiling its parts for nothing
    dest = Path(dest) if dest is not None else loader.writable_target()
    dest.mkdir(parents=True, exist_ok=True)
    t_end = time.monotonic() + timeout
    with tempfile.TemporaryDirectory(prefix="formflight-aot-") as tmp:
        env = dict(os.environ)
        # an empty numba cache: numba checks a cached function against its own source file only, so
        # a cached kernel compiled against an older callee would be built into a module whose digest
        # says it is current
        env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba-cache")
        package_parent = str(loader.PACKAGE_DIR.parent)
        env["PYTHONPATH"] = os.pathsep.join([package_parent] + [p for p in [env.get("PYTHONPATH")] if p])
        # the digest of the sources before anything is compiled: the module process compares it
        # with theirs after its check, so an edit during the parts' compilation is caught too
        digest = loader.source_digest()
        started: list[subprocess.Popen] = []

        def start(part, part_env):
            p = subprocess.Popen([sys.executable, "-m", "formflight.build", "--precompile", part], env=part_env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            started.append(p)
            return p

        def finish(procs):  # a part that fails leaves its functions to the module's compilation (or to first use)
            for part in procs:
                try:
                    part.wait(timeout=max(1.0, t_end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    part.kill()
                    part.wait()

        try:
            # the flight loop into numba's cache where the package runs (the environment as given)
            own_cache = dict(os.environ, PYTHONPATH=env["PYTHONPATH"])
            aside = [start("flight", own_cache)] if fill_jit_cache else []
            # the JIT's compilation of the entry points, which the module's takes up from the build's
            # cache, in processes of their own, one per part and core (numba compiles on one thread).
            # The parts' entry points are disjoint, so no two processes write one entry's cache index
            # (a callee both compile may be written twice; the module takes up the entries only)
            t_parts = time.perf_counter()
            parts = [start(part, env) for part in (PRECOMPILE if cores() > 1 else ())]
            finish(parts)
            t_parts = time.perf_counter() - t_parts
            proc = subprocess.run([sys.executable, "-m", "formflight.build", "--out", str(dest), "--work", tmp,
                                   "--parts-took", f"{t_parts:.3f}", "--digest", digest],
                                  env=env, capture_output=True, text=True,
                                  timeout=max(1.0, t_end - time.monotonic()))
            finish(aside)
        finally:  # an interrupted or failed build leaves no compiling process behind
            for p in started:
                if p.poll() is None:
                    p.kill()
                    p.wait()
    if proc.returncode == EXIT_UNAVAILABLE:
        last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "numba cannot build the module here"
        raise Unavailable(last.removeprefix("formflight: "))
    if proc.returncode != 0:
        raise RuntimeError(f"building the kernel module failed (exit {proc.returncode}):\n{proc.stdout}{proc.stderr}")
    loader.forget()
    return loader.module_file(dest)


def _entry(name: str, target, n_args: int):
    """A Python function ``name(a0, ..., an)`` that calls ``target`` with its arguments (pycc compiles it
    with its own default options; ``target``, a jitted function, keeps the project's)."""
    names = ", ".join(f"a{k}" for k in range(n_args))
    ns = {"target": target}
    exec(f"def {name}({names}):\n    target({names})\n", ns)
    return ns[name]


def _pycc():
    """numba's ahead-of-time compiler and the compiler hook the build needs, or :class:`Unavailable`."""
    import numba

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc announces its pending deprecation
        try:
            import numba.pycc.compiler as pycc_compiler
            from numba.pycc import CC
        except ImportError as err:
            raise Unavailable(f"numba {numba.__version__} has no ahead-of-time compiler (numba.pycc: {err}); "
                              "numba's JIT runs instead") from None
    flags_class = getattr(pycc_compiler, "Flags", None)
    if flags_class is None or not hasattr(flags_class(), "release_gil"):
        raise Unavailable(f"numba {numba.__version__}'s numba.pycc has no Flags.release_gil to build a GIL-free "
                          "module with; numba's JIT runs instead")
    return CC, pycc_compiler, flags_class


def _compile(work: Path) -> tuple[Path, str]:
    """Compile the module into ``work``; returns its path and the CPU it was compiled for."""
    import llvmlite.binding as llb

    CC, pycc_compiler, flags_class = _pycc()

    class GilFreeFlags(flags_class):
        """pycc's entry flags, releasing the GIL in the entry's wrapper (the engine calls the
        kernel from several threads at once, as it does the jitted one, compiled ``nogil``)."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True

    cc = CC(loader.MODULE, source_module=__name__)
    cc.output_dir = str(work)
    cc.target_cpu = llb.get_host_cpu_name()  # as the JIT (pycc's default is a generic x86-64)
    targets = entry_targets()
    for name, signature in entry_signatures().items():
        cc.export(name, signature)(_entry(name, targets[name], len(signature.args)))
    pycc_compiler.Flags = GilFreeFlags  # for this process's one compilation (see the module docstring)
    try:
        _compile_overlapped(cc)
    finally:
        pycc_compiler.Flags = flags_class
    return work / cc.output_file, cc.target_cpu


#: The steps of ``CC.compile`` that :func:`_compile_overlapped` takes one by one.
_CC_STEPS = ("_compile_object_files", "_compile_mixins", "_get_extra_ldflags", "_toolchain", "_output_dir")


def _compile_overlapped(cc) -> None:
    """``cc.compile()`` with its two independent steps at once: numba's C helpers (pycc's mixins, 3 s of
    the C compiler, a process) compiled on a thread while LLVM emits the kernel's object code on this one
    (llvmlite calls LLVM through ctypes, which lets the thread run meanwhile); then the link, as pycc
    does. Where pycc has not these steps, or they take other arguments (a TypeError or AttributeError
    before the module is written), ``cc.compile()`` as it is."""
    if not all(hasattr(cc, step) for step in _CC_STEPS):
        cc.compile()
        return
    from concurrent.futures import ThreadPoolExecutor

    output = os.path.join(cc._output_dir, cc.output_file)
    build_dir = tempfile.mkdtemp(prefix=f"pycc-build-{loader.MODULE}-")
    try:
        try:
            toolchain = cc._toolchain
            toolchain.verbose = cc.verbose
            with ThreadPoolExecutor(max_workers=1) as pool:
                mixins = pool.submit(cc._compile_mixins, build_dir)
                objects, exports = cc._compile_object_files(build_dir)
                objects = objects + mixins.result()
            toolchain.link_shared(output, objects, toolchain.get_python_libraries(),
                                  toolchain.get_python_library_dirs(), export_symbols=exports,
                                  extra_ldflags=cc._get_extra_ldflags())
        except (TypeError, AttributeError):
            if os.path.exists(output):
                raise
            cc.compile()
    finally:
        shutil.rmtree(build_dir, ignore_errors=True)


def _load_module(path: Path):
    spec = importlib.util.spec_from_file_location(f"formflight.{loader.MODULE}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def _verify(path: Path) -> None:
    """Run a short formation run (split over threads and whole), a batch, a batch on the lanes and the
    step-by-step controller with the built module and with the JIT; raise if an output differs in any bit."""
    import numpy as np

    from .scenarios.files import load
    from .sim import engine

    mod = _load_module(path)
    s = load("paper-formation", {"sim.t_final": 0.5}).scenario
    c = load("paper-circle", {"sim.t_final": 0.5}).scenario
    results = {}
    batch = [c.replace(seed=k) for k in range(20)]
    for kind, k in (("aot", loader._module_kernel(mod, str(path))), ("jit", loader._jit_kernel())):
        loader._loaded["auto"] = k
        os.environ[loader.ENV_CHOICE] = "auto"
        runs = [engine.simulate(s, threads=1), engine.simulate(s, threads=3)]
        runs += list(engine.simulate_batch([c, c.replace(seed=1)], threads=2).runs)
        runs += list(engine.simulate_batch(batch, threads=2, lanes=True).runs)
        results[kind] = runs
        results[kind + " stepper"] = stepper_outputs()
    loader.forget()
    for a, b in zip(results["aot"], results["jit"]):
        if not (np.array_equal(a.state, b.state, equal_nan=True) and np.array_equal(a.aux, b.aux, equal_nan=True)):
            raise RuntimeError("the built module's recordings differ from the JIT's: not kept")
    if not np.array_equal(results["aot stepper"], results["jit stepper"]):
        raise RuntimeError("the built module's step-by-step controller differs from the JIT's: not kept")


def stepper_outputs(steps: int = 300):
    """The commands of a step-by-step controller (:mod:`formflight.sim.stepwise`) flying a plant on the
    circle at 1 kHz under a constant disturbance of 0.5 on every channel (RK4 outside the engine),
    one row per call."""
    import numpy as np

    from .model.dynamics import plant_rhs
    from .model.params import PAPER
    from .model.trajectories import circle
    from .sim.stepwise import TrackingController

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


def main(argv: list[str] | None = None) -> int:
    """The build process (see :func:`build`), arguments ``--out DIR [--work TMP]``: compile, verify,
    then move the module into DIR (``--parts-took S`` and ``--digest D`` from :func:`build`: the parts'
    time and the sources' digest when it began); or ``--precompile PART`` (:func:`precompile`) alone. Exit status 0
    built, :data:`EXIT_UNAVAILABLE` where numba cannot build it here (one line on stderr)."""
    ap = argparse.ArgumentParser(prog="python -m formflight.build", description="Build the kernel module.")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--work", type=Path, default=None)
    ap.add_argument("--parts-took", type=float, default=0.0, help="seconds the precompiled parts took (build)")
    ap.add_argument("--digest", default=None, help="the sources' digest when the build began (build)")
    ap.add_argument("--precompile", choices=sorted(PRECOMPILE) + ["flight"], help="only compile this part with the JIT (build)")
    a = ap.parse_args(argv)
    if a.precompile:
        precompile(a.precompile)
        return 0
    if a.out is None:
        ap.error("--out is required")
    t0 = time.perf_counter()
    sources = loader.kernel_sources()
    # of the sources as they were when the build began (the parts), not as they may be after it
    digest = a.digest or loader.source_digest()
    work = Path(a.work or tempfile.mkdtemp(prefix="formflight-aot-"))
    try:
        built, cpu = _compile(work)
    except Unavailable as err:
        print(f"formflight: {err}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    t_compile = time.perf_counter() - t0
    _verify(built)
    if loader.source_digest() != digest:
        raise RuntimeError("the kernel's sources changed during the build: not kept (build again)")
    import numba

    a.out.mkdir(parents=True, exist_ok=True)
    target = loader.module_file(a.out)
    tmp_target = target.with_name(target.name + ".tmp")
    shutil.copyfile(built, tmp_target)
    os.replace(tmp_target, target)  # (a process that has the old module loaded keeps its mapping)
    meta = {"source_digest": digest, "sources": sources, "cpu_flags": loader.cpu_flags(), "cpu_name": cpu,
            "numba": numba.__version__, "python": platform.python_version(), "compile_s": round(a.parts_took + t_compile, 1),
            "parts_compile_s": round(a.parts_took, 1), "module_compile_s": round(t_compile, 1),
            "built_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    meta_path = loader.meta_file(a.out)
    meta_path.with_suffix(".json.tmp").write_text(json.dumps(meta, indent=1))
    os.replace(meta_path.with_suffix(".json.tmp"), meta_path)
    print(f"kernel module {target}: compiled in {t_compile:.1f} s, verified against the JIT in "
          f"{time.perf_counter() - t0 - t_compile:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
