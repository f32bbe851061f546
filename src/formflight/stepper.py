"""Controllers usable step by step outside formflight's engine (another simulator, a vehicle).

:class:`TrackingController` follows the :class:`formflight.controllers.Controller`
protocol. It runs the very functions the engine compiles (one implementation);
between calls its internal states (observer (21), integrators z of (34),
command filter) advance by forward Euler over the elapsed time, with the
measurement of the current call and the command held since the previous one.
The engine integrates those states with RK4 instead, so the two agree to the
order of the call period, not to round-off.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import layout as L
from .controllers import ControllerConfig
from .errors import ConfigError
from .params import PAPER, Limits, VehicleParams
from .scenario import CommandFilter, FilterKind
from .trajectories import Reference
from .validation import nonnegative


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

    Examples
    --------
    >>> ctrl = TrackingController(ControllerConfig())
    >>> u = ctrl.update(0.0, np.zeros(12), circle())   # doctest: +SKIP
    """

    def __init__(self, config: ControllerConfig | None = None, params: VehicleParams = PAPER,
                 limits: Limits | None = None, command_filter: CommandFilter | None = None,
                 actuator_lag: float = 0.0) -> None:
        self.config = config or ControllerConfig()
        self.params = params
        self.limits = limits or Limits()
        self.command_filter = command_filter or CommandFilter()
        self._mp = np.array([params.packed()])
        self._ci = np.zeros((1, L.NI), dtype=np.int64)
        self._role = np.full(1, L.R_RUN, dtype=np.int64)  # the kernel's time cache: this one vehicle
        self._ci[0, L.I_KIND] = self.config.kind.code
        self._ci[0, L.I_OBS] = 1 if self.config.use_observer else 0
        self._ci[0, L.I_FILT] = L.F_LINEAR if self.command_filter.kind is FilterKind.LINEAR else L.F_LEVANT
        self._ci[0, L.I_LEADER] = -1
        self._g = np.zeros((1, L.NG))
        self.config.pack(self._g[0])
        cf = self.command_filter
        self._g[0, L.G_FWN], self._g[0, L.G_FZ], self._g[0, L.G_FL] = cf.wn, cf.zeta, cf.lipschitz
        self._g[0, L.G_TILT:L.G_U4MAX + 1] = self.limits.as_array()
        self._g[0, L.G_TAU] = nonnegative("actuator_lag", actuator_lag)
        self._dist = np.full((1, 6, 1, L.ND), np.inf)
        self._dsamp = np.zeros((0, 1, 6))
        self._wk = np.empty(64)
        self._dc, self._rc = np.zeros((1, 6)), np.zeros((1, 12))  # the time cache's disturbances and references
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
            return reference.packed()[None], t
        try:
            p = np.asarray(reference["position"], float)
            v = np.asarray(reference.get("velocity", np.zeros(3)), float)
            a = np.asarray(reference.get("acceleration", np.zeros(3)), float)
            psi = [float(reference.get(k, 0.0)) for k in ("psi", "psi_rate", "psi_acc")]
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError("reference", type(reference).__name__,
                              "a Reference or a mapping with 'position' (and optionally 'velocity', "
                              "'acceleration', 'psi', 'psi_rate', 'psi_acc')") from exc
        rows = np.zeros((1, 4, L.NR))
        for ax in range(3):
            rows[0, ax, L.R_C0], rows[0, ax, L.R_C1], rows[0, ax, L.R_C2] = p[ax], v[ax], a[ax] / 2
        rows[0, 3, L.R_C0], rows[0, 3, L.R_C1], rows[0, 3, L.R_C2] = psi[0], psi[1], psi[2] / 2
        return rows, 0.0  # the rows are a Taylor expansion about the current time

    def update(self, t: float, state: np.ndarray, reference: Reference | Mapping) -> np.ndarray:
        """Advance to time t with the measured 12-state and return ``[u1, u2, u3, u4]``."""
        from . import aot

        x = np.asarray(state, dtype=float)
        if x.shape != (12,) or not np.all(np.isfinite(x)):
            raise ConfigError("state", x.shape if x.shape != (12,) else "non-finite",
                              "12 finite values [x, y, z, phi, theta, psi, and their rates]")
        rows, t_ref = self._reference_rows(t, reference)
        h = 0.0
        if self._t is None:
            self._x[0, L.XHAT:L.XHAT + 6] = x[6:12]
            self._x[0, L.FILT] = x[3]
            self._x[0, L.FILT + 3] = x[4]
            self._x[0, L.ACT] = self.params.mass * self.params.gravity
        else:
            h = float(t) - self._t
            if h < 0:
                raise ConfigError("t", t, f">= the previous call's time {self._t}")
        self._x[0, :12] = x
        aot.kernel().tracking_step(float(t_ref), h, self._x, self._mp, self._ci, self._g, rows, self._dist,
                                   self._dsamp, self._dc, self._rc, self._role, self._held, self._aux, self._wk,
                                   self._dx)
        self._t = float(t)
        return self._held[0, L.H_U:L.H_U + 4].copy()
