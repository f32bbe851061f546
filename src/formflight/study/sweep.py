"""Monte-Carlo sweeps: thousands of runs of one scenario, each drawn from stated distributions
(``formflight sweep SCENARIO --runs N --seed S --vary KEY=DISTRIBUTION ... --out DIR``).

**Draws.** Run ``k`` (0, 1, ...) draws each ``--vary`` key, in the order given, from its own random
stream ``numpy.random.default_rng(SeedSequence([seed, k]))``: a run's parameters depend on the seed and
its index only, never on which runs came before it, how they were batched or which worker ran them.

| distribution | draws |
|---|---|
| ``uniform(LO,HI)`` | uniformly in [LO, HI) |
| ``normal(MU,SIGMA)`` | Gaussian |
| ``loguniform(LO,HI)`` | ``exp`` of a uniform draw in [ln LO, ln HI), 0 < LO < HI |
| ``choice(A,B,...)`` | one of the values (each read as TOML: numbers, true/false, else text), equally likely |

A key is any scenario key ``formflight run --set`` takes (``vehicle.0.params.mass``,
``vehicle.uav.disturbance.x.value``, ``formation.spacing``, ...); each draw overrides it as ``--set``
would, and the file is validated again, so a value out of range is refused with its key.

**Runs.** Runs of the same shape go through :func:`formflight.sim.engine.simulate_batch` in batches,
recording only their end points and the kernel's online summary (convergence time, steady error,
peaks); the SIMD lanes wherever the scenario fits them, else the scalar kernel, decided per run (so that
a run's result does not depend on its batch-mates). One row per run: its index, the drawn values, its
status, success (no divergence, every vehicle's steady maximum error within ``bound``) and, per
vehicle, the online summary's figures.

**Resuming.** Each finished batch is written at once (``parts/``); the same command again continues
where it stopped, recomputing nothing, and the finished folder holds ``rows.parquet`` (all rows by run
index), ``summary.json``, ``summary.md`` and the figures. A folder of another sweep is refused.

**Where.** Local cores by default (each batch on every core), or a Dask cluster
(``dask.distributed``): a scheduler's address, or a ``LocalCluster`` of N worker processes, each batch a
task. The rows are the same either way (tested).
"""

from __future__ import annotations

import copy
import json
import math
import re
import time
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import ConfigError, closest
from ..scenarios import files
from ..sim.result import atomic_path

#: The distributions ``--vary`` takes, and how many numbers each needs.
DISTRIBUTIONS = {"uniform": 2, "normal": 2, "loguniform": 2, "choice": None}
#: Runs per batch: each batch is one call of the batched engine (and one Dask task).
BATCH = 256
SWEEP_FILE = "sweep.json"


@dataclass(frozen=True)
class Vary:
    """One ``--vary KEY=DISTRIBUTION``."""

    key: str
    kind: str
    args: tuple

    @property
    def text(self) -> str:
        return f"{self.key}={self.kind}({','.join(str(a) for a in self.args)})"

    def draw(self, rng: np.random.Generator):
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.args[0]), math.log(self.args[1]))))
        return self.args[int(rng.integers(len(self.args)))]


def _value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _split_top(body: str) -> list[str]:
    """``body`` split at the commas outside brackets and quotes (a choice may be a list: ``[0, 0, 1]``)."""
    parts, depth, quote, cur = [], 0, None, ""
    for ch in body:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
            continue
        cur += ch
    parts.append(cur.strip())
    return parts


def parse_vary(text: str) -> Vary:
    """``KEY=KIND(ARGS)`` as a :class:`Vary`; a ConfigError naming ``--vary`` and what is allowed."""
    allowed = "KEY=uniform(LO,HI), normal(MU,SIGMA), loguniform(LO,HI) or choice(A,B,...)"
    m = re.fullmatch(r"\s*([^=\s]+)\s*=\s*([a-z]+)\s*\((.*)\)\s*", text)
    if not m:
        raise ConfigError("--vary", text, allowed)
    key, kind, body = m.groups()
    if kind not in DISTRIBUTIONS:
        raise ConfigError("--vary", text, allowed, closest(kind, DISTRIBUTIONS))
    parts = _split_top(body) if body.strip() else []
    if kind == "choice":
        if not parts:
            raise ConfigError("--vary", text, "choice(A,B,...) with at least one value")
        return Vary(key, kind, tuple(_value(p) for p in parts))
    try:
        nums = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError("--vary", text, f"{kind}(two numbers)") from None
    if len(nums) != 2 or not all(math.isfinite(x) for x in nums):
        raise ConfigError("--vary", text, f"{kind}(two finite numbers)")
    a, b = nums
    if kind in ("uniform", "loguniform") and not a < b:
        raise ConfigError("--vary", text, f"{kind}(LO,HI) with LO < HI")
    if kind == "loguniform" and a <= 0:
        raise ConfigError("--vary", text, "loguniform(LO,HI) with 0 < LO")
    if kind == "normal" and b < 0:
        raise ConfigError("--vary", text, "normal(MU,SIGMA) with SIGMA >= 0")
    return Vary(key, kind, nums)


def run_seed(seed: int, k: int) -> int:
    """Run k's scenario seed (its sensors' noise, its turbulence, its links' losses): from
    ``SeedSequence([seed, k, 1])``, a stream apart from its draws'."""
    return int(np.random.SeedSequence([seed, k, 1]).generate_state(1, dtype=np.uint32)[0])


def draws(varies: Sequence[Vary], seed: int, k: int) -> dict[str, Any]:
    """Run k's values of the varied keys (module docstring: its own stream from ``[seed, k]``)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, k]))
    return {v.key: v.draw(rng) for v in varies}


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep is: the scenario file (and overrides), its law, the draws and the success bound."""

    scenario: str
    runs: int
    seed: int
    varies: tuple[Vary, ...]
    law: str | None = None
    bound: float = 0.1
    overrides: tuple[tuple[str, Any], ...] = ()

    def to_json(self) -> dict:
        return {"scenario": self.scenario, "runs": self.runs, "seed": self.seed,
                "vary": [{"key": v.key, "kind": v.kind, "args": list(v.args), "text": v.text} for v in self.varies],
                "law": self.law, "bound": self.bound, "set": [[k, v] for k, v in self.overrides]}

    def same_sweep(self, other: dict) -> bool:
        """Whether a folder's ``sweep.json`` is this sweep's (its run count may differ: a sweep grows)."""
        mine = self.to_json()
        return {k: v for k, v in mine.items() if k != "runs"} == {k: v for k, v in other.items() if k != "runs"}


def _base(spec: SweepSpec) -> files.ScenarioFile:
    sf = files.load(spec.scenario, dict(spec.overrides))
    if spec.law is not None:
        own = sf.scenario.vehicles[0].controller.kind.value
        if spec.law != own and spec.law not in sf.compare:
            raise ConfigError("--law", spec.law, f"the scenario's own law ({own!r}) or one of its compare list "
                              f"{sf.compare}")
    return sf


def scenario_of(spec: SweepSpec, sf: files.ScenarioFile, k: int):
    """Run k's scenario: the file with run k's draws applied as ``--set`` overrides, its law, its
    recording reduced to the end points (the online summary is what the rows hold)."""
    from .experiment import with_kind

    values = draws(spec.varies, spec.seed, k)
    if "seed" not in values:  # each run its own noise, wind and link losses: a seed of its own from [seed, k]
        values = {**values, "seed": run_seed(spec.seed, k)}
    try:
        raw = files.apply_overrides(copy.deepcopy(sf.raw), values)
    except ConfigError as err:
        raise ConfigError("--vary", values, str(err)) from None
    s = files.build(raw, sf.source).scenario
    if spec.law is not None and spec.law != s.vehicles[0].controller.kind.value:
        s = with_kind(s, spec.law)
    return values, s.with_sim(record_every=s.sim.n_steps)


def _row(k: int, values: dict, res, bound: float) -> dict[str, Any]:
    row: dict[str, Any] = {"run": k, "seed": res.seed, **{f"vary.{key}": v for key, v in values.items() if key != "seed"},
                           "status": res.status, "diverged_at": res.diverged_at}
    ok = res.ok
    for v, s in res.summary.items():
        conv = [c for c in s["convergence_time"].values()]
        row[f"{v}.convergence_time"] = max(conv) if all(math.isfinite(c) for c in conv) else math.nan
        row[f"{v}.steady_max"] = s["steady_max"]
        row[f"{v}.steady_rms"] = s["steady_rms"]
        row[f"{v}.attitude_steady_max"] = s["attitude_steady_max"]
        row[f"{v}.peak_thrust"] = s["peak_thrust"]
        ok = ok and math.isfinite(s["steady_max"]) and s["steady_max"] <= bound
    row["success"] = bool(ok)
    return row


def run_batch(spec_json: dict, indices: Sequence[int], threads: int | None = None) -> list[dict[str, Any]]:
    """The rows of the runs ``indices`` of the sweep ``spec_json`` (:meth:`SweepSpec.to_json`): a Dask
    task, or the local loop's unit. Runs of one shape and kernel go through the batched engine together."""
    from ..sim.engine import lanes_unfit, simulate_batch
    from ..sim.packing import pack, shape_key

    spec = spec_from_json(spec_json)
    sf = _base(spec)
    made = [(k, *scenario_of(spec, sf, k)) for k in indices]
    groups: dict[tuple, list] = {}
    for k, values, s in made:
        fits = not lanes_unfit(pack([s]))
        groups.setdefault((shape_key(s), fits), []).append((k, values, s))
    rows = []
    for (_, fits), members in groups.items():
        batch = simulate_batch([s for _, _, s in members], lanes=fits, threads=threads)
        rows += [_row(k, values, res, spec.bound) for (k, values, _), res in zip(members, batch.runs)]
    return sorted(rows, key=lambda r: r["run"])


def spec_from_json(d: dict) -> SweepSpec:
    """The :class:`SweepSpec` of :meth:`SweepSpec.to_json` (the drawn values' types kept: a choice of
    ``true`` stays a boolean, of ``"a,b"`` one string)."""
    varies = tuple(Vary(v["key"], v["kind"], tuple(v["args"])) for v in d["vary"])
    return SweepSpec(d["scenario"], int(d["runs"]), int(d["seed"]), varies, d.get("law"), float(d.get("bound", 0.1)),
                     tuple((k, v) for k, v in d.get("set", [])))


def _read_parts(parts: Path) -> list[dict[str, Any]]:
    rows = []
    for p in sorted(parts.glob("part-*.json")):
        rows += json.loads(p.read_text())
    return rows


def _write_part(parts: Path, rows: list[dict[str, Any]]) -> None:
    first, last = rows[0]["run"], rows[-1]["run"]
    with atomic_path(parts / f"part-{first:09d}-{last:09d}.json") as tmp:
        tmp.write_text(json.dumps(rows))


def run_sweep(spec: SweepSpec, out: Path, *, scheduler: str | None = None, workers: int | None = None,
              batch: int = BATCH, progress: Callable[[int, int, float], None] | None = None) -> dict:
    """Run (or continue) the sweep into ``out`` and write its rows, summary and figures.

    Parameters
    ----------
    scheduler : str, optional
        A Dask scheduler's address (``tcp://host:8786``).
    workers : int, optional
        Without a scheduler: a Dask ``LocalCluster`` of this many worker processes (one thread each).
        Neither: the local cores, each batch on all of them.
    progress : callable, optional
        ``progress(done, total, elapsed_s)`` after each batch.

    Returns
    -------
    dict
        The summary (also in ``summary.json``).
    """
    out = Path(out)
    if spec.runs < 1:
        raise ConfigError("--runs", spec.runs, "at least 1 run")
    sf = _base(spec)  # the scenario and the law, checked before anything is written
    for k in range(min(spec.runs, 2)):
        scenario_of(spec, sf, k)  # the draws' keys and values, checked too
    parts = out / "parts"
    meta_path = out / SWEEP_FILE
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        if not spec.same_sweep(old):
            raise ConfigError("--out", str(out), "a new folder, or one of the same sweep (scenario, seed, --vary, --law, "
                              f"--bound, --set) to continue it; it holds: {old}")
    elif out.exists() and any(out.iterdir()):
        raise ConfigError("--out", str(out), "a new or empty folder, or the folder of this same sweep to continue it")
    parts.mkdir(parents=True, exist_ok=True)
    with atomic_path(meta_path) as tmp:
        tmp.write_text(json.dumps(spec.to_json(), indent=1))
    done = {r["run"] for r in _read_parts(parts)}
    todo = [k for k in range(spec.runs) if k not in done]
    chunks = [todo[i:i + batch] for i in range(0, len(todo), batch)]
    t0 = time.perf_counter()
    finished = len(done & set(range(spec.runs)))
    spec_json = spec.to_json()
    if scheduler is None and workers is None:
        for chunk in chunks:
            rows = run_batch(spec_json, chunk)
            _write_part(parts, rows)
            finished += len(rows)
            if progress:
                progress(finished, spec.runs, time.perf_counter() - t0)
    elif chunks:
        _on_dask(spec_json, chunks, parts, scheduler, workers,
                 lambda n: progress(finished + n, spec.runs, time.perf_counter() - t0) if progress else None)
    rows = [r for r in _read_parts(parts) if r["run"] < spec.runs]
    rows.sort(key=lambda r: r["run"])
    return write_outputs(spec, rows, out)


def _on_dask(spec_json, chunks, parts: Path, scheduler, workers, progress) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as err:
        raise ConfigError("--scheduler" if scheduler else "--workers", scheduler or workers,
                          "dask.distributed installed (pip install 'formflight[cluster]')") from err
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(scheduler if scheduler is not None else cluster)
    try:
        futures = [client.submit(run_batch, spec_json, chunk, 1, pure=False) for chunk in chunks]
        n = 0
        for fut in as_completed(futures):
            rows = fut.result()
            _write_part(parts, rows)
            n += len(rows)
            if progress:
                progress(n)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def summarise(spec: SweepSpec, rows: list[dict[str, Any]]) -> dict:
    """Success rate, percentiles of convergence time and steady error (first vehicle, and the worst vehicle
    of each run), and the worst runs by their parameters."""
    n = len(rows)
    vehicles = sorted({c.rsplit(".", 1)[0] for r in rows for c in r if c.endswith(".steady_max")})

    steady = [[r[f"{v}.steady_max"] for v in vehicles if f"{v}.steady_max" in r] for r in rows]
    worst_steady = np.array([math.nan if not c or any(math.isnan(x) for x in c) else max(c) for c in steady])
    conv = [[r[f"{v}.convergence_time"] for v in vehicles if f"{v}.convergence_time" in r] for r in rows]
    worst_conv = np.array([math.nan if not c or any(math.isnan(x) for x in c) else max(c) for c in conv])  # nan: never

    def pct(a):
        a = a[np.isfinite(a)]
        return {f"p{q}": float(np.percentile(a, q)) for q in (5, 25, 50, 75, 95, 99)} if a.size else None

    success = np.array([r["success"] for r in rows], dtype=bool)
    bad = sorted(range(n), key=lambda i: (rows[i]["status"] == "ok", -np.nan_to_num(worst_steady[i], nan=np.inf)))
    return {"sweep": spec.to_json(), "runs": n, "succeeded": int(success.sum()), "success_rate": float(success.mean()),
            "diverged": int(sum(r["status"] != "ok" for r in rows)),
            "never_converged": int(np.isnan(worst_conv).sum()),
            "convergence_time_s": pct(worst_conv), "steady_max_m": pct(worst_steady),
            "worst_runs": [{"run": rows[i]["run"], "status": rows[i]["status"],
                            "steady_max_m": float(worst_steady[i]),
                            "values": {k[len("vary."):]: v for k, v in rows[i].items() if k.startswith("vary.")}}
                           for i in bad[:5]]}


def write_outputs(spec: SweepSpec, rows: list[dict[str, Any]], out: Path) -> dict:
    """``rows.parquet`` (``rows.json`` where pyarrow is not installed), ``summary.json``, ``summary.md``
    and, with matplotlib, ``figures/cdf.png``."""
    summary = summarise(spec, rows)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        with atomic_path(out / "rows.json") as tmp:
            tmp.write_text(json.dumps(rows))
    else:
        columns = list(dict.fromkeys(c for r in rows for c in r))  # every run's columns (a varied formation size)
        table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
        with atomic_path(out / "rows.parquet") as tmp:
            pq.write_table(table, tmp)
    with atomic_path(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    with atomic_path(out / "summary.md") as tmp:
        tmp.write_text(summary_markdown(summary))
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return summary
    _cdf_figure(rows, out / "figures", spec)
    return summary


def summary_markdown(s: dict) -> str:
    sw = s["sweep"]
    lines = [f"# Sweep of {sw['scenario']}: {s['runs']} runs, seed {sw['seed']}", "",
             "Varied: " + ", ".join(f"`{v['text']}`" for v in sw["vary"]) + (f"; law {sw['law']}" if sw["law"] else ""), "",
             f"- succeeded (no divergence, steady maximum error within {sw['bound']:g} m): {s['succeeded']} of "
             f"{s['runs']} ({s['success_rate']:.1%}); diverged: {s['diverged']}; never inside the band: "
             f"{s['never_converged']}", ""]
    for key, label, unit in (("convergence_time_s", "convergence time (the slowest axis and vehicle)", "s"),
                             ("steady_max_m", "steady maximum error (the worst vehicle)", "m")):
        p = s[key]
        if p:
            lines.append(f"- {label}, {unit}: " + ", ".join(f"{q} {v:.4g}" for q, v in p.items()))
    lines += ["", "| worst runs | status | steady max (m) | values |", "|---|---|---|---|"]
    for w in s["worst_runs"]:
        vals = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in w["values"].items())
        lines.append(f"| {w['run']} | {w['status']} | {w['steady_max_m']:.4g} | {vals} |")
    return "\n".join(lines) + "\n"


def _cdf_figure(rows, out: Path, spec: SweepSpec) -> None:
    from ..analysis.figures import _plt, save

    plt = _plt()
    vehicles = sorted({c.rsplit(".", 1)[0] for r in rows for c in r if c.endswith(".steady_max")})
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, (suffix, label) in zip(axes, ((".convergence_time", "convergence time (s)"),
                                          (".steady_max", "steady maximum error (m)"))):
        for v in vehicles:
            a = np.sort(np.array([r.get(v + suffix, math.nan) for r in rows], dtype=float))
            a = a[np.isfinite(a)]
            if a.size:
                ax.step(a, np.arange(1, a.size + 1) / len(rows), where="post", label=v)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs")
        if suffix == ".steady_max":
            ax.set_xscale("log")
        ax.legend(fontsize=7)
    fig.suptitle(f"Sweep of {spec.scenario}: {len(rows)} runs, seed {spec.seed}")
    save(fig, out, "cdf", [])
