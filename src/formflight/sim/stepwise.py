"""Controllers usable step by step outside formflight's engine (another simulator, a vehicle).

:class:`TrackingController` follows the :class:`formflight.control.gains.Controller`
protocol. It runs the very functions the engine compiles (one implementation);
between calls its internal states (observer (21), integrators z of (34),
command filter) advance by forward Euler over the elapsed time, with the
measurement of the current call and the command held since the previous one.
The engine integrates those states with RK4 instead, so the two agree to the
order of the call period, not to round-off.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..control.gains import ControllerConfig
from ..control.registry import RegisteredLaw
from ..core.errors import ConfigError
from ..core.validation import finite, nonnegative, positive
from ..model.params import PAPER, Limits, VehicleParams
from ..model.rows import parameter_row
from ..model.trajectories import Reference
from . import layout as L
from . import loader
from .bundles import Inputs, Stepwise
from .config import CommandFilter
from .packing import (
    controller_settings,
    controller_start,
    reference_rows,
    taylor_reference_rows,
    write_filters_and_limits,
    write_law_gains,
)


class TrackingController:
    """One quadrotor's cascade (position law, (4), command filter, attitude law, observer).

    Parameters
    ----------
    config : ControllerConfig
        Law, gains, observer and bands.
    params : VehicleParams
        The nominal model the law and observer use.
    limits : Limits
    command_filter : CommandFilter
    actuator_lag : float
        Time constant (s) of the first-order actuator model whose output feeds the observer
        (0: the observer takes the command as delivered).
    max_gap : float
        The longest time (s) between two calls: the internal states advance by forward Euler over
        the gap, so a longer one is an error (call :meth:`reset` to start afresh instead).

    Examples
    --------
    >>> ctrl = TrackingController(ControllerConfig())
    >>> u = ctrl.update(0.0, np.zeros(12), circle())   # doctest: +SKIP
    """

    def __init__(self, config: ControllerConfig | None = None, params: VehicleParams = PAPER,
                 limits: Limits | None = None, command_filter: CommandFilter | None = None,
                 actuator_lag: float = 0.0, max_gap: float = 1.0) -> None:
        for name, value, cls in (("config", config, ControllerConfig), ("params", params, VehicleParams),
                                 ("limits", limits, Limits), ("command_filter", command_filter, CommandFilter)):
            if value is not None and not isinstance(value, cls):
                raise ConfigError(name, value, f"a {cls.__name__}" + (" (e.g. formflight.preset('paper'))"
                                                                     if cls is VehicleParams else ""))
        self.config = config or ControllerConfig()
        self.params = params
        self.limits = limits or Limits()
        self.command_filter = command_filter or CommandFilter()
        self.max_gap = positive("max_gap", max_gap)
        self._mp = np.array([parameter_row(params)])
        self._ci = controller_settings(self.config, self.command_filter)[None]
        self._role = np.full(1, L.R_RUN, dtype=np.int64)  # the kernel's time cache: this one vehicle
        self._g = np.zeros((1, L.NG))
        write_law_gains(self.config, self._g[0])
        write_filters_and_limits(self.command_filter, self.limits, nonnegative("actuator_lag", actuator_lag),
                                 self._g[0])
        self._dist = np.full((1, 6, 1, L.ND), np.inf)
        self._dsamp = np.zeros((0, 1, 6))
        self._wk = np.empty(L.NWK)
        self._dc, self._rc = np.zeros((1, 6)), np.zeros((1, L.NREF))  # the time cache's disturbances and references
        self._dx = np.zeros((1, L.NS))
        self.reset()

    def reset(self) -> None:
        """Clear the internal states; the next call initialises the observer at the measured velocity."""
        self._x = np.zeros((1, L.NS))
        self._held = np.zeros((1, L.NH))
        self._aux = np.zeros((1, L.NA))
        self._t: float | None = None

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The observer's current estimate d_hat (6,)."""
        return self._x[0, L.DHAT:L.DHAT + 6].copy()

    @property
    def sliding_variables(self) -> np.ndarray:
        """s of the six channels at the last update."""
        return self._aux[0, L.A_S:L.A_S + 6].copy()

    def _reference_rows(self, t: float, reference: Reference | Mapping) -> tuple[np.ndarray, float]:
        if isinstance(reference, Reference):
            return reference_rows(reference)[None], t
        try:
            p = np.asarray(reference["position"], float)
            v = np.asarray(reference.get("velocity", np.zeros(3)), float)
            a = np.asarray(reference.get("acceleration", np.zeros(3)), float)
            psi = [float(reference.get(k, 0.0)) for k in ("psi", "psi_rate", "psi_acc")]
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError("reference", type(reference).__name__,
                              "a Reference or a mapping with 'position' (and optionally 'velocity', "
                              "'acceleration', 'psi', 'psi_rate', 'psi_acc')") from exc
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))
                and all(math.isfinite(q) for q in psi)) or p.shape != (3,) or v.shape != (3,) or a.shape != (3,):
            raise ConfigError("reference", {k: reference[k] for k in reference},
                              "finite values: position, velocity, acceleration of 3 each, psi and its rates")
        return taylor_reference_rows(p, v, a, psi)[None], 0.0  # an expansion about the current time

    def update(self, t: float, state: np.ndarray, reference: Reference | Mapping) -> np.ndarray:
        """Advance to time t with the measured 12-state and return ``[u1, u2, u3, u4]``."""
        t = finite("t", t)
        x = np.asarray(state, dtype=float)
        if x.shape != (12,) or not np.all(np.isfinite(x)):
            raise ConfigError("state", x.shape if x.shape != (12,) else "non-finite",
                              "12 finite values [x, y, z, phi, theta, psi, and their rates]")
        rows, t_ref = self._reference_rows(t, reference)
        h = 0.0
        if self._t is None:
            controller_start(x, self.params.mass * self.params.gravity, self._x[0])
        else:
            h = float(t) - self._t
            if h < 0:
                raise ConfigError("t", t, f">= the previous call's time {self._t}")
            if h > self.max_gap:
                raise ConfigError("t", t, f"at most max_gap = {self.max_gap:g} s after the previous call's time "
                                  f"{self._t:g} (reset() starts the controller afresh)")
        self._x[0, :L.NPLANT] = x
        vehicle = Stepwise(self._x, self._held, self._aux, self._dx, self._dc, self._rc, self._role, self._wk)
        inputs = Inputs(self._mp, self._mp, self._ci, self._g, rows, self._dist, self._dsamp)  # the model is the plant
        kind = self.config.kind
        if isinstance(kind, RegisteredLaw):  # numba's JIT, handed the law's compiled functions
            loader.law_entries().tracking_step(kind.compiled(), float(t_ref), h, vehicle, inputs)
        else:
            loader.kernel().tracking_step(float(t_ref), h, vehicle, inputs)
        self._t = float(t)
        return self._held[0, L.H_U:L.H_U + 4].copy()
