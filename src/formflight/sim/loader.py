"""Which compiled kernel runs: the ahead-of-time module where it is valid, else numba's JIT.

numba compiles the kernel (:func:`formflight.sim.kernel.run_one`, :func:`formflight.sim.kernel.run_range`,
the step-by-step controller's :func:`formflight.sim.kernel.tracking_step` and the batched
:func:`formflight.sim.lanes.run_range_lanes`) just in time on first use, and even a warm start
from its cache imports and sets up numba. :mod:`formflight.build` (run by the install and by
``formflight warmup``) compiles the same four functions once, with numba's ahead-of-time
compiler, into ``_kernel_aot.<ext>``, a plain extension module beside the package that needs no
numba to run, and keeps it only where its recordings equal the JIT's to the last bit. This
module finds and loads it; nothing here imports numba or the build.

Validity. Beside the module, ``_kernel_aot.json`` records a SHA-256 of the source files compiled
into it (:func:`kernel_sources`) and the CPU flags of the machine that built it. The module is used
only while both still hold: an edited kernel, or a CPU without one of those flags, falls back
to the JIT. ``FORMFLIGHT_KERNEL`` = ``auto`` (default), ``aot`` (fail with the reason if it
cannot be used) or ``jit`` chooses.

Where. The module is built into the package folder where that is writable, else into the user
cache folder (``FORMFLIGHT_CACHE_DIR``, or ``$XDG_CACHE_HOME/formflight``, default
``~/.cache/formflight``); both are searched, in that order.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError

MODULE = "_kernel_aot"
#: The package folder (the built module lies beside ``__init__.py``).
PACKAGE_DIR = Path(__file__).resolve().parent.parent
#: The modules whose functions the compiled kernel's entry points are: with every package module
#: they import, directly or not, they are the kernel's sources (:func:`kernel_sources`).
KERNEL_ENTRY_MODULES = ("sim/kernel.py", "sim/lanes.py")
ENV_CHOICE = "FORMFLIGHT_KERNEL"


def _package_imports(path: Path, folder: Path) -> set[Path]:
    """The package modules a source file imports (relative imports and ``formflight.*``), as files."""
    tree = ast.parse(path.read_text(), str(path))
    here = path.relative_to(folder).parent.parts
    out: set[Path] = set()
    for node in ast.walk(tree):
        names: list[tuple[str, ...]] = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1] if node.level > 1 else here
                mod = base + tuple(node.module.split(".")) if node.module else base
            elif node.module and node.module.split(".")[0] == folder.name:
                mod = tuple(node.module.split(".")[1:])
            else:
                continue
            names = [mod] + [mod + (a.name,) for a in node.names]
        elif isinstance(node, ast.Import):
            names = [tuple(a.name.split(".")[1:]) for a in node.names if a.name.split(".")[0] == folder.name]
        for parts in names:
            for k in range(1, len(parts)):  # the packages on the way, whose __init__ runs first
                if folder.joinpath(*parts[:k], "__init__.py").is_file():
                    out.add(folder.joinpath(*parts[:k], "__init__.py"))
            for cand in (folder.joinpath(*parts).with_suffix(".py"), folder.joinpath(*parts, "__init__.py")):
                if parts and cand.is_file():
                    out.add(cand)
    return out


def kernel_sources(folder: Path = PACKAGE_DIR) -> list[str]:
    """The kernel's source files, relative to the package folder, sorted: the entry modules
    (:data:`KERNEL_ENTRY_MODULES`) and every package module they import, directly or not (the
    compile options of :mod:`formflight.core.jit` among them). Editing any of them makes a
    built module stale."""
    todo = [folder / m for m in KERNEL_ENTRY_MODULES]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        todo.extend(_package_imports(path, folder) - seen)
    return sorted(p.relative_to(folder).as_posix() for p in seen)


def source_digest(folder: Path = PACKAGE_DIR, names: list[str] | None = None) -> str | None:
    """SHA-256 over the kernel's source files (:func:`kernel_sources`), in order; over ``names`` instead
    where given (a built module's list of its sources: no file of the kernel can change without one of
    them changing, its imports included, so the list need not be found again), None where one is gone."""
    h = hashlib.sha256()
    for name in kernel_sources(folder) if names is None else names:
        try:
            data = (folder / name).read_bytes()
        except OSError:
            return None
        h.update(name.encode() + b"\0")
        h.update(data)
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
    run_range_lanes: Any  # a batch's single-vehicle runs, W at a time (formflight.sim.lanes)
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
        # the module's own list of its sources where it has one (finding the list parses them all: 0.35 s)
        names = info.get("sources")
        digest = source_digest(names=names) if isinstance(names, list) else (digest or source_digest())
        if digest is None or info.get("source_digest") != digest:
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


def forget() -> None:
    """Forget the kernels loaded so far (after a build, the next :func:`kernel` looks again)."""
    with _lock:
        _loaded.clear()


@dataclass(frozen=True)
class LawEntries:
    """The JIT entry points for runs with a registered law (:mod:`formflight.control.registry`), each
    taking the law's compiled ``(term, rates)`` first; the ahead-of-time module has none (its
    functions are compiled for the built-in laws only)."""

    run_one: Any
    run_range: Any
    tracking_step: Any


def law_entries() -> LawEntries:
    """The entry points of :class:`LawEntries` (importing numba and the kernel)."""
    from ..control.registry import quiet_first_class_functions
    from . import kernel as jit_kernel

    quiet_first_class_functions()  # numba notes the pair of functions' type as experimental at each call

    return LawEntries(jit_kernel.run_one_law, jit_kernel.run_range_law, jit_kernel.tracking_step_law)
