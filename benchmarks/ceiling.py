"""This machine's limit for the closed loop, and how near each workload comes to it.

Two parts:

1. **Throughput of the operations the loop is made of**, one core, scalar and in SIMD lanes: a
   multiply and an add (fused where the kernel's ``contract`` option lets LLVM fuse them, as in the
   kernel), a division, a square root, ``pow`` (libm; in lanes ``formflight.sim.vecmath.power``),
   ``sin`` and ``cos`` (libm; in lanes ``vecmath.sin_cos``), ``asin`` and ``atan`` (libm in both: the
   lanes call them per lane). Each is a compiled loop over 16 independent values (the lanes'
   layout: independent chains, so that the figure is throughput, not latency), in ns per operation.
2. **The operations of one vehicle-step**, counted by ``benchmarks/op_count.py`` as the kernel's own
   code runs them (JIT off, on numbers that count what is done on them) at one instant of
   paper-circle-disturbed, so that the observer works: two time-cache fills, one controller update,
   four derivative evaluations and RK4's sums.

The ceiling is then one vehicle-step every ``sum(count x ns per op)``, scalar or in lanes, per core.
Each workload of ``make bench`` is reported as a fraction of the ceiling of the cores it ran on. The
ceiling counts arithmetic only: loads and stores, branches, integer work and the records are what
the rest of the time goes to.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
N_VALUES = 16  # the lanes' group
REPEAT = 200_000  # passes over the 16 values: 3.2 million operations a measurement


def _kernels():
    """The compiled measurement loops (built on first use: importing this module compiles nothing)."""
    import numba

    from formflight.core.jit import OPTIONS
    from formflight.sim.vecmath import power, prefer_512_bit_vectors, sin_cos

    opts = {k: v for k, v in OPTIONS.items() if k != "cache"}
    nj = numba.njit(**opts)

    @nj
    def fma_scalar(z, n, b, c):  # 8 scalar chains: a loop-carried recurrence is not vectorised
        x0, x1, x2, x3, x4, x5, x6, x7 = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7]
        for _ in range(n):
            x0 = x0 * b + c
            x1 = x1 * b + c
            x2 = x2 * b + c
            x3 = x3 * b + c
            x4 = x4 * b + c
            x5 = x5 * b + c
            x6 = x6 * b + c
            x7 = x7 * b + c
        return x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7

    @nj
    def fma_lanes(z, n, nl, b, c):  # eight multiply-adds a value per load and store: in registers
        prefer_512_bit_vectors()
        for _ in range(n):
            for lane in range(nl):
                x = z[lane]
                x = x * b + c
                x = x * b + c
                x = x * b + c
                x = x * b + c
                x = x * b + c
                x = x * b + c
                x = x * b + c
                x = x * b + c
                z[lane] = x

    @nj
    def divide_scalar(z, n, b):
        x0, x1, x2, x3, x4, x5, x6, x7 = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7]
        for _ in range(n):
            x0 = b / x0
            x1 = b / x1
            x2 = b / x2
            x3 = b / x3
            x4 = b / x4
            x5 = b / x5
            x6 = b / x6
            x7 = b / x7
        return x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7

    @nj
    def divide_lanes(z, n, nl, b):
        prefer_512_bit_vectors()
        for _ in range(n):
            for lane in range(nl):
                z[lane] = b / z[lane]

    @nj
    def sqrt_scalar(z, n, c):
        x0, x1, x2, x3, x4, x5, x6, x7 = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7]
        for _ in range(n):
            x0 = math.sqrt(x0 + c)
            x1 = math.sqrt(x1 + c)
            x2 = math.sqrt(x2 + c)
            x3 = math.sqrt(x3 + c)
            x4 = math.sqrt(x4 + c)
            x5 = math.sqrt(x5 + c)
            x6 = math.sqrt(x6 + c)
            x7 = math.sqrt(x7 + c)
        return x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7

    @nj
    def sqrt_lanes(z, n, nl, c):
        prefer_512_bit_vectors()
        for _ in range(n):
            for lane in range(nl):
                z[lane] = math.sqrt(z[lane] + c)

    @nj
    def pow_scalar(z, n, nl, a, c):  # libm: a call per value, never vectorised
        for _ in range(n):
            for lane in range(nl):
                z[lane] = (z[lane] + c) ** a

    @nj
    def pow_lanes(z, n, nl, a, c):
        prefer_512_bit_vectors()
        for _ in range(n):
            for lane in range(nl):
                z[lane] = power(z[lane] + c, a)

    @nj
    def sincos_scalar(z, n, nl, c):
        for _ in range(n):
            for lane in range(nl):
                x = z[lane]
                z[lane] = c * (math.sin(x) + math.cos(x))

    @nj
    def sincos_lanes(z, n, nl, c):
        prefer_512_bit_vectors()
        for _ in range(n):
            for lane in range(nl):
                s, co = sin_cos(z[lane])
                z[lane] = c * (s + co)

    @nj
    def inverse_trig(z, n, nl, c):  # asin and atan: libm, in the scalar kernel and the lanes alike
        for _ in range(n):
            for lane in range(nl):
                x = z[lane]
                z[lane] = c * (math.asin(0.5 * x) + math.atan(x))

    return {k: v for k, v in locals().items() if callable(v) and hasattr(v, "py_func")}


def _best(fn, args, ops, rounds=5) -> float:
    """ns per operation, the best of ``rounds`` (the first call compiles)."""
    fn(*args)
    best = math.inf
    for _ in range(rounds):
        t = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t)
    return best / ops * 1e9


def _throughputs_here(kind: str, repeat: int) -> dict:
    k = _kernels()
    n = repeat
    b, c = 0.999, 1e-3  # z * b + c stays near 1; b / z alternates; sqrt(z + c) near 1
    if kind == "scalar":  # in a process whose numba vectorises nothing (see throughputs)
        z = lambda: np.linspace(0.3, 0.9, N_VALUES)  # noqa: E731
        ops = n * N_VALUES
        out = {
            "flop": _best(k["fma_scalar"], (z(), n * 2, b, c), n * 2 * 8 * 2),  # 8 chains, a multiply and an add
            "divide": _best(k["divide_scalar"], (z(), n * 2, 1.0), n * 2 * 8),
            "sqrt": _best(k["sqrt_scalar"], (z(), n * 2, c), n * 2 * 8),
            "pow": _best(k["pow_scalar"], (z(), n, N_VALUES, 0.7142857142857143, c), ops),
            "sin_cos_half": _best(k["sincos_scalar"], (z(), n, N_VALUES, 0.7), 2 * ops),
            "inverse_trig": _best(k["inverse_trig"], (z(), n, N_VALUES, 0.5), 2 * ops),
        }
        width = vector_width(k["fma_scalar"])
    else:
        rows = 4 * N_VALUES  # the arithmetic's loops run over several rows of 16 lanes (6 x 16 for a channel's)
        z = lambda: np.linspace(0.3, 0.9, rows)  # noqa: E731
        ops = n * N_VALUES
        out = {
            "flop": _best(k["fma_lanes"], (z(), n, rows, b, c), n * rows * 8 * 2),
            "divide": _best(k["divide_lanes"], (z(), n, rows, 1.0), n * rows),
            "sqrt": _best(k["sqrt_lanes"], (z(), n, rows, c), n * rows),
            "pow": _best(k["pow_lanes"], (z(), n, N_VALUES, 0.7142857142857143, c), ops),
            "sin_cos_half": _best(k["sincos_lanes"], (z(), n, N_VALUES, 0.7), 2 * ops),
            "inverse_trig": _best(k["inverse_trig"], (z(), n, N_VALUES, 0.5), 2 * ops),
        }
        width = vector_width(k["fma_lanes"])
    out["compare"] = out["flop"]  # a compare and select issue like an add
    return {"ns": out, "vector_width_doubles": width}


def throughputs(repeat: int = REPEAT) -> dict:
    """ns per operation of each group, scalar and in lanes (one core), and the vector width of each
    (doubles per multiply instruction, read from the machine code). The scalar figures come from a
    process whose numba vectorises nothing (``NUMBA_SLP_VECTORIZE=0``, ``NUMBA_LOOP_VECTORIZE=0``):
    LLVM would otherwise pack the eight scalar chains into vectors."""
    env = {**os.environ, "NUMBA_SLP_VECTORIZE": "0", "NUMBA_LOOP_VECTORIZE": "0"}
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--scalar", str(repeat)],
                          capture_output=True, text=True, env=env, check=True)
    scalar = json.loads(proc.stdout.strip().splitlines()[-1])
    lanes = _throughputs_here("lanes", repeat)
    return {"scalar_ns": scalar["ns"], "scalar_vector_width_doubles": scalar["vector_width_doubles"],
            "lanes_ns": lanes["ns"], "lanes_vector_width_doubles": lanes["vector_width_doubles"]}


def vector_width(dispatcher) -> int:
    """Doubles per vector instruction of a compiled loop's multiplies (1: scalar), from its assembly."""
    asm = "\n".join(dispatcher.inspect_asm().values())
    for width, reg in ((8, "zmm"), (4, "ymm"), (2, "xmm")):
        if any(("fmadd" in ln or "vmulpd" in ln) and "pd" in ln and f"%{reg}" in ln for ln in asm.splitlines()):
            return width
    return 1


def step_counts(scenario: str = "paper-circle-disturbed", t: float = 10.0) -> dict:
    """The operations of one RK4 vehicle-step (the controller every step), by group
    (:data:`op_count.GROUPS`), from ``op_count.py`` run on the closed-loop state at ``t``."""
    import formflight as ff
    import op_count
    from formflight.scenarios.files import load
    from formflight.sim import layout as L

    res = ff.simulate(load(scenario).scenario)
    k = int(np.searchsorted(res.time, t))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "state.npz"
        np.savez(path, x=res.state[k].reshape(-1), scenario=scenario, overrides=json.dumps({}))
        env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
        proc = subprocess.run([sys.executable, str(HERE / "op_count.py"), str(path)], capture_output=True, text=True,
                              env=env, check=True)
    parts = json.loads(proc.stdout.strip().splitlines()[-1])
    active = L.POSE  # the states a vehicle without a leader integrates
    per_step = {"time_cache": 2, "update": 1, "derivative": 4}
    groups: dict[str, float] = {}
    for part, times in per_step.items():
        for op, n in parts[part].items():
            g = op_count.GROUPS.get(op, "flop")
            groups[g] = groups.get(g, 0) + times * n
    # RK4's stage states (a multiply and an add a state, three stages), its sum (seven a state) and the
    # bound check (two compares a state)
    groups["flop"] = groups.get("flop", 0) + active * (3 * 2 + 7)
    groups["compare"] = groups.get("compare", 0) + active * 2
    return {"scenario": scenario, "at_s": t, "parts": parts, "per_step": per_step, "rk4_states": active,
            "groups": groups}


def ceiling(counts: dict, ns: dict) -> dict:
    """Vehicle-steps per second of one core if it did nothing but the counted arithmetic."""
    cost = {g: n * ns[g] for g, n in counts["groups"].items()}
    total = sum(cost.values())
    return {"ns_per_step": total, "vehicle_steps_per_s": 1e9 / total,
            "share": {g: c / total for g, c in sorted(cost.items(), key=lambda kv: -kv[1])}}


def measure() -> dict:
    tp = throughputs()
    counts = step_counts()
    return {"throughput": tp, "counts": counts, "ceiling_scalar": ceiling(counts, tp["scalar_ns"]),
            "ceiling_lanes": ceiling(counts, tp["lanes_ns"])}


if __name__ == "__main__":
    if sys.argv[1:2] == ["--scalar"]:
        print(json.dumps(_throughputs_here("scalar", int(sys.argv[2]))))
    else:
        sys.path.insert(0, str(HERE))
        print(json.dumps(measure(), indent=1))
