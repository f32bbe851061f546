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
import os
from collections.abc import Callable, Mapping

import numpy as np

from ..control.gains import ControllerConfig, ControllerKind, GeometricGains
from ..control.geometric import geometric_command, limits_row
from ..control.registry import RegisteredLaw
from ..core.errors import ConfigError, closest
from ..core.validation import finite, nonnegative, positive
from ..model.params import PAPER, Limits, VehicleParams
from ..model.rows import parameter_row
from ..model.trajectories import Reference
from . import layout as L
from . import loader
from .bundles import Inputs, Stepwise
from .config import CommandFilter, Scenario
from .packing import (
    controller_settings,
    controller_start,
    reference_rows,
    taylor_reference_rows,
    write_filters_and_limits,
    write_law_gains,
)

#: Turns a shipped scenario's name or a file's path into its Scenario; set by
#: :mod:`formflight.scenarios.files` when it is imported (which ``import formflight`` does).
_scenario_loader: Callable[[str], Scenario] | None = None


def set_scenario_loader(load: Callable[[str], Scenario]) -> None:
    """Let :meth:`TrackingController.from_scenario` take names and paths (the scenario files' loader)."""
    global _scenario_loader
    _scenario_loader = load


def reference_rows_of(t: float, reference: Reference | Mapping) -> tuple[np.ndarray, float]:
    """The kernel's reference rows (1, 4, NR) of a Reference, or of a mapping for the current instant (then as
    a Taylor expansion about it), and the time to evaluate them at."""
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


class TrackingController:
    """One quadrotor's cascade (position law, (4), command filter, attitude law, observer), called once
    per control period by another simulator or a vehicle.

    Conventions (those of :mod:`formflight.model.dynamics`):

    - **state**, 12 values: position ``x, y, z`` (m, inertial frame, z up), Euler angles
      ``phi, theta, psi`` (rad, roll, pitch, yaw), velocity ``x', y', z'`` (m/s, inertial) and the
      **Euler-angle rates** ``phi', theta', psi'`` (rad/s; the paper's model uses them in place of
      body rates: a vehicle that measures body rates converts them first);
    - **returned command** ``[u1, u2, u3, u4]``: total thrust u1 (N), roll and pitch inputs u2, u3
      (N: the torques are ``l u2``, ``l u3`` with l the arm length) and yaw torque u4 (N m);
      :meth:`update_wrench` gives ``(thrust, tau_x, tau_y, tau_z)`` in N and N m instead;
    - **reference**: a :class:`formflight.model.trajectories.Reference` (the trajectory as a
      function of time), or a mapping for the current instant with ``position`` (3, m) and
      optionally ``velocity`` (3, m/s), ``acceleration`` (3, m/s^2), ``psi`` (rad), ``psi_rate``
      (rad/s), ``psi_acc`` (rad/s^2), missing ones 0.

    :meth:`from_scenario` builds the controller of one vehicle of a scenario exactly as the
    scenario configures it.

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
        if self.config.kind is ControllerKind.GEOMETRIC:
            raise ConfigError("config.kind", "geometric", "a channel law (the geometric controller steps as "
                              "formflight.sim.stepwise.GeometricController)")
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

    @classmethod
    def from_scenario(cls, scenario: Scenario | str | os.PathLike, vehicle: str | None = None,
                      max_gap: float = 1.0) -> TrackingController:
        """The step-by-step controller of one vehicle as a scenario configures it: its law, gains,
        observer and bands, its nominal model (``VehicleSpec.model``, else its parameters), its
        limits and actuator model (``actuator_lag``), the scenario's command filter. Its reference
        is in :attr:`reference`, the scenario's control period in :attr:`control_period` (s).

        Parameters
        ----------
        scenario : Scenario, ScenarioFile, str or path
            A scenario, a loaded scenario file, a shipped scenario's name or a ``.toml`` path.
        vehicle : str, optional
            The vehicle's name; may be left out when the scenario has one vehicle.
        max_gap : float
            As for the constructor.

        Raises
        ------
        ConfigError
            An unknown vehicle, or a follower (its reference comes from the formation law (54)-(55),
            which runs across vehicles, not in one vehicle's controller).
        """
        if isinstance(scenario, (str, os.PathLike)):
            if _scenario_loader is None:
                raise ConfigError("scenario", str(scenario), "a Scenario (import formflight.scenarios.files to "
                                  "load names and paths)")
            scenario = _scenario_loader(str(scenario))
        elif isinstance(getattr(scenario, "scenario", None), Scenario):  # a loaded scenario file
            scenario = scenario.scenario
        if not isinstance(scenario, Scenario):
            raise ConfigError("scenario", type(scenario).__name__, "a Scenario, a scenario file, a shipped "
                              "scenario's name or a .toml path")
        names = [v.name for v in scenario.vehicles]
        if vehicle is None:
            if len(names) != 1:
                raise ConfigError("vehicle", None, f"one of {names} (the scenario has {len(names)} vehicles)")
            vehicle = names[0]
        if vehicle not in names:
            raise ConfigError("vehicle", vehicle, f"one of {names}", closest(str(vehicle), names))
        v = scenario.vehicles[names.index(vehicle)]
        if v.follower is not None:
            raise ConfigError("vehicle", vehicle, "a vehicle with its own reference (a follower's comes from the "
                              "formation law (54)-(55), across vehicles, not from its own controller)")
        ctrl = cls(v.controller, v.model_params, v.limits, scenario.sim.command_filter, v.actuator_lag, max_gap)
        ctrl.reference = v.reference
        ctrl.control_period = scenario.sim.control_period
        return ctrl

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
        return reference_rows_of(t, reference)

    def update(self, t: float, state: np.ndarray, reference: Reference | Mapping) -> np.ndarray:
        """Advance to time t (s) with the measured 12-state and return ``[u1, u2, u3, u4]`` to hold
        until the next call (the class docstring gives the orders and units).

        Parameters
        ----------
        t : float
            Time, s; at least the previous call's and at most ``max_gap`` after it.
        state : array (12,)
            ``[x, y, z, phi, theta, psi, x', y', z', phi', theta', psi']``.
        reference : Reference or mapping

        Returns
        -------
        ndarray (4,)
            ``u1`` (N), ``u2, u3`` (N; torques ``l u2, l u3``), ``u4`` (N m).
        """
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

    def update_wrench(self, t: float, state: np.ndarray, reference: Reference | Mapping) -> np.ndarray:
        """:meth:`update`, returned as the body wrench ``(thrust, tau_x, tau_y, tau_z)``: ``u1`` (N),
        ``l u2``, ``l u3`` (N m, l the model's arm length) and ``u4`` (N m)."""
        u = self.update(t, state, reference)
        arm = self.params.arm_length
        return np.array([u[0], arm * u[1], arm * u[2], u[3]])


class GeometricController:
    """The geometric controller on SE(3) (:mod:`formflight.control.geometric`), called once per control
    period, with the conventions of :class:`TrackingController` (the measured 12-state, a reference or a
    mapping for the current instant, the command ``[u1, u2, u3, u4]``).

    Parameters
    ----------
    gains : GeometricGains
    params : VehicleParams
        The nominal model (mass, inertia, arm, drag).
    limits : Limits
    """

    def __init__(self, gains: GeometricGains | None = None, params: VehicleParams = PAPER,
                 limits: Limits | None = None) -> None:
        for name, value, cls in (("gains", gains, GeometricGains), ("params", params, VehicleParams),
                                 ("limits", limits, Limits)):
            if value is not None and not isinstance(value, cls):
                raise ConfigError(name, value, f"a {cls.__name__}")
        self.gains = gains or GeometricGains()
        self.params = params
        self.limits = limits or Limits()
        self._g = np.array([self.gains.kx, self.gains.kv, self.gains.kR, self.gains.kOmega])
        self._lim = limits_row(self.limits)
        self._p = np.array(parameter_row(params))
        self._out = np.zeros(10)
        self._work = np.zeros((3, 3, 3))
        self._rc = np.zeros((1, L.NREF))
        self.reset()

    def reset(self) -> None:
        """Forget the previous call (its time and desired attitude)."""
        self._rd = np.zeros(9)
        self._t: float | None = None

    def update(self, t: float, state: np.ndarray, reference: Reference | Mapping) -> np.ndarray:
        """The command ``[u1, u2, u3, u4]`` at time t (s) for the measured 12-state."""
        t = finite("t", t)
        x = np.asarray(state, dtype=float)
        if x.shape != (12,) or not np.all(np.isfinite(x)):
            raise ConfigError("state", x.shape if x.shape != (12,) else "non-finite",
                              "12 finite values [x, y, z, phi, theta, psi, and their rates]")
        if isinstance(reference, Reference):
            e = reference.evaluate(t)
            ref = [*e["position"], *e["velocity"], *e["acceleration"], float(e["psi"]), float(e["psi_rate"]),
                   float(e["psi_acc"])]
        else:
            rows = reference_rows_of(t, reference)[0][0]  # the same mapping rules
            ref = [*rows[:3, 0], *rows[:3, 1], *(2 * rows[:3, 2]), rows[3, 0], rows[3, 1], 2 * rows[3, 2]]
        h = 0.0 if self._t is None else float(t) - self._t
        if h < 0:
            raise ConfigError("t", t, f">= the previous call's time {self._t}")
        geometric_command(x, np.array(ref, dtype=float), self._g, self._p, self._lim, h, self._rd, self._out,
                          self._work)
        self._t = float(t)
        return self._out[:4].copy()

