"""SHA-256 over the recordings of the paper's experiments, a scalar batch, a batch on the lanes and
the step-by-step controller: one line that changes when any recorded bit does.

Usage: python tools/recording_digest.py [--quick]

A refactoring that claims to change no result prints the same digests before and after. The
workloads: experiment 1 (``paper-circle``) and its disturbed variant, experiment 2
(``paper-formation``, on one thread and split over three), four randomised circle runs on the
scalar kernel, 64 on the lanes (5 s each, full recording) and 500 calls of the step-by-step
controller flying the circle.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import json

import numpy as np

import formflight as ff


def _first(modules, name):
    for module in modules:
        try:
            return getattr(importlib.import_module(module), name)
        except ImportError:
            continue
    raise ImportError(name)


def _load(name: str, overrides: dict):
    # the layered package's loader, or (for commits before the layers, such as 3ee18f6) the flat one
    for module in (".".join(("formflight", "scenarios", "files")), ".".join(("formflight", "scenario_file"))):
        try:
            return importlib.import_module(module).load(name, overrides).scenario
        except (ImportError, AttributeError):
            continue
    raise ImportError("no scenario loader found")


def _randomised(n: int, t_final: float):
    base = _load("paper-circle", {"sim.t_final": t_final})
    v0 = base.vehicles[0]
    out = []
    for child in np.random.SeedSequence(2026).spawn(n):
        rng = np.random.default_rng(child)
        v = v0.replace(position=tuple(rng.uniform(-0.2, 0.2, 3)), disturbance=ff.constant(0.5 * rng.uniform(0.8, 1.2)),
                       params=ff.PAPER.replace(mass=2.0 * rng.uniform(0.8, 1.2)), model=ff.PAPER)
        out.append(base.replace(vehicles=(v,), seed=int(child.generate_state(1)[0])))
    return out


def _stepper(steps: int) -> np.ndarray:
    TrackingController = _first((".".join(("formflight", "sim", "stepwise")), ".".join(("formflight", "stepper"))),
                                "TrackingController")
    plant_rhs = _first((".".join(("formflight", "model", "dynamics")), ".".join(("formflight", "dynamics"))), "plant_rhs")
    circle = ff.circle

    ctrl, ref, x, dt, dist = TrackingController(), circle(), np.zeros(12), 1e-3, np.full(6, 0.5)
    out = np.empty((steps, 4))
    for k in range(steps):
        u = out[k] = ctrl.update(k * dt, x, ref)
        k1 = plant_rhs(x, u, dist, ff.PAPER)
        k2 = plant_rhs(x + dt / 2 * k1, u, dist, ff.PAPER)
        k3 = plant_rhs(x + dt / 2 * k2, u, dist, ff.PAPER)
        k4 = plant_rhs(x + dt * k3, u, dist, ff.PAPER)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return out


#: The states every commit since the layers records (later ones add states after them, zero where unused).
COMMON_STATES = 55


def _digest(runs) -> str:
    h = hashlib.sha256()
    for r in runs:
        h.update(np.ascontiguousarray(r.state[:, :, :COMMON_STATES]).tobytes())
        h.update(np.ascontiguousarray(r.aux).tobytes())
        h.update(json.dumps(r.summary, sort_keys=True).encode())
        h.update(r.message.encode())
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s runs instead of the shipped lengths")
    a = ap.parse_args()
    t = {"sim.t_final": 2.0} if a.quick else {}
    lines = {
        "experiment 1": _digest([ff.simulate(_load("paper-circle", t))]),
        "experiment 1 disturbed": _digest([ff.simulate(_load("paper-circle-disturbed", t))]),
        "experiment 2, one thread": _digest([ff.simulate(_load("paper-formation", t), threads=1)]),
        "experiment 2, three threads": _digest([ff.simulate(_load("paper-formation", t), threads=3)]),
        "batch of 4, scalar": _digest(ff.simulate_batch(_randomised(4, 5.0), lanes=False).runs),
        "batch of 64, lanes": _digest(ff.simulate_batch(_randomised(64, 5.0), lanes=True).runs),
    }
    h = hashlib.sha256(np.ascontiguousarray(_stepper(500)).tobytes())
    lines["step-by-step controller"] = h.hexdigest()[:16]
    for k, v in lines.items():
        print(f"{k:30s} {v}")


if __name__ == "__main__":
    main()
