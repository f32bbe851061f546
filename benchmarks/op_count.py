"""The floating-point operations of one vehicle-step, counted as the kernel's own code runs them.

Run as ``NUMBA_DISABLE_JIT=1 python op_count.py STATE.npz`` (``benchmarks/ceiling.py`` does): with the
JIT off, the kernel's functions are plain Python, and they are handed arrays of :class:`Counted`
numbers, a float that counts every arithmetic operation, comparison and elementary function done
on it. ``STATE.npz`` holds a scenario's closed-loop state at one instant (``x``, from a compiled run)
and the scenario's name; the count is of one controller update (:func:`kernel.vehicle_update`),
one derivative evaluation (:func:`kernel.vehicle_derivative`) and one time-cache fill
(:func:`kernel.fill_time_cache`) there, the branches taken being those of that state. Prints one
JSON object.

What it counts is the source's arithmetic as written: LLVM may share a repeated subexpression, fold a
constant or fuse a product and a sum, so the compiled code does at most this many (plus loads,
stores and integer work, not counted).
"""

from __future__ import annotations

import json
import math
import sys
from collections import Counter

import numpy as np

COUNT: Counter = Counter()


def _c(x):
    return x if isinstance(x, Counted) else Counted(x)


class Counted(float):
    """A float whose arithmetic is counted in :data:`COUNT` (results are Counted again)."""

    def _op(name):  # noqa: N805 - a factory of methods
        def method(self, other=None, *rest):
            COUNT[name] += 1
            if name in ("pow", "rpow") and isinstance(other, int) and not isinstance(other, bool):
                COUNT[name] -= 1
                COUNT["integer_pow"] += 1  # compiled as multiplications
            f = getattr(float, f"__{name}__")
            out = f(self) if other is None and name in ("neg", "abs", "pos") else f(self, float(other))
            return Counted(out) if isinstance(out, float) else out
        return method

    for _n in ("add", "sub", "mul", "truediv", "radd", "rsub", "rmul", "rtruediv", "pow", "rpow", "mod",
               "floordiv"):
        locals()[f"__{_n}__"] = _op(_n)
    for _n in ("lt", "le", "gt", "ge", "eq", "ne"):
        locals()[f"__{_n}__"] = _op(_n)
    __neg__ = _op("neg")
    __abs__ = _op("abs")
    __hash__ = float.__hash__


class CountingMath:
    """``math`` with each elementary function counted (and its result Counted)."""

    def __getattr__(self, name):
        f = getattr(math, name)
        if not callable(f):
            return f

        def g(*args):
            COUNT[name] += 1
            out = f(*[float(a) if isinstance(a, float) else a for a in args])
            return Counted(out) if isinstance(out, float) else out
        return g


#: How the counts group: what each costs on the machine (benchmarks/ceiling.py measures each group).
GROUPS = {
    "add": "flop", "sub": "flop", "mul": "flop", "radd": "flop", "rsub": "flop", "rmul": "flop", "neg": "flop",
    "abs": "flop", "lt": "compare", "le": "compare", "gt": "compare", "ge": "compare", "eq": "compare",
    "ne": "compare", "truediv": "divide", "rtruediv": "divide", "sqrt": "sqrt", "pow": "pow", "rpow": "pow",
    "sin": "sin_cos_half", "cos": "sin_cos_half", "asin": "inverse_trig", "atan": "inverse_trig",
    "atan2": "inverse_trig", "copysign": "flop", "fabs": "flop", "floor": "flop", "isfinite": "compare",
    "exp": "pow", "log": "pow", "mod": "divide", "floordiv": "divide", "integer_pow": "flop",
}


def counted(a):
    """An object array of :class:`Counted` (integer arrays stay as they are)."""
    a = np.asarray(a)
    if a.dtype.kind != "f":
        return a
    out = np.empty(a.shape, dtype=object)
    flat = out.reshape(-1)
    for k, v in enumerate(a.reshape(-1)):
        flat[k] = Counted(v)
    return out


def patch_math():
    """Every formflight module's ``math`` becomes :class:`CountingMath`."""
    cm = CountingMath()
    for name, mod in list(sys.modules.items()):
        if name.startswith("formflight") and getattr(mod, "math", None) is math:
            mod.math = cm


def count(scenario, x) -> dict:
    from formflight.sim import kernel as K
    from formflight.sim import layout as L
    from formflight.sim.bundles import Inputs
    from formflight.sim.packing import pack

    def channel_output(law, kind, x, r, j, gi):  # the built-in branch of the kernel's overloads
        return K.channel_law(kind, x, r, j, gi)

    def channel_state_rates(law, kind, x, r, j, gi, dx):
        e1, e2 = K.channel_errors(x, r, j)
        dx[L.ZI + j] = K.integrator_rate_of_errors(kind, e1, e2, gi[L.G_SURF + j], gi[L.G_K2 + j], gi[L.G_PQ],
                                                   gi[L.G_P], gi[L.G_Q], gi[L.G_A], gi[L.G_G1], gi[L.G_BS + j])

    K.channel_output, K.channel_state_rates = channel_output, channel_state_rates
    p = pack([scenario])
    inputs = Inputs(counted(p.pp[0]), counted(p.mp[0]), p.ci, counted(p.g[0]), counted(p.ref[0]),
                    counted(p.dist[0]), counted(np.zeros((0,) + p.dist.shape[1:2] + (6,))))
    nv = p.x0.shape[1]
    X = counted(x.reshape(nv, L.NS))
    held, aux = counted(np.zeros((nv, L.NH))), counted(np.zeros((nv, L.NA)))
    dX, wk = counted(np.zeros((nv, L.NS))), counted(np.zeros(L.NWK))
    dc, rc = counted(np.zeros((nv, 6))), counted(np.zeros((nv, L.NREF)))
    role = np.full(nv, L.R_RUN, dtype=np.int64)
    t = Counted(float(scenario.sim.t_final) / 2)
    patch_math()
    out = {}
    for label, fn in (("time_cache", lambda: K.fill_time_cache(t, 0, inputs, dc, rc, role)),
                      ("update", lambda: K.vehicle_update(None, 0, X, inputs, dc, rc, held, aux, wk)),
                      ("derivative", lambda: K.vehicle_derivative(None, 0, X, inputs, dc, rc, held, dX, wk))):
        COUNT.clear()
        fn()
        out[label] = dict(sorted(COUNT.items()))
    return out


def main() -> None:
    data = np.load(sys.argv[1], allow_pickle=False)
    from formflight.scenarios.files import load

    overrides = json.loads(str(data["overrides"]))
    scenario = load(str(data["scenario"]), overrides).scenario
    print(json.dumps(count(scenario, data["x"])))


if __name__ == "__main__":
    main()
