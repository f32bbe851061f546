"""Where a vehicle-step's time goes, part by part: the kernel's own functions timed on recorded inputs.

One run of the benchmark's Monte Carlo (experiment 1 with NSTSTSM, a constant disturbance
and a plant mass off the model's, so that the observer works; dt = 1e-3, 5 s) is recorded
at every step; its states, held outputs, references and disturbances are the inputs.
Each part of a derivative evaluation and of a controller update then runs in a compiled
loop over those 5001 samples, calling the
functions the kernel calls with the arguments it passes, and so does the whole
evaluation (:func:`formflight.sim.kernel.vehicle_derivative`, :func:`formflight.sim.kernel.vehicle_update`).
The figure of each is the minimum over interleaved rounds (the machine's speed drifts).
A part timed alone cannot overlap with its neighbours as it does inside the kernel, so
the parts can add up to more or less than the whole; the report gives both.

Used by ``benchmarks/run.py`` (``profile`` section); ``python benchmarks/parts_profile.py``
prints the figures as JSON.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))

import formflight as ff  # noqa: E402
from formflight.control.laws import integrator_rate_of_errors, law_term  # noqa: E402
from formflight.model.dynamics import attitude_from_virtual, drift, input_acceleration, thrust_direction  # noqa: E402
from formflight.model.observers import observer_rates  # noqa: E402
from formflight.sim import kernel  # noqa: E402
from formflight.sim import layout as L  # noqa: E402
from formflight.sim.bundles import Inputs  # noqa: E402

borrow = kernel.borrow


def recorded_inputs(t_final: float = 5.0):
    """Per-sample kernel inputs of a recorded run of the benchmark's Monte Carlo: states (N, 1, NS),
    held (N, 1, NH), disturbances (N, 1, 6), references (N, 1, 12), and the packed parameters."""
    import run as bench
    from formflight.sim import engine
    s = bench.monte_carlo(1)[0]
    s = s.with_sim(t_final=t_final, record_every=1)
    res = ff.simulate(s)
    st, ax = res.state, res.aux
    n = st.shape[0]
    held = np.zeros((n, 1, L.NH))
    held[:, 0, L.H_U:L.H_U + 4] = ax[:, 0, L.A_U:L.A_U + 4]
    held[:, 0, L.H_ATTCMD:L.H_ATTCMD + 2] = ax[:, 0, L.A_ATTCMD:L.A_ATTCMD + 2]
    held[:, 0, L.H_V:L.H_V + 3] = ax[:, 0, L.A_V:L.A_V + 3]
    rc = np.zeros((n, 1, 12))
    rc[:, 0, 0:3] = ax[:, 0, L.A_RP:L.A_RP + 3]
    rc[:, 0, 3:6] = ax[:, 0, L.A_RV:L.A_RV + 3]
    rc[:, 0, 6:9] = ax[:, 0, L.A_RA:L.A_RA + 3]
    rc[:, 0, 9] = ax[:, 0, L.A_AR + 2]
    rc[:, 0, 10] = ax[:, 0, L.A_ARV + 2]
    rc[:, 0, 11] = ax[:, 0, L.A_ARA + 2]
    dc = np.ascontiguousarray(ax[:, 0:1, L.A_D:L.A_D + 6])
    p = engine.pack([s])
    inputs = Inputs(p.pp[0], p.mp[0], p.ci, p.g[0], p.ref[0], p.dist[0], p.dsamp)
    return (np.ascontiguousarray(st), held, dc, rc, p.pp[0], p.mp[0], p.ci, p.g[0], inputs)


@njit(cache=False)
def whole_derivative(S, H, DC, RC, inputs, reps):
    S, H, DC, RC = borrow(S), borrow(H), borrow(DC), borrow(RC)
    inputs = kernel.borrowed_inputs(inputs)
    dX = np.zeros((1, L.NS))
    wk = np.zeros(L.NWK)
    sink = 0.0
    for _ in range(reps):
        for k in range(S.shape[0]):
            kernel.vehicle_derivative(None, 0, S[k], inputs, DC[k], RC[k], H[k], dX, wk)
            sink += dX[0, L.DHAT]
    return sink


@njit(cache=False)
def part_thrust_direction(S, reps):
    S = borrow(S)
    sink = 0.0
    for _ in range(reps):
        for k in range(S.shape[0]):
            x = S[k, 0]
            rx, ry, rz = thrust_direction(x[3], x[4], x[5])
            sink += rx + ry + rz
    return sink


@njit(cache=False)
def part_plant_or_observer(S, H, DC, p, g, observer, reps):
    """The plant rows (true parameters, ``observer`` False) or the six observer channels (model
    parameters): drift, applied input and the rates, at the recorded thrust direction."""
    S, H, DC, p, g = borrow(S), borrow(H), borrow(DC), borrow(p), borrow(g)
    f = np.zeros(6)
    bu = np.zeros(6)
    out = np.zeros(12)
    sink = 0.0
    gi = g[0]
    for _ in range(reps):
        for k in range(S.shape[0]):
            x = S[k, 0]
            rx, ry, rz = 0.01 * x[4], -0.01 * x[3], 1.0  # cheap stand-in: thrust direction is its own part
            drift(x, p[0], f)
            input_acceleration(rx, ry, rz, H[k, 0, L.H_U:L.H_U + 4], p[0], bu)
            if observer:
                for j in range(6):
                    a, b = observer_rates(x[L.XHAT + j], x[6 + j], f[j] + bu[j], x[L.DHAT + j], gi[L.G_KD1 + j],
                                          gi[L.G_KD2 + j], gi[L.G_GD])
                    out[j] = a
                    out[6 + j] = b
            else:
                for j in range(6):
                    out[j] = x[6 + j]
                    out[6 + j] = f[j] + bu[j] + DC[k, 0, j]
            sink += out[7]
    return sink


@njit(cache=False)
def part_channels(S, RC, ci, g, laws, reps):
    """The six channels' integrator rates z' = -k2 sign(s) of a derivative evaluation (``laws``
    False), or the six law terms of an update (``laws`` True), from the errors of
    :func:`formflight.sim.kernel.channel_errors`."""
    S, RC, ci, g = borrow(S), borrow(RC), borrow(ci), borrow(g)
    gi = g[0]
    kind = ci[0, L.I_KIND]
    sink = 0.0
    for _ in range(reps):
        for k in range(S.shape[0]):
            x = S[k, 0]
            r = RC[k, 0]
            for j in range(6):
                e1, e2 = kernel.channel_errors(x, r, j)
                if laws:
                    w, s = law_term(kind, e1, e2, x[L.ZI + j], gi[L.G_SURF + j], gi[L.G_K1 + j], gi[L.G_K2 + j],
                                    gi[L.G_K3 + j], gi[L.G_PQ], gi[L.G_A], gi[L.G_G1], gi[L.G_R], gi[L.G_EPS],
                                    gi[L.G_BE + j], gi[L.G_BS + j])
                    sink += w + s
                else:
                    sink += integrator_rate_of_errors(kind, e1, e2, gi[L.G_SURF + j], gi[L.G_K2 + j], gi[L.G_PQ],
                                                      gi[L.G_P], gi[L.G_Q], gi[L.G_A], gi[L.G_G1], gi[L.G_BS + j])
    return sink


@njit(cache=False)
def whole_update(S, H, DC, RC, inputs, reps):
    S, H, DC, RC = borrow(S), borrow(H), borrow(DC), borrow(RC)
    inputs = kernel.borrowed_inputs(inputs)
    held = np.zeros((1, L.NH))
    aux = np.zeros((1, L.NA))
    wk = np.zeros(L.NWK)
    sink = 0.0
    for _ in range(reps):
        for k in range(S.shape[0]):
            kernel.vehicle_update(None, 0, S[k], inputs, DC[k], RC[k], held, aux, wk)
            sink += held[0, L.H_U]
    return sink


@njit(cache=False)
def part_attitude_extraction(H, RC, mp, g, reps):
    H, RC, mp, g = borrow(H), borrow(RC), borrow(mp), borrow(g)
    gi = g[0]
    p = mp[0]
    sink = 0.0
    for _ in range(reps):
        for k in range(H.shape[0]):
            h = H[k, 0]
            u1, phd, thd = attitude_from_virtual(h[L.H_V], h[L.H_V + 1], h[L.H_V + 2], RC[k, 0, 9], p[L.P_M], p[L.P_G],
                                                 gi[L.G_TILT], gi[L.G_UZF])
            sink += u1 + phd + thd
    return sink


def measure(rounds: int = 7, reps: int = 20) -> dict:
    """ns per call of each part and of the whole evaluations (minimum over ``rounds`` interleaved rounds)."""
    S, H, DC, RC, pp, mp, ci, g, inputs = recorded_inputs()
    n = S.shape[0]
    jobs = {
        "derivative": lambda r: whole_derivative(S, H, DC, RC, inputs, r),
        "derivative.thrust_direction": lambda r: part_thrust_direction(S, r),
        "derivative.plant_rows": lambda r: part_plant_or_observer(S, H, DC, pp, g, False, r),
        "derivative.observer_six_channels": lambda r: part_plant_or_observer(S, H, DC, mp, g, True, r),
        "derivative.integrator_rates": lambda r: part_channels(S, RC, ci, g, False, r),
        "update": lambda r: whole_update(S, H, DC, RC, inputs, r),
        "update.six_law_terms": lambda r: part_channels(S, RC, ci, g, True, r),
        "update.attitude_extraction": lambda r: part_attitude_extraction(H, RC, mp, g, r),
    }
    for job in jobs.values():
        job(1)  # compile
    best = {k: math.inf for k in jobs}
    for _ in range(rounds):
        for k, job in jobs.items():
            t = time.perf_counter()
            job(reps)
            best[k] = min(best[k], time.perf_counter() - t)
    return {k: v / (reps * n) * 1e9 for k, v in best.items()} | {"samples": n, "rounds": rounds}


if __name__ == "__main__":
    print(json.dumps(measure(), indent=1))
