"""crazyflow (JAX) timed on this machine, for the side-by-side figures of ``benchmarks/run.py``.

Runs in its own environment (crazyflow pulls in JAX, MuJoCo, flax and casadi, about 1.3 GB):
``make bench`` creates ``.venv-crazyflow`` and calls this script there as a subprocess; it
prints one JSON object on its last line. The workload is crazyflow's own: its default
(first-principles) dynamics at 500 Hz under its state controller, every world commanded to
hover at 0.5 m, as in its README; ``n_worlds`` independent worlds of one drone each.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from importlib import metadata

import numpy as np


def bench(n_worlds: int, steps: int, repeats: int) -> dict:
    import jax
    from crazyflow.sim import Sim

    sim = Sim(n_worlds=n_worlds, n_drones=1, control="state", freq=500)
    cmd = np.zeros((n_worlds, 1, 16))
    cmd[..., 2] = 0.5  # hover at 0.5 m
    cmd[..., 12] = 1.0  # identity attitude quaternion (x, y, z, w)
    t = time.perf_counter()
    sim.reset()
    sim.state_control(cmd)
    sim.step(steps)  # compiles the step pipeline for this n_steps
    jax.block_until_ready(sim.data)
    first = time.perf_counter() - t
    ts = []
    for _ in range(repeats):
        sim.reset()
        sim.state_control(cmd)
        jax.block_until_ready(sim.data)
        t = time.perf_counter()
        sim.step(steps)
        jax.block_until_ready(sim.data)
        ts.append(time.perf_counter() - t)
    z = np.asarray(sim.data.states.pos)[:, 0, 2]
    return {"n_worlds": n_worlds, "steps": steps, "median_s": statistics.median(ts), "min_s": min(ts),
            "max_s": max(ts), "repeats": repeats, "first_call_s": first,
            "vehicle_steps_per_s": n_worlds * steps / statistics.median(ts),
            "all_finite": bool(np.all(np.isfinite(z))), "z_median_m": float(np.median(z))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    import jax

    rows = [bench(1, 1000 if a.quick else 2000, 3), bench(1000, 250 if a.quick else 500, 3)]
    if not a.quick:
        rows.append(bench(10_000, 100, 3))
    out = {"available": True, "crazyflow": metadata.version("crazyflow"), "jax": jax.__version__,
           "device": str(jax.devices()[0]), "rows": rows}
    sys.stdout.write(json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
