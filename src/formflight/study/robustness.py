"""How each law holds up: one factor at a time over a stated grid, every law, seeded.

For a scenario file with one vehicle, each factor of :data:`FACTORS` is set, one at a time, to each
of its levels, by the very ``--set`` overrides a user would give ``formflight run`` (so that a row
is the run ``formflight run SCENARIO --set KEY=VALUE`` gives); each configuration is flown by
NSTSTSM and each baseline (by :func:`formflight.study.experiment.with_kind`, the baselines' gains by
the equal-gains rule). Per run: the convergence time (the position error's norm inside the band
from then on), the steady maximum and RMS error over the second half, the roll torque's sign
changes per second there (chattering), the fraction of control updates the rotors could not give,
and success: no divergence and a steady maximum error within ``bound``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis import metrics as M
from ..core.errors import ConfigError, closest
from ..scenarios import files
from ..sim.engine import simulate
from .experiment import with_kind

#: The laws a study flies by default: NSTSTSM and the baselines that fly the rigid body.
LAWS = ("nststsm", "stsm", "fntsm", "pd", "geometric")


@dataclass(frozen=True)
class Factor:
    """One factor: its levels, the overrides (scenario keys relative to the vehicle) of a level, and the
    level survival is counted from (``nominal``; None: the first level, for a factor that only grows)."""

    name: str
    unit: str
    levels: tuple[float, ...]
    overrides: Callable[[float, dict[str, Any]], dict[str, Any]]
    doc: str
    nominal: float | None = None


def _noise(k: float, v: dict[str, Any]) -> dict[str, Any]:
    s = v.get("sensors", {})
    base = {"position_noise": 1e-3, "velocity_noise": 5e-3, "angle_noise": 2e-3, "rate_noise": 1e-2}
    return {"sensors": {n: k * float(s.get(n, base[n]) or base[n]) for n in base}}


def _wind(speed: float, v: dict[str, Any]) -> dict[str, Any]:
    return {"wind": {"mean": [speed, 0.0, 0.0], "turbulence": True}}


def _turbulence(w20: float, v: dict[str, Any]) -> dict[str, Any]:
    mean = list((v.get("wind") or {}).get("mean", [1.0, 0.0, 0.0]))
    return {"wind": {"mean": mean, "turbulence": True, "speed_at_6m": w20}}


def _disturbance(a: float, v: dict[str, Any]) -> dict[str, Any]:
    return {"disturbance": {c: {"kind": "constant", "value": a} for c in ("x", "y", "z")}}


def _loss(fraction: float, v: dict[str, Any], t_fault: float = 0.0) -> dict[str, Any]:
    return {"fault": [{"rotor": 1, "at": t_fault, "kind": "loss", "fraction": fraction}]}


def _params(key: str, value: float, v: dict[str, Any]) -> dict[str, Any]:
    p = v.get("params", "paper")
    table = {"preset": p} if isinstance(p, str) else dict(p)
    table[key] = value
    return {"params": table}


#: The factors and their grids (ten levels each; the first is the nominal or none).
FACTORS: dict[str, Factor] = {f.name: f for f in (
    Factor("motor_time_constant", "s", (0.01, 0.02, 0.04, 0.06, 0.072, 0.09, 0.11, 0.13, 0.16, 0.2),
           lambda x, v: _params("motor_time_constant", x, v),
           "the rotors' motor time constant (the controller's actuator model follows it)"),
    Factor("noise", "x the shipped levels", (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0), _noise,
           "sensor noise, in multiples of 1 mm, 5 mm/s, 2 mrad, 10 mrad/s"),
    Factor("control_period", "ms", (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0),
           lambda ms, v: {}, "the controller's period (sim.control_every steps of sim.dt)"),
    Factor("wind_speed", "m/s", (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0), _wind,
           "a mean wind along x, with the Dryden turbulence of that speed"),
    Factor("turbulence", "m/s at 6 m", (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.7, 10.0, 15.4), _turbulence,
           "the turbulence's intensity by W20 (MIL-F-8785C; 7.7 m/s is its 'light', 15.4 'moderate')"),
    Factor("disturbance", "m/s^2", (0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0), _disturbance,
           "a constant additive acceleration on x, y and z"),
    Factor("mass_error", "fraction", (-0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5),
           lambda e, v: {"model_error": {"mass": e, "inertia": 0.0}}, "the controller's mass off by this fraction",
           nominal=0.0),
    Factor("inertia_error", "fraction", (-0.5, -0.3, -0.1, 0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0),
           lambda e, v: {"model_error": {"mass": 0.0, "inertia": e}}, "the controller's inertia off by this fraction",
           nominal=0.0),
    Factor("rotor_loss", "fraction", (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5),
           lambda f, v: _loss(f, v), "rotor 1 loses this fraction of its thrust from half the run on"),
)}


@dataclass
class Row:
    """One run of a study."""

    factor: str
    level: float
    law: str
    status: str
    success: bool
    convergence_time: float
    steady_max: float
    steady_rms: float
    chattering: float
    saturated_fraction: float
    overrides: dict[str, Any]


def level_overrides(sf: files.ScenarioFile, factor: Factor, level: float) -> dict[str, Any]:
    """The ``--set`` overrides (dotted keys) that put the scenario's vehicle at this level."""
    raw = sf.raw
    v = raw["vehicle"][0] if isinstance(raw.get("vehicle"), list) else raw["vehicle"]
    name = v["name"]
    if factor.name == "control_period":
        dt = float(raw.get("sim", {}).get("dt", 5e-4))
        every = level * 1e-3 / dt
        if abs(every - round(every)) > 1e-9 or round(every) < 1:
            raise ConfigError("robustness.control_period", level, f"a whole number of steps of dt = {dt:g} s")
        return {"sim.control_every": int(round(every))}
    if factor.name == "rotor_loss":
        t_fault = float(raw.get("sim", {}).get("t_final", 20.0)) / 2
        return {f"vehicle.{name}.{k}": val for k, val in _loss(level, v, t_fault).items()}
    return {f"vehicle.{name}.{k}": val for k, val in factor.overrides(level, v).items()}


def _metrics(res, law: str, factor: str, level: float, band: float, bound: float, overrides) -> Row:
    t = res.time
    e = np.linalg.norm(res.signal("position_error"), axis=1)
    ok = bool(np.all(np.isfinite(e))) and res.ok
    t_half = t[-1] / 2
    conv = M.convergence_time(t, np.where(np.isfinite(e), e, np.inf), band) if ok else math.nan
    smax, srms = M.steady_state_error(t, e, t_half) if ok else (math.nan, math.nan)
    torque = res.signal("torques")[:, 0]
    chat = M.chattering(t, torque, t_half)[0] if ok else math.nan
    s = res.summary.get(res.vehicles[0], {})
    sat = s.get("saturated_updates", 0) / max(1, s.get("control_updates", 1))
    return Row(factor, float(level), law, res.status, ok and smax <= bound, conv, smax, srms, chat, float(sat),
               overrides)


def run_robustness(sf: files.ScenarioFile, factors: Sequence[str] | None = None, laws: Sequence[str] | None = None,
                   levels: int | None = None, bound: float = 0.1, threads: int = 2,
                   progress: Callable[[float], None] | None = None) -> list[Row]:
    """Every run of the study (module docstring) of the scenario file ``sf``.

    Parameters
    ----------
    factors : names from :data:`FACTORS` (default all)
    laws : built-in or registered law names (default :data:`LAWS`)
    levels : the first ``levels`` of each factor's grid (default all ten)
    bound : the steady maximum position error (m) within which a run succeeds
    threads : runs flown at once (the flight loop releases the GIL)
    """
    if len(sf.scenario.vehicles) != 1:
        raise ConfigError("scenario", sf.name, "a scenario with one vehicle (the study varies one vehicle)")
    names = list(FACTORS) if factors is None else list(factors)
    for n in names:
        if n not in FACTORS:
            raise ConfigError("robustness.factor", n, f"one of {list(FACTORS)}", closest(n, FACTORS))
    laws = list(LAWS if laws is None else laws)
    band = float(sf.analysis.get("band", 0.02))
    jobs = []
    for n in names:
        grid = FACTORS[n].levels[:levels] if levels else FACTORS[n].levels
        for level in grid:
            over = level_overrides(sf, FACTORS[n], level)
            raw = copy.deepcopy(sf.raw)
            for k, val in over.items():
                files.apply_override(raw, k, val)
            base = files.build(raw, sf.source).scenario
            for law in laws:
                jobs.append((n, level, law, over, base))

    def fly(job) -> Row:
        n, level, law, over, base = job
        kinds = base.vehicles[0].controller.kind
        s = base if law == getattr(kinds, "value", None) else with_kind(base, law)
        return _metrics(simulate(s), law, n, level, band, bound, over)

    rows: list[Row] = []
    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        for k, row in enumerate(pool.map(fly, jobs)):
            rows.append(row)
            if progress is not None:
                progress((k + 1) / len(jobs))
    return rows


def survival(rows: Sequence[Row]) -> dict[str, dict[str, Any]]:
    """Per law and factor, the levels every run succeeds over, counted from the factor's nominal level
    (:attr:`Factor.nominal`, else its first): the largest such level, or for a factor with a nominal
    level inside its grid the range ``[lowest, highest]``; None where the nominal level fails already."""
    out: dict[str, dict[str, Any]] = {}
    for law in dict.fromkeys(r.law for r in rows):
        out[law] = {}
        for factor in dict.fromkeys(r.factor for r in rows):
            mine = sorted((r for r in rows if r.law == law and r.factor == factor), key=lambda r: r.level)
            nominal = FACTORS[factor].nominal if factor in FACTORS else None
            start = 0 if nominal is None else min(range(len(mine)), key=lambda k: abs(mine[k].level - nominal))
            if not mine[start].success:
                out[law][factor] = None
                continue
            hi = start
            while hi + 1 < len(mine) and mine[hi + 1].success:
                hi += 1
            lo = start
            while lo > 0 and mine[lo - 1].success:
                lo -= 1
            out[law][factor] = mine[hi].level if nominal is None else [mine[lo].level, mine[hi].level]
    return out


def survival_table(rows: Sequence[Row]) -> tuple[list[str], list[list[str]]]:
    """:func:`survival` as a table: a law per row, a factor per column ("up to x", "lo to hi", or
    "fails at its nominal level")."""
    surv = survival(rows)
    factors = list(dict.fromkeys(r.factor for r in rows))

    def cell(v):
        if v is None:
            return "fails at its nominal level"
        return f"{v[0]:g} to {v[1]:g}" if isinstance(v, list) else f"up to {v:g}"

    head = ["law"] + [f"{f} ({FACTORS[f].unit})" for f in factors]
    return head, [[law] + [cell(surv[law][f]) for f in factors] for law in surv]


def table(rows: Sequence[Row], factor: str, field: str = "steady_rms", scale: float = 1e3) -> list[list[str]]:
    """Rows of a table of one factor: a law per row, a level per column, ``field`` (x scale) or 'fails'."""
    levels = list(dict.fromkeys(r.level for r in rows if r.factor == factor))
    out = [["law"] + [f"{x:g}" for x in levels]]
    for law in dict.fromkeys(r.law for r in rows):
        line = [law]
        for x in levels:
            r = next((r for r in rows if r.factor == factor and r.law == law and r.level == x), None)
            line.append("-" if r is None else f"{getattr(r, field) * scale:.3g}" if r.success else "fails")
        out.append(line)
    return out


def write_robustness(rows: Sequence[Row], sf: files.ScenarioFile, out, *, figures: bool = True,
                     force: bool = False, bound: float = 0.1) -> list:
    """The study's outputs into ``out`` (staged: whole or not at all): ``rows.parquet`` (``rows.csv``
    without pyarrow), ``tables/<factor>.md``/``.csv`` (steady RMS in mm per law and level, "fails" where a
    run did not succeed), ``survival.json`` and ``survival.md`` (per law, the largest level of each
    factor up to which every run succeeds), ``figures/<factor>.png``."""
    import json

    from ..analysis import figures as F
    from ..analysis import tables as T
    from .outputs import staging

    written: list = []
    surv = survival(rows)
    with staging(out, force) as tmp:
        cols = {k: [getattr(r, k) for r in rows] for k in Row.__dataclass_fields__ if k != "overrides"}
        cols["overrides"] = [json.dumps(r.overrides, sort_keys=True) for r in rows]
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.table(cols), tmp / "rows.parquet")
            written.append(tmp / "rows.parquet")
        except ImportError:
            import csv

            with open(tmp / "rows.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(list(cols))
                w.writerows(zip(*cols.values()))
            written.append(tmp / "rows.csv")
        factors = list(dict.fromkeys(r.factor for r in rows))
        tabs = {}
        for f in factors:
            t = table(rows, f)
            tabs[f] = (t[0], t[1:])
        T.write(tabs, tmp / "tables", written)
        (tmp / "survival.json").write_text(json.dumps({"scenario": sf.name, "bound_m": bound, "survival": surv},
                                                      indent=2) + "\n")
        (tmp / "survival.md").write_text(T.markdown(*survival_table(rows)))
        if figures:
            for f in factors:
                F.robustness_curves(rows, f, FACTORS[f].unit, f"{sf.name}: {FACTORS[f].doc}", tmp / "figures", f,
                                    written)
    return written
