"""The named bundles of arrays the compiled kernel takes (numba types a named tuple by its fields).

Axis order ``(run, vehicle, field)`` throughout; a field's layout is in
:mod:`formflight.sim.layout`. The one-run kernel (:func:`formflight.sim.kernel.run_one`) takes
one run's arrays; the batched entry points (:func:`formflight.sim.kernel.run_range`,
:func:`formflight.sim.lanes.run_range_lanes`) take the same bundles with a leading run axis on
the per-run arrays (marked "per run" below).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Inputs(NamedTuple):
    """What a run is made of: parameters, settings, gains, references, disturbances (read only)."""

    true_params: np.ndarray  # (V, NP) per run: the plant's parameter rows
    model_params: np.ndarray  # (V, NP) per run: the rows the controller and observer use
    settings: np.ndarray  # (V, NI) int: law, observer, filter, leader, root (shared by a batch)
    gains: np.ndarray  # (V, NG) per run
    reference: np.ndarray  # (V, 4, NR) per run: the reference axes x, y, z, psi
    disturbance: np.ndarray  # (V, 6, segments, ND) per run: segments per channel
    sampled: np.ndarray  # (2 n + 1, V, 6): user functions on the half-step grid, or (0, V, 6) (shared)


class Schedule(NamedTuple):
    """The steps of one kernel call and the engine's settings (scalars)."""

    dt: float  # step, s
    k0: int  # first step of this call
    k1: int  # step it stops at (recorded too when it is the last step of the run)
    n_steps: int  # steps of the whole run
    control_every: int  # steps between controller updates
    record_every: int  # steps between records
    method: int  # 0 RK4, 1 explicit Euler
    bound: float  # divergence bound on every state
    band: float  # convergence band of the online summary, m
    t_steady: float  # start of the steady-state window of the online summary, s


class RunState(NamedTuple):
    """What a run carries from one call to the next."""

    x: np.ndarray  # (V, NS) per run: closed-loop states
    held: np.ndarray  # (V, NH) per run: the controller outputs held between updates
    status: np.ndarray  # (4,) int per run: status code, step, vehicle, state of a divergence
    summary: np.ndarray  # (V, NM) per run: online figures of merit


class Recording(NamedTuple):
    """The recorded signals, column-major: one contiguous series per signal."""

    state: np.ndarray  # (V, NS, records) per run
    aux: np.ndarray  # (V, NA, records) per run


class Scratch(NamedTuple):
    """Work arrays of one call (allocated by the caller: a compiled loop's own allocations would
    carry reference counts)."""

    work: np.ndarray  # (NWK,): one vehicle's update or derivative
    aux: np.ndarray  # (V, NA): the auxiliary signals of the last update
    held: np.ndarray  # (V, NH): held outputs of an update between updates (recorded, not applied)
    rates: np.ndarray  # (4, V, NS): the RK4 stage rates
    stage: np.ndarray  # (V, NS): the RK4 stage state
    disturbance: np.ndarray  # (3, V, 6): the time cache's disturbances at t, t + dt/2, t + dt
    reference: np.ndarray  # (3, V, NREF): the time cache's references at those times
    staged_state: np.ndarray  # (STAGE_RECORDS, V, NS): records waiting to be written out
    staged_aux: np.ndarray  # (STAGE_RECORDS, V, NA)


class Split(NamedTuple):
    """Which vehicles a call simulates, and the tape between the calls of a split formation run."""

    active: np.ndarray  # (V,) int: states integrated per vehicle
    role: np.ndarray  # (V,) int: R_SKIP, R_RUN or R_REPLAY
    tape_slot: np.ndarray  # (V,) int: the vehicle's slot on the tape, -1 for none
    tape: np.ndarray  # (rows, 4, slots, NT): leader-facing states per step and RK4 stage


class Stepwise(NamedTuple):
    """The vehicles of a sampled controller: the one of the step-by-step controller
    (:mod:`formflight.sim.stepwise`, V = 1), or every vehicle of a flight (:mod:`formflight.sim.flight`)."""

    x: np.ndarray  # (V, NS): measured plant states and the controller's internal states
    held: np.ndarray  # (V, NH): the commands
    aux: np.ndarray  # (V, NA): the last update's signals
    rates: np.ndarray  # (V, NS): the internal states' rates
    disturbance: np.ndarray  # (V, 6): the time cache (no disturbance)
    reference: np.ndarray  # (V, NREF)
    role: np.ndarray  # (V,) int: R_RUN
    work: np.ndarray  # (NWK,)
