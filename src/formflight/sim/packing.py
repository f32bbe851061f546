"""Packing: the one place where configuration becomes the kernel's arrays.

The configuration dataclasses (:mod:`formflight.sim.config` and the model and control
objects they hold) know nothing of array layouts. :func:`pack` turns scenarios of one shape
into the arrays of :class:`Packed`, axis order ``(run, vehicle, field)``, every field at the
index :mod:`formflight.sim.layout` names; the step-by-step controller
(:mod:`formflight.sim.stepwise`) packs its one vehicle with the same functions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control.gains import ControllerConfig, FNTSMGains, GeometricGains, NSTSTSMGains, STSMGains
from ..control.registry import LawGains, RegisteredLaw
from ..core.errors import ConfigError
from ..model.params import Limits
from ..model.rows import parameter_row
from ..model.trajectories import Reference
from . import layout as L
from .config import CommandFilter, FilterKind, Scenario


@dataclass
class Packed:
    """The kernel's arrays for a batch of runs of one shape.

    Attributes
    ----------
    x0 : ndarray (runs, vehicles, NS)
        Initial closed-loop states (fields ``X1`` ... ``UMF`` of :mod:`formflight.sim.layout`).
    pp, mp : ndarray (runs, vehicles, NP)
        Parameter rows of the true plant and of the model the controller and observer use.
    ci : ndarray (vehicles, NI), int
        Integer settings: law, observer on/off, command filter, leader, formation root.
    g : ndarray (runs, vehicles, NG)
        Gains, filters, formation geometry, limits and actuator lag.
    ref : ndarray (runs, vehicles, 4, NR)
        Reference axes (x, y, z, psi).
    dist : ndarray (runs, vehicles, 6, segments, ND)
        Disturbance segments per channel (unused ones inactive: t0 = t1 = inf).
    dsamp : ndarray (2 n + 1, vehicles, 6)
        User disturbance functions sampled on the half-step grid (empty when there are none).
    law : RegisteredLaw or None
        The registered law some of the vehicles fly (:mod:`formflight.control.registry`), whose
        compiled functions the kernel is handed; None where every vehicle flies a built-in law.
    """

    x0: np.ndarray
    pp: np.ndarray
    mp: np.ndarray
    ci: np.ndarray
    g: np.ndarray
    ref: np.ndarray
    dist: np.ndarray
    dsamp: np.ndarray
    law: RegisteredLaw | None = None


def registered_law_of(s: Scenario) -> RegisteredLaw | None:
    """The registered law the vehicles of ``s`` fly (None if they all fly built-in laws); a
    ConfigError where they fly two (one kernel call takes one law's functions)."""
    laws = {v.controller.kind.name: v.controller.kind for v in s.vehicles
            if isinstance(v.controller.kind, RegisteredLaw)}
    if len(laws) > 1:
        raise ConfigError("vehicle.controller.kind", sorted(laws), "at most one registered law in one scenario "
                          "(built-in laws may fly beside it)")
    return next(iter(laws.values()), None)


def controller_settings(controller: ControllerConfig, command_filter: CommandFilter, leader: int = -1,
                        root: int = 0) -> np.ndarray:
    """The integer settings row (``I_*``) of one vehicle."""
    row = np.zeros(L.NI, dtype=np.int64)
    row[L.I_KIND] = controller.kind.code
    row[L.I_OBS] = 1 if controller.use_observer else 0
    row[L.I_FILT] = L.F_LINEAR if command_filter.kind is FilterKind.LINEAR else L.F_LEVANT
    row[L.I_LEADER] = leader
    row[L.I_ROOT] = root
    return row


def write_law_gains(controller: ControllerConfig, row: np.ndarray) -> None:
    """Write the law's gains, bands and observer gains into a gain row (``G_SURF`` ... ``G_GD``).

    The rows are shared by the four laws: ``G_SURF`` holds beta (NSTSTSM, TSM), c (STSM) or
    b (FNTSM); ``G_K1`` k1 (NSTSTSM, STSM), ka (FNTSM) or k (TSM); ``G_K2`` k2 or kb; ``G_K3``
    k3 (NSTSTSM); ``G_PQ`` the surface exponent p1/q1 or p/q. A registered law's gains go into
    their own block, ``G_LAW + MAX_GAINS j + i`` for its gain i on channel j (the ``g`` its
    functions get), and the shared rows hold zeros.
    """
    g = controller.gains
    z6 = (0.0,) * 6
    row[L.G_LAW:L.G_LAW + 6 * L.MAX_GAINS] = 0.0
    if isinstance(g, GeometricGains):  # the geometric controller: kx, kv, kR, kOmega in G_K1's first four
        surf, k1, k2, k3, pq, a, g1, r, eps = z6, (g.kx, g.kv, g.kR, g.kOmega, 0.0, 0.0), z6, z6, 1.0, 0.0, 0.0, 0.0, 0.0
    elif isinstance(g, LawGains):  # a registered law: its own block, channel by channel
        for j in range(6):
            values = g.channel(j)
            row[L.G_LAW + L.MAX_GAINS * j:L.G_LAW + L.MAX_GAINS * j + len(values)] = values
        surf, k1, k2, k3, pq, a, g1, r, eps = z6, z6, z6, z6, 1.0, 0.0, 0.0, 0.0, 0.0
    elif isinstance(g, NSTSTSMGains):
        surf, k1, k2, k3, pq, a, g1, r, eps = g.beta, g.k1, g.k2, g.k3, g.p1 / g.q1, 0.0, 0.0, 0.0, 0.0
    elif isinstance(g, STSMGains):
        surf, k1, k2, k3, pq, a, g1, r, eps = g.c, g.k1, g.k2, z6, 1.0, 0.0, 0.0, 0.0, 0.0
    elif isinstance(g, FNTSMGains):
        surf, k1, k2, k3, pq, a, g1, r, eps = g.b, g.ka, g.kb, z6, g.p / g.q, g.a, g.gamma1, g.r, 0.0
    else:
        surf, k1, k2, k3, pq, a, g1, r, eps = g.beta, g.k, z6, z6, g.p / g.q, 0.0, 0.0, 0.0, g.eps
    row[L.G_SURF:L.G_SURF + 6] = surf
    row[L.G_K1:L.G_K1 + 6] = k1
    row[L.G_K2:L.G_K2 + 6] = k2
    row[L.G_K3:L.G_K3 + 6] = k3
    row[L.G_PQ] = pq
    row[L.G_P], row[L.G_Q] = (g.p1, g.q1) if isinstance(g, NSTSTSMGains) else (0.0, 0.0)
    row[L.G_A] = a
    row[L.G_G1] = g1
    row[L.G_R] = r
    row[L.G_EPS] = eps
    row[L.G_BE:L.G_BE + 6] = controller.bands.e2
    row[L.G_BS:L.G_BS + 6] = controller.bands.s
    row[L.G_KD1:L.G_KD1 + 6] = controller.observer.kd1
    row[L.G_KD2:L.G_KD2 + 6] = controller.observer.kd2
    row[L.G_GD] = controller.observer.gamma
    row[L.G_AW] = 1.0 if controller.anti_windup else 0.0


def write_filters_and_limits(command_filter: CommandFilter, limits: Limits, actuator_lag: float,
                             row: np.ndarray) -> None:
    """Write the command filters, the command limits and the actuator lag into a gain row."""
    row[L.G_FWN], row[L.G_FZ], row[L.G_FL] = command_filter.wn, command_filter.zeta, command_filter.lipschitz
    row[L.G_MWN], row[L.G_MZ] = command_filter.formation_wn, command_filter.formation_zeta
    row[L.G_TILT], row[L.G_UZF] = limits.tilt_max, limits.uz_floor
    row[L.G_U1MIN], row[L.G_U1MAX] = limits.thrust_min, limits.thrust_max
    row[L.G_U23MAX], row[L.G_U4MAX] = limits.roll_pitch_input_max, limits.yaw_torque_max
    row[L.G_FMAX], row[L.G_KAPPA] = limits.rotor_thrust_max, limits.drag_to_thrust
    row[L.G_TAU] = actuator_lag


def reference_rows(reference: Reference) -> np.ndarray:
    """The reference's four axes (x, y, z, psi) as rows ``R_C0 ... R_PH``, shape (4, NR)."""
    rows = np.zeros((4, L.NR))
    for i, ax in enumerate((reference.x, reference.y, reference.z, reference.psi)):
        rows[i, L.R_C0], rows[i, L.R_C1], rows[i, L.R_C2] = ax.c0, ax.c1, ax.c2
        rows[i, L.R_A], rows[i, L.R_W], rows[i, L.R_PH] = ax.amplitude, ax.omega, ax.phase
        rows[i, L.R_TS], rows[i, L.R_SZ] = ax.step_time, ax.step
    return rows


def taylor_reference_rows(position, velocity, acceleration, psi) -> np.ndarray:
    """Reference rows (4, NR) of the Taylor expansion about t = 0 of a reference given by its value
    and two derivatives: ``position, velocity, acceleration`` (3 each) and ``psi = (psi, psi', psi'')``."""
    rows = np.zeros((4, L.NR))
    rows[:, L.R_TS] = np.inf
    for ax in range(3):
        rows[ax, L.R_C0], rows[ax, L.R_C1], rows[ax, L.R_C2] = position[ax], velocity[ax], acceleration[ax] / 2
    rows[3, L.R_C0], rows[3, L.R_C1], rows[3, L.R_C2] = psi[0], psi[1], psi[2] / 2
    return rows


def segment_row(seg) -> list[float]:
    """A disturbance segment as the row ``D_T0 ... D_PH``."""
    row = [0.0] * L.ND
    row[L.D_T0], row[L.D_T1], row[L.D_OFF] = seg.t_start, seg.t_end, seg.offset
    row[L.D_AMP], row[L.D_W], row[L.D_PH] = seg.amplitude, seg.omega, seg.phase
    return row


def controller_start(plant_state, hover_thrust: float, row: np.ndarray) -> None:
    """Write the closed-loop state a controller starts from: the measured 12-state, the observer's
    velocity estimate at the measured velocity, the attitude command filter at the measured roll and
    pitch, a lagged actuator at ``hover_thrust``."""
    row[L.X1:L.X1 + L.NPLANT] = plant_state
    row[L.XHAT:L.XHAT + 6] = row[L.X2:L.X2 + 6]
    row[L.FILT + L.FILT_Y0] = row[L.PHI]
    row[L.FILT + L.FILT_STRIDE + L.FILT_Y0] = row[L.THETA]
    row[L.ACT] = hover_thrust


def initial_state(vehicle, row: np.ndarray) -> None:
    """Write a vehicle's initial closed-loop state: :func:`controller_start` at its pose and rates,
    and a follower's reference pose at its own."""
    controller_start((*vehicle.position, *vehicle.attitude, *vehicle.velocity, *vehicle.rates),
                     vehicle.params.mass * vehicle.params.gravity, row)
    if vehicle.follower is not None:
        row[L.POSE:L.POSE + 3] = (vehicle.position[0], vehicle.position[1], vehicle.attitude[2])
        row[L.ALT + L.ALT_ZR] = vehicle.position[2]


def shape_key(s: Scenario) -> tuple:
    """What must agree between the runs of one batch: vehicles, topology, law kinds, engine settings."""
    roots, _ = s.roots()
    return (tuple(v.name for v in s.vehicles), tuple(roots),
            tuple(-1 if v.follower is None else s.index(v.follower.leader) for v in s.vehicles),
            tuple(None if v.follower is None else (v.follower.law, v.follower.altitude) for v in s.vehicles),
            tuple(map(tuple, s.neighbours())),
            tuple(v.controller.kind for v in s.vehicles), tuple(v.controller.use_observer for v in s.vehicles),
            s.sim.dt, s.sim.n_steps, s.sim.integrator, s.sim.control_every, s.sim.record_every,
            s.sim.divergence_bound, s.sim.command_filter.kind)


def pack(scenarios: Sequence[Scenario]) -> Packed:
    """Build the kernel's arrays for scenarios of one shape (:func:`shape_key`).

    Parameters
    ----------
    scenarios : sequence of Scenario

    Returns
    -------
    Packed

    Raises
    ------
    ConfigError
        No scenario, or scenarios of different shapes.
    """
    if not scenarios:
        raise ConfigError("scenarios", [], "at least one scenario")
    key = shape_key(scenarios[0])
    for k, s in enumerate(scenarios):
        if shape_key(s) != key:
            raise ConfigError(f"scenarios[{k}]", s.name, "the same vehicles, topology, controller kinds and "
                              "engine settings as scenarios[0] in one batch")
    s0 = scenarios[0]
    nb, nv = len(scenarios), len(s0.vehicles)
    nseg = max(1, max(len(d.segments) for s in scenarios for v in s.vehicles for d in v.disturbance))
    x0 = np.zeros((nb, nv, L.NS))
    pp = np.zeros((nb, nv, L.NP))
    mp = np.zeros((nb, nv, L.NP))
    g = np.zeros((nb, nv, L.NG))
    ref = np.zeros((nb, nv, 4, L.NR))
    ref[..., L.R_TS] = np.inf
    dist = np.zeros((nb, nv, 6, nseg, L.ND))
    dist[..., L.D_T0] = np.inf
    dist[..., L.D_T1] = np.inf
    roots, _ = s0.roots()
    ci = np.stack([controller_settings(v.controller, s0.sim.command_filter,
                                       -1 if v.follower is None else s0.index(v.follower.leader), roots[i])
                   for i, v in enumerate(s0.vehicles)])
    for i, (v, nbrs) in enumerate(zip(s0.vehicles, s0.neighbours())):
        ci[i, L.I_NBR:L.I_NBR + L.MAX_NEIGHBOURS] = -1
        if v.follower is not None:
            ci[i, L.I_ALT] = 1 if v.follower.altitude == "formation" else 0
            ci[i, L.I_FLAW] = 1 if v.follower.law == "consensus" else 0
            ci[i, L.I_NBR:L.I_NBR + len(nbrs)] = nbrs
    g[..., L.G_CHANGE_AT] = np.inf
    g[..., L.G_CHANGE_FOR] = 1.0
    for b, s in enumerate(scenarios):
        window = s.change_window()
        before, after = s.slots(), s.slots(after=True)
        for i, v in enumerate(s.vehicles):
            pp[b, i] = parameter_row(v.params)
            mp[b, i] = parameter_row(v.model_params)
            row = g[b, i]
            write_law_gains(v.controller, row)
            write_filters_and_limits(s.sim.command_filter, v.limits, v.actuator_lag, row)
            initial_state(v, x0[b, i])
            if v.follower is not None:
                fs = v.follower
                fg = fs.gains
                row[L.G_CM:L.G_CM + 3] = fg.c_m
                row[L.G_KM1:L.G_KM1 + 3] = fg.k_m1
                row[L.G_KM2:L.G_KM2 + 3] = fg.k_m2
                row[L.G_KM3:L.G_KM3 + 3] = fg.k_m3
                row[L.G_BM] = fg.band
                row[L.G_CZ], row[L.G_KZ1], row[L.G_KZ2], row[L.G_KZ3] = fg.c_z, fg.k_z1, fg.k_z2, fg.k_z3
                row[L.G_PSIRD] = fs.psi_rel
                to = fs.change if fs.change is not None else fs
                if fs.law == "consensus":  # its slot, before and after
                    row[L.G_DES:L.G_DES + 4] = (*before[i], fs.dz)
                    row[L.G_DES_TO:L.G_DES_TO + 4] = (*after[i], to.dz)
                else:  # lam_d, its height above the root, and above its leader
                    row[L.G_DES:L.G_DES + 4] = (fs.lam_x, fs.lam_y, before[i, 2], fs.dz)
                    row[L.G_DES_TO:L.G_DES_TO + 4] = (to.lam_x, to.lam_y, after[i, 2], to.dz)
                if window is not None:
                    row[L.G_CHANGE_AT], row[L.G_CHANGE_FOR] = window
            else:
                ref[b, i] = reference_rows(v.reference)  # type: ignore[arg-type]
            for j, d in enumerate(v.disturbance):
                for k, seg in enumerate(d.segments):
                    dist[b, i, j, k] = segment_row(seg)
    dsamp = sample_functions(scenarios)
    return Packed(x0, pp, mp, ci, g, ref, dist, dsamp, registered_law_of(s0))


def sample_functions(scenarios: Sequence[Scenario]) -> np.ndarray:
    """The user disturbance functions of a batch sampled on the half-step grid ``t = k dt / 2``,
    shape (2 n + 1, vehicles, 6); (0, vehicles, 6) where there are none."""
    s0 = scenarios[0]
    nv = len(s0.vehicles)
    funcs = [[d.function for d in v.disturbance] for v in s0.vehicles]
    if not any(f is not None for row in funcs for f in row):
        return np.zeros((0, nv, 6))
    for s in scenarios[1:]:
        if [[d.function for d in v.disturbance] for v in s.vehicles] != funcs:
            raise ConfigError("disturbance.function", "differs between runs",
                              "the same user functions in every run of a batch")
    n = s0.sim.n_steps
    th = np.arange(2 * n + 1) * (s0.sim.dt / 2)
    out = np.zeros((2 * n + 1, nv, 6))
    for i, row in enumerate(funcs):
        for j, f in enumerate(row):
            if f is not None:
                vals = np.array([float(f(t)) for t in th])
                if not np.all(np.isfinite(vals)):
                    bad = th[~np.isfinite(vals)][0]
                    raise ConfigError(f"vehicle.{s0.vehicles[i].name}.disturbance[{j}]", f"f({bad:g}) = nan/inf",
                                      "finite values on [0, t_final]")
                out[:, i, j] = vals
    return out
