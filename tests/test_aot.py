"""The ahead-of-time kernel (formflight.sim.loader): equal to the JIT to the last bit, used only while valid,
and with it numba is never imported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import formflight as ff
from formflight import build
from formflight.sim import loader

from .conftest import circle_scenario, formation_scenario
from .test_engine import split_variant


def _built() -> loader.Kernel | None:
    try:
        return loader._try_load()[0]
    finally:
        loader._loaded.clear()


needs_module = pytest.mark.skipif(_built() is None, reason="no valid ahead-of-time kernel here (formflight warmup)")


def _runs(kind: str, monkeypatch) -> list[ff.SimResult]:
    """Experiment 1 and 2 (2 s), a formation with a user disturbance, Levant filter and actuator lag
    (split over threads, and on one), a batch of three different circle runs with one diverging,
    and a batch of 17 on the lanes, one diverging."""
    monkeypatch.setenv(loader.ENV_CHOICE, kind)
    assert loader.kernel().kind == kind
    base = circle_scenario(t_final=2.0)
    v = base.vehicles[0]
    batch = [base, base.replace(vehicles=(v.replace(position=(0.2, -0.1, 0.3), params=ff.PAPER.replace(mass=2.3)),)),
             base.replace(vehicles=(v.replace(disturbance=ff.constant(1e7)),))]  # diverges: past the 1e6 bound
    exotic = split_variant("levant-lag-user-function")
    lanes = [base.replace(vehicles=(v.replace(position=(0.01 * k, 0.0, 0.0), disturbance=ff.constant(0.1 * k)),))
             for k in range(17)]  # the batched kernel (formflight.sim.lanes): a full group and a padded one
    lanes[9] = batch[2]
    return ([ff.simulate(base), ff.simulate(formation_scenario(t_final=2.0)), ff.simulate(exotic, threads=3),
             ff.simulate(exotic, threads=1)] + list(ff.simulate_batch(batch, threads=2, chunk_steps=700).runs)
            + list(ff.simulate_batch(lanes, threads=2, chunk_steps=700, lanes=True).runs))


@needs_module
def test_ahead_of_time_kernel_equals_the_jit_bit_for_bit(monkeypatch):
    """Every recording, status, message and online summary of the ahead-of-time kernel is the JIT's,
    exactly (no tolerance: one compiler, one set of options, one CPU)."""
    a, j = _runs("aot", monkeypatch), _runs("jit", monkeypatch)
    assert not a[6].ok and not a[7 + 9].ok  # the diverging runs are in there
    for ra, rj in zip(a, j):
        assert ra.message == rj.message
        assert np.array_equal(ra.state, rj.state, equal_nan=True) and np.array_equal(ra.aux, rj.aux, equal_nan=True)
        assert json.dumps(ra.summary, sort_keys=True) == json.dumps(rj.summary, sort_keys=True)


@needs_module
def test_step_by_step_controller_equals_the_jit_bit_for_bit(monkeypatch):
    """The step-by-step controller (formflight.sim.stepwise) gives the same commands, exactly, on either kernel."""
    monkeypatch.setenv(loader.ENV_CHOICE, "aot")
    a = build.stepper_outputs(500)
    monkeypatch.setenv(loader.ENV_CHOICE, "jit")
    j = build.stepper_outputs(500)
    assert np.all(np.isfinite(a)) and np.array_equal(a, j)


def test_declared_signature_is_the_one_the_jit_infers(monkeypatch):
    """The argument types the module is built with are those the engine's and the stepper's calls give the JIT."""
    from formflight.sim import kernel
    monkeypatch.setenv(loader.ENV_CHOICE, "jit")
    ff.simulate(formation_scenario(t_final=0.01), threads=1)
    ff.simulate_batch([circle_scenario(t_final=0.01)] * 2, threads=2)
    build.stepper_outputs(3)
    declared = build.entry_signatures()
    assert declared["run_one"].args in kernel.run_one.signatures
    assert declared["run_range"].args in kernel.run_range.signatures
    assert declared["tracking_step"].args in kernel.tracking_step.signatures
    from formflight.sim import lanes
    ff.simulate_batch([circle_scenario(t_final=0.01)] * 2, threads=2, lanes=True)
    assert declared["run_range_lanes"].args in lanes.run_range_lanes.signatures


def _fake_build(folder, **meta) -> None:
    loader.module_file(folder).write_bytes(b"not a module")
    info = {"source_digest": loader.source_digest(), "cpu_flags": loader.cpu_flags()}
    info.update(meta)
    loader.meta_file(folder).write_text(json.dumps(info))


@pytest.mark.parametrize("meta, reason", [
    ({"source_digest": "0" * 64}, "built from other sources"),
    ({"sources": loader.kernel_sources()[:-1] + ["sim/no_such_module.py"]}, "built from other sources"),
    ({"cpu_flags": ["no_such_cpu_flag"]}, "built for another CPU (this one lacks no_such_cpu_flag)"),
    ({}, "does not load"),  # valid description, but the file is no extension module
])
def test_a_stale_or_foreign_module_is_not_used(tmp_path, monkeypatch, meta, reason):
    """A module built from other sources or for a CPU with flags this one lacks is passed over (auto:
    the JIT runs; aot: an error naming the variable and the reason)."""
    _fake_build(tmp_path, **meta)
    monkeypatch.setattr(loader, "locations", lambda: [tmp_path])
    monkeypatch.setattr(loader, "_loaded", {})
    monkeypatch.setenv(loader.ENV_CHOICE, "auto")
    assert loader.kernel().kind == "jit"
    assert any(reason in why for why in loader.why_not()), loader.why_not()
    monkeypatch.setattr(loader, "_loaded", {})
    monkeypatch.setenv(loader.ENV_CHOICE, "aot")
    with pytest.raises(ff.ConfigError, match=f"FORMFLIGHT_KERNEL.*{reason.split(' (')[0]}"):
        loader.kernel()


def test_the_digest_covers_every_kernel_source(tmp_path):
    """Editing any of the kernel's source files changes the digest."""
    names = loader.kernel_sources()
    for name in names:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes((loader.PACKAGE_DIR / name).read_bytes())
    d0 = loader.source_digest(tmp_path)
    assert d0 == loader.source_digest()
    assert loader.kernel_sources(tmp_path) == names
    assert loader.source_digest(tmp_path, names=names) == d0  # a built module's list of its sources
    for name in names:
        original = (tmp_path / name).read_bytes()
        (tmp_path / name).write_bytes(original + b"\n")
        assert loader.source_digest(tmp_path) != d0, name
        assert loader.source_digest(tmp_path, names=names) != d0, name
        (tmp_path / name).write_bytes(original)
    (tmp_path / names[0]).unlink()
    assert loader.source_digest(tmp_path, names=names) is None


def test_bad_kernel_choice_is_a_clear_error(monkeypatch):
    monkeypatch.setenv(loader.ENV_CHOICE, "fast")
    with pytest.raises(ff.ConfigError, match="FORMFLIGHT_KERNEL.*'fast'.*'auto', 'aot' or 'jit'"):
        ff.simulate(circle_scenario(t_final=0.01))


def _python(code: str, **env) -> str:
    import os

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, **env})
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


@needs_module
def test_with_the_module_numba_is_never_imported():
    """A formation run (split over threads) and a batch in a fresh process leave numba unimported."""
    code = ("import sys, formflight as ff\n"
            "from formflight.scenarios.files import load\n"
            "r = ff.simulate(load('paper-formation', {'sim.t_final': 0.5}).scenario)\n"
            "s = load('paper-circle', {'sim.t_final': 0.5}).scenario\n"
            "b = ff.simulate_batch([s, s], threads=2)\n"
            "print(r.ok and b[1].ok, 'numba' in sys.modules)")
    assert _python(code, FORMFLIGHT_KERNEL="auto") == "True False"


def test_deferred_functions_are_numba_functions_on_first_use():
    """Before numba is needed the package's compiled functions are deferred; numba then types them
    (inside a user's own @njit code too) and the package's modules hold its dispatchers."""
    code = ("import sys, math\n"
            "import formflight.model.signed_powers as m\n"
            "sig = m.sig\n"
            "before = type(sig).__name__, 'numba' in sys.modules\n"
            "import numba\n"
            "@numba.njit\n"
            "def user(x):\n"
            "    return sig(x, 0.5) + 1.0\n"
            "v = user(-4.0)\n"
            "print(before, type(m.sig).__name__, v == -math.sqrt(4.0) + 1.0)")
    assert _python(code, FORMFLIGHT_KERNEL="jit") == "('Deferred', False) CPUDispatcher True"


def test_a_read_only_install_builds_into_the_user_cache(tmp_path, monkeypatch):
    """Where the package folder is not writable the module goes to FORMFLIGHT_CACHE_DIR, else
    $XDG_CACHE_HOME/formflight, and the search looks there after the package folder."""
    monkeypatch.setattr(loader.os, "access", lambda path, mode: False)
    monkeypatch.delenv("FORMFLIGHT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert loader.writable_target() == tmp_path / "xdg" / "formflight"
    monkeypatch.setenv("FORMFLIGHT_CACHE_DIR", str(tmp_path / "mine"))
    assert loader.writable_target() == tmp_path / "mine"
    assert loader.locations() == [loader.PACKAGE_DIR, tmp_path / "mine"]


HIDE_PYCC = str(Path(__file__).resolve().parent / "hide_pycc")


def _hidden_pycc_env(**extra) -> dict:
    import os

    return {**os.environ, "PYTHONPATH": os.pathsep.join([HIDE_PYCC, os.environ.get("PYTHONPATH", "")]), **extra}


def test_the_pycc_hiding_hides_it():
    """The hiding used below works: numba.pycc does not import, numba does."""
    out = subprocess.run([sys.executable, "-c", "import numba\ntry:\n    import numba.pycc\nexcept ImportError:\n"
                          "    print('hidden')"], capture_output=True, text=True, timeout=120, env=_hidden_pycc_env())
    assert out.returncode == 0 and out.stdout.strip() == "hidden", out.stderr


def test_without_pycc_the_build_says_so_in_one_line(tmp_path):
    """Where numba has no numba.pycc, the build exits with EXIT_UNAVAILABLE and one line naming it,
    and writes nothing."""
    out = subprocess.run([sys.executable, "-m", "formflight.build", "--out", str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=300, env=_hidden_pycc_env())
    assert out.returncode == build.EXIT_UNAVAILABLE, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "numba.pycc" in lines[0] and "JIT runs instead" in lines[0], out.stderr
    assert not (tmp_path / "out").exists()


def test_without_pycc_warmup_and_runs_go_on(tmp_path):
    """With numba.pycc hidden, `formflight warmup --rebuild` says in one line that the module cannot be
    built, warms the JIT and exits 0, keeping whatever module is there; a run and the step-by-step
    controller then work (on the module where it is valid, else the JIT)."""
    env = _hidden_pycc_env()
    before = loader.module_file(loader.PACKAGE_DIR).read_bytes() if loader.module_file(loader.PACKAGE_DIR).exists() \
        else None
    out = subprocess.run([sys.executable, "-m", "formflight.cli", "warmup", "--rebuild"], capture_output=True,
                         text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr
    notes = [line for line in out.stderr.splitlines() if "numba.pycc" in line]
    assert len(notes) == 1 and "JIT runs instead" in notes[0], out.stderr
    assert "just-in-time kernel ready" in out.stdout
    after = loader.module_file(loader.PACKAGE_DIR).read_bytes() if loader.module_file(loader.PACKAGE_DIR).exists() \
        else None
    assert after == before
    code = ("import numpy as np, formflight as ff\n"
            "from formflight.scenarios.files import load\n"
            "r = ff.simulate(load('paper-formation', {'sim.t_final': 0.2}).scenario)\n"
            "u = ff.TrackingController().update(0.0, np.zeros(12), ff.circle())\n"
            "print(r.status, bool(np.all(np.isfinite(u))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0 and out.stdout.strip() == "ok True", out.stderr


def test_the_build_precompiles_every_entry_point_once():
    """build.build compiles the JIT's entry points in parallel processes first (formflight.build.PRECOMPILE),
    the module's compilation then takes them from numba's cache: every entry is in exactly one part."""
    from formflight import build

    names = [n for part in build.PRECOMPILE.values() for n in part]
    assert sorted(names) == sorted(build.entry_signatures()) == sorted(build.entry_targets())


class _PyccStandIn:
    """numba.pycc's CC as far as build._compile_overlapped uses it; ``compile`` counts its calls."""

    def __init__(self, out: Path):
        self._output_dir, self.output_file, self.verbose, self.compiled = str(out), "module.so", False, 0

    def compile(self):
        self.compiled += 1


class _PyccOtherSteps(_PyccStandIn):
    """A pycc whose steps exist under the same names with other arguments."""

    _toolchain = type("Toolchain", (), {})()

    def _compile_mixins(self):
        return []

    def _compile_object_files(self):
        return [], []

    def _get_extra_ldflags(self):
        return []


@pytest.mark.parametrize("stand_in", [_PyccStandIn, _PyccOtherSteps])
def test_the_module_compiles_as_pycc_does_where_its_steps_are_not_the_ones_taken(stand_in, tmp_path):
    """_compile_overlapped takes CC.compile's steps one by one; where pycc has not those steps, or they
    take other arguments, it calls CC.compile itself, once."""
    cc = stand_in(tmp_path)
    build._compile_overlapped(cc)
    assert cc.compiled == 1
