"""Paired A/B timing of the working tree against another commit, on one machine, in one process.

Usage: python benchmarks/ab.py REF [--rounds N]

The machines this project runs on change speed from minute to minute (a fixed Python loop
took 0.65 s and 1.30 s within one ``make bench``), so figures from separate runs cannot
resolve a change of a few percent. Here the code of REF (checked out into a temporary git
worktree and imported as the package ``formflight_ref``) and the working tree's
``formflight`` run alternately, in the same process, on the same scenarios; each pair
gives a time ratio, and the median ratio with its interquartile range is the result.
Workloads: one experiment-1 run (5 s, full recording), experiment 2 (50 s, full
recording) and a batch of 100 randomised experiment-1 runs (end points only). Both
versions compile first (cold caches cost up to a minute each).
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import run as bench  # noqa: E402


def load_package(name: str, src: Path):
    """Import the package at ``src/formflight`` under the name ``name`` (its relative imports follow)."""
    spec = importlib.util.spec_from_file_location(name, src / "formflight" / "__init__.py",
                                                  submodule_search_locations=[str(src / "formflight")])
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def workloads(ff) -> dict:
    """name -> (callable, vehicle-steps) for one version of the package (the scenarios of
    ``make bench``, built by that version)."""
    circle = bench.circle_nststsm(t_final=5.0, pkg=ff)
    formation = bench.formation_scenario(pkg=ff)
    runs = bench.monte_carlo(100, pkg=ff)
    return {"experiment 1, one run": (lambda: ff.simulate(circle), circle.sim.n_steps),
            "experiment 2, 50 s": (lambda: ff.simulate(formation), 3 * formation.sim.n_steps),
            "batch of 100 runs": (lambda: ff.simulate_batch(runs), 100 * runs[0].sim.n_steps)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ref", help="the commit to compare against (e.g. HEAD~3, a tag, a hash)")
    ap.add_argument("--rounds", type=int, default=10, help="pairs per workload (default 10)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "ref"
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), a.ref], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            ref = load_package("formflight_ref", tree / "src")
            import formflight as new

            w_ref, w_new = workloads(ref), workloads(new)
            for name in w_new:
                w_ref[name][0]()
                w_new[name][0]()  # compile / warm both
                t_ref, t_new = [], []
                for r in range(a.rounds):
                    order = ((w_ref, t_ref), (w_new, t_new)) if r % 2 == 0 else ((w_new, t_new), (w_ref, t_ref))
                    for w, acc in order:
                        t = time.perf_counter()
                        w[name][0]()
                        acc.append(time.perf_counter() - t)
                ratio = [x / y for x, y in zip(t_ref, t_new)]
                q = statistics.quantiles(ratio, n=4)
                vs = w_new[name][1]
                print(f"{name}: working tree {statistics.median(ratio):.3f}x the speed of {a.ref} "
                      f"(interquartile {q[0]:.3f}-{q[2]:.3f}, {a.rounds} pairs); best {vs / min(t_new):,.0f} "
                      f"against {vs / min(t_ref):,.0f} vehicle-steps/s", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, capture_output=True)


if __name__ == "__main__":
    main()
