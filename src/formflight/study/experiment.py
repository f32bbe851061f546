"""Comparison studies: one scenario flown by several laws, baseline gains chosen by a stated rule.

Rules (the paper gives no baseline gains; equations.md shows the verdicts move with the rule):

* ``equal-gains``: the same numbers where the structures match
  (:func:`formflight.control.gains.equal_gain_baseline`).
* ``equal-peak``: the equal-gains baseline with its reaching gains scaled by one
  factor so that its peak virtual-control magnitude ``max_t |[ux, uy, uz]|``
  equals NSTSTSM's (bisection on the factor, first 3 s of the run).
* ``equal-rms``: the same, matching the RMS of ``|[ux, uy, uz]|`` over the first 3 s.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..control.gains import Bands, ControllerConfig, ControllerKind, NSTSTSMGains, equal_gain_baseline, scale_gains
from ..core.errors import ConfigError
from ..scenarios.files import ScenarioFile
from ..sim.config import Scenario
from ..sim.engine import simulate
from ..sim.result import SimResult
from ..sim.threads import run_on_daemons

TUNE_HORIZON = 3.0  # s: the window in which the effort-matching rules compare virtual control


@dataclass
class Variant:
    """One run of a study: a label, the scenario flown and the factor a tuning rule applied."""

    label: str
    kind: str
    scenario: Scenario
    rule: str
    scale: float = 1.0
    note: str = ""


@dataclass
class Study:
    """Results of a study: one :class:`SimResult` per variant label."""

    name: str
    rule: str
    variants: list[Variant]
    results: dict[str, SimResult] = field(default_factory=dict)


def with_kind(s: Scenario, kind: str, factor: float = 1.0, band: float = 0.0) -> Scenario:
    """The scenario with every vehicle's law replaced by ``kind`` (equal-gains mapping, reaching gains x factor;
    ``band > 0``: a boundary layer of that width on s, every channel)."""
    vs = []
    for v in s.vehicles:
        c = v.controller
        if not isinstance(c.gains, NSTSTSMGains):
            raise ConfigError(f"vehicle.{v.name}.controller.kind", c.kind.value,
                              "nststsm in a file with 'compare' (baselines are derived from its gains)")
        g = equal_gain_baseline(kind, c.gains)
        if factor != 1.0:
            g = scale_gains(g, factor)
        bands = c.bands if band == 0.0 else Bands(e2=c.bands.e2, s=(band,) * 6)
        vs.append(v.replace(controller=ControllerConfig(kind=kind, gains=g, observer=c.observer,
                                                        use_observer=c.use_observer and kind != "geometric",
                                                        bands=bands,
                                                        anti_windup=c.anti_windup and kind in ("nststsm", "stsm"))))
    return s.replace(vehicles=tuple(vs))


def _effort(res: SimResult, rule: str) -> float:
    v = np.linalg.norm(res.signal("virtual_control", 0), axis=1)
    v = v[np.isfinite(v)]
    if rule == "equal-peak":
        return float(np.max(v))
    return float(np.sqrt(np.mean(v**2)))


def tune(s: Scenario, kind: str, rule: str, iterations: int = 30, band: float = 0.0) -> tuple[float, str]:
    """Bisect (on log scale, factors 1/50 to 50) the reaching-gain factor that matches NSTSTSM's effort."""
    short = s.with_sim(t_final=min(TUNE_HORIZON, s.sim.t_final))
    target = _effort(simulate(short), rule)

    def effort(f: float) -> float:
        r = simulate(with_kind(short, kind, f, band))
        return _effort(r, rule) if r.ok else math.inf

    lo, hi = math.log(1 / 50), math.log(50)
    e_lo, e_hi = effort(math.exp(lo)), effort(math.exp(hi))
    if not (e_lo <= target <= e_hi):
        f = 1.0 if abs(e_lo - target) > abs(e_hi - target) else math.exp(lo)
        return (f, f"no factor in [1/50, 50] matches (effort {e_lo:.3g}..{e_hi:.3g} vs {target:.3g}); used {f:g}")
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if effort(math.exp(mid)) < target:
            lo = mid
        else:
            hi = mid
    f = math.exp(0.5 * (lo + hi))
    return (f, f"reaching gains x {f:.4g} to match {rule.removeprefix('equal-')} |u_xyz| = {target:.4g} m/s^2")


def variants(sf: ScenarioFile, rule: str | None = None) -> list[Variant]:
    """The runs of a scenario file: one per compared law (or the file's own scenario)."""
    rule = rule or sf.baseline_rule
    s = sf.scenario
    if not sf.compare:
        kinds = sorted({v.controller.kind.value for v in s.vehicles})
        return [Variant(kinds[0] if len(kinds) == 1 else "mixed", kinds[0], s, rule)]
    out = []
    for kind in sf.compare:
        ControllerKind.parse(kind)
        if kind == "nststsm":
            out.append(Variant(kind, kind, s, rule, 1.0, "paper gains"))
            continue
        band = sf.baseline_bands.get(kind, 0.0)
        layer = f"; boundary layer {band:g} on s" if band else ""
        if rule == "equal-gains":
            out.append(Variant(kind, kind, with_kind(s, kind, 1.0, band), rule, 1.0, "equal gains" + layer))
        else:
            f, note = tune(s, kind, rule, band=band)
            out.append(Variant(kind, kind, with_kind(s, kind, f, band), rule, f, note + layer))
    return out


def run_study(sf: ScenarioFile, rule: str | None = None,
              progress: Callable[[float], None] | None = None, threads: int | None = None) -> Study:
    """Run every variant of a scenario file (variants differ in controller kind, which a batch
    shares, so they cannot share a batch).

    The variants run concurrently on up to ``threads`` threads (default: the CPU count; the
    kernel releases the GIL), each exactly as it would alone; ``progress`` gets the mean of
    their completed fractions. The threads are daemons, so that an interrupt (Ctrl-C) ends
    the command without waiting for the runs still going.
    """
    import threading

    vs = variants(sf, rule)
    study = Study(sf.name, rule or sf.baseline_rule, vs)
    n_threads = min(len(vs), max(1, threads if threads is not None else (os.cpu_count() or 1)))
    done = [0.0] * len(vs)
    lock = threading.Lock()

    def prog(x: float, k: int) -> None:
        with lock:  # one report at a time, whichever thread finished a chunk
            done[k] = x
            progress(sum(done) / len(vs))  # type: ignore[misc]

    def one(k: int) -> SimResult:
        p = (lambda x: prog(x, k)) if progress is not None else None
        return simulate(vs[k].scenario, progress=p)

    if n_threads == 1:
        results = [one(k) for k in range(len(vs))]
    else:
        results: list = [None] * len(vs)
        failed: list[int] = []  # variants whose run raised: the other workers take no new one
        queue = list(range(len(vs)))

        def worker() -> None:
            while True:
                with lock:
                    if not queue or failed:
                        return
                    k = queue.pop(0)
                try:
                    results[k] = one(k)
                except BaseException:  # raised on the calling thread by run_on_daemons
                    with lock:
                        failed.append(k)
                    raise

        run_on_daemons([worker] * n_threads)
    safety = sf.analysis.get("safety_distance")
    for v, r in zip(vs, results):
        if sf.analysis.get("stop_at_breach") and len(r.vehicles) > 1:
            from ..analysis.formations import stop_at_breach

            r = stop_at_breach(r, safety)
        study.results[v.label] = r
    return study


__all__ = ["Study", "Variant", "run_study", "tune", "variants", "with_kind"]
