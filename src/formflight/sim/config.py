"""Simulation configuration: vehicles, their controllers and references, and the engine settings.

Objects here are frozen dataclasses, validated at construction; nothing here
runs a simulation (see :mod:`formflight.sim.engine`).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..control.formation import FollowerSpec
from ..control.gains import ControllerConfig
from ..control.registry import RegisteredLaw
from ..core.errors import ConfigError, closest
from ..core.validation import finite, nonnegative, positive, vector3, whole_periods
from ..model.disturbances import NONE, Disturbance, per_channel
from ..model.faults import RotorFault
from ..model.params import PAPER, Limits, VehicleParams
from ..model.trajectories import Reference
from ..model.wind import Wind
from .layout import MAX_NEIGHBOURS


class Integrator(enum.StrEnum):
    """Fixed-step integration methods."""

    RK4 = "rk4"
    EULER = "euler"


class FilterKind(enum.StrEnum):
    """Command filters giving the attitude reference and its derivatives."""

    LINEAR = "linear"  # second-order linear: y'' = wn^2 (u - y) - 2 zeta wn y'
    LEVANT = "levant"  # Levant's second-order robust exact differentiator


#: The largest step count or step interval the engine takes (its counters are 64-bit integers; a
#: recording of this many steps would not fit any machine anyway).
MAX_STEPS = 2**53
#: The longest integration step (s): the command filter and the laws' switching need far shorter.
MAX_DT = 0.1
#: How far t_final / dt may be from a whole number (relative): float round-off of the quotient only.
STEP_TOLERANCE = 1e-9

@dataclass(frozen=True)
class CommandFilter:
    """The command filter that turns phi_d, theta_d of (4) into a reference with derivatives.

    ``kind = "linear"``: ``y'' = wn^2 (u - y) - 2 zeta wn y'``, reference ``(y, y', y'')``.
    ``kind = "levant"``: Levant's robust exact differentiator of order 2 with
    Lipschitz constant ``lipschitz`` (rad/s^3), reference ``(z0, z1, z2)``.
    ``formation_wn``, ``formation_zeta``: the linear filter on the formation output
    u_m whose rate gives a follower's reference acceleration.
    **[choice]** defaults wn = 100 rad/s, zeta = 0.9 (equations.md).
    """

    kind: FilterKind = FilterKind.LINEAR
    wn: float = 100.0
    zeta: float = 0.9
    lipschitz: float = 1000.0
    formation_wn: float = 100.0
    formation_zeta: float = 0.9

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", FilterKind(self.kind))
        except ValueError:
            names = [k.value for k in FilterKind]
            raise ConfigError("command_filter.kind", self.kind, f"one of {names}",
                              closest(str(self.kind), names)) from None
        for n in ("wn", "zeta", "lipschitz", "formation_wn", "formation_zeta"):
            object.__setattr__(self, n, positive(f"command_filter.{n}", getattr(self, n)))


@dataclass(frozen=True)
class SimConfig:
    """Engine settings.

    Attributes
    ----------
    dt : float
        Fixed integration step, s. **[choice]** default 5e-4 (equations.md).
    t_final : float
        Simulated time, s.
    integrator : Integrator
        ``"rk4"`` (default) or ``"euler"``.
    control_every : int
        Controller update period in steps (1: every step); outputs are held between updates.
    record_every : int
        Recording decimation in steps.
    divergence_bound : float
        A run stops when any state is non-finite or exceeds this magnitude.
    command_filter : CommandFilter
    summary_band : float
        Band (m) of the online convergence time in :attr:`SimResult.summary`.
    steady_from : float or None
        Start (s) of the online steady-state window (default: ``t_final / 2``).
    """

    dt: float = 5e-4
    t_final: float = 20.0
    integrator: Integrator = Integrator.RK4
    control_every: int = 1
    record_every: int = 1
    divergence_bound: float = 1e6
    command_filter: CommandFilter = field(default_factory=CommandFilter)
    summary_band: float = 0.01
    steady_from: float | None = None

    def __post_init__(self) -> None:
        if not positive("sim.dt", self.dt) <= MAX_DT:
            raise ConfigError("sim.dt", self.dt, f"a step > 0 and <= {MAX_DT} s")
        positive("sim.summary_band", self.summary_band)
        if self.steady_from is not None and not 0 <= finite("sim.steady_from", self.steady_from) < self.t_final:
            raise ConfigError("sim.steady_from", self.steady_from, f"0 <= steady_from < t_final = {self.t_final}")
        positive("sim.t_final", self.t_final)
        if self.t_final < self.dt:
            raise ConfigError("sim.t_final", self.t_final, f">= dt = {self.dt}")
        try:
            object.__setattr__(self, "integrator", Integrator(self.integrator))
        except ValueError:
            raise ConfigError("sim.integrator", self.integrator, "'rk4' or 'euler'",
                              closest(str(self.integrator), ["rk4", "euler"])) from None
        for n in ("control_every", "record_every"):
            v = getattr(self, n)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= MAX_STEPS:
                raise ConfigError(f"sim.{n}", v, f"an integer from 1 to {MAX_STEPS} (steps)")
        steps = self.t_final / self.dt
        if not steps <= MAX_STEPS:
            raise ConfigError("sim.t_final", self.t_final, f"at most {MAX_STEPS} steps of dt = {self.dt:g} s")
        if abs(steps - round(steps)) > STEP_TOLERANCE * max(1.0, steps):
            n = int(steps)
            raise ConfigError("sim.t_final", self.t_final, f"a whole number of steps of dt = {self.dt:g} s (the "
                              f"nearest: {n * self.dt:.12g} or {(n + 1) * self.dt:.12g})")
        positive("sim.divergence_bound", self.divergence_bound)

    @property
    def n_steps(self) -> int:
        """Steps of the run, ``t_final / dt`` (a whole number, to within :data:`STEP_TOLERANCE`)."""
        return int(round(self.t_final / self.dt))

    @property
    def control_period(self) -> float:
        return self.control_every * self.dt

    @property
    def steady_start(self) -> float:
        return self.t_final / 2 if self.steady_from is None else float(self.steady_from)


MAX_ACTUATOR_LAG = 1.0  # s: a motor slower than this is no quadrotor's


class Plant(enum.StrEnum):
    """The plant a vehicle flies on."""

    PAPER = "paper"  # the paper's model (1)-(2), integrated with the controller (formflight.sim.kernel)
    RIGID_BODY = "rigid-body"  # quaternion rigid body, rotors, sensors, sampled control (formflight.sim.flight)


@dataclass(frozen=True)
class Sensors:
    """What the controller measures of a vehicle on the full rigid body (``plant = "rigid-body"``).

    Each control update reads the paper's 12-state of the true state plus zero-mean Gaussian noise
    (seeded by the scenario's seed), taken ``delay`` seconds (whole control periods) before.

    Attributes
    ----------
    position_noise : float
        Standard deviation on x, y, z, m.
    velocity_noise : float
        On x', y', z', m/s.
    angle_noise : float
        On phi, theta, psi, rad.
    rate_noise : float
        On phi', theta', psi', rad/s.
    delay : float
        Measurement delay, s: a whole number of control periods.
    """

    position_noise: float = 0.0
    velocity_noise: float = 0.0
    angle_noise: float = 0.0
    rate_noise: float = 0.0
    delay: float = 0.0

    def __post_init__(self) -> None:
        for n in ("position_noise", "velocity_noise", "angle_noise", "rate_noise", "delay"):
            object.__setattr__(self, n, nonnegative(f"sensors.{n}", getattr(self, n)))

    @property
    def ideal(self) -> bool:
        return not any((self.position_noise, self.velocity_noise, self.angle_noise, self.rate_noise, self.delay))

    def delay_updates(self, control_period: float) -> int:
        """The delay in control periods (an error unless it is a whole number of them)."""
        return whole_periods("sensors.delay", self.delay, control_period)


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of a simulation.

    Attributes
    ----------
    name : str
    params : VehicleParams
        The plant's true parameters.
    model : VehicleParams or None
        The nominal parameters the controller and observer use (default: ``params``).
    controller : ControllerConfig
    reference : Reference or None
        The trajectory of a vehicle without a leader (required for it).
    follower : FollowerSpec or None
        Its place in a formation (then ``reference`` must be None).
    position, attitude, velocity, rates : 3 floats
        Initial state (m, rad, m/s, rad/s).
    disturbance : six Disturbance (x, y, z, phi, theta, psi)
    limits : Limits
    actuator_lag : float
        Time constant (s) of a first-order lag between the commanded and the delivered
        [u1, u2, u3, u4] (motor dynamics); 0 (default, the paper) for ideal actuators. The
        lagged actuator starts at hover thrust m g and zero torques, and the observer is fed
        its output (the wrench the rotors deliver), not the command.
    plant : Plant
        ``"paper"`` (default): the paper's model (1)-(2); ``"rigid-body"``: the full rigid body with
        the parameters' rotors, flown by the sampled controller (:mod:`formflight.sim.flight`).
    sensors : Sensors
        Measurement noise and delay (the rigid-body plant only).
    wind : Wind or None
        The wind (:mod:`formflight.model.wind`; the rigid-body plant only).
    faults : tuple of RotorFault
        Rotor faults (:mod:`formflight.model.faults`; the rigid-body plant with rotors only).
    """

    name: str
    params: VehicleParams = PAPER
    model: VehicleParams | None = None
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    reference: Reference | None = None
    follower: FollowerSpec | None = None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    disturbance: tuple[Disturbance, ...] = (NONE,) * 6
    limits: Limits = field(default_factory=Limits)
    actuator_lag: float = 0.0
    plant: Plant = Plant.PAPER
    sensors: Sensors = field(default_factory=Sensors)
    wind: Wind | None = None
    faults: tuple[RotorFault, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError("vehicle.name", self.name, "a non-empty name")
        if not isinstance(self.params, VehicleParams):
            raise ConfigError(f"vehicle.{self.name}.params", self.params, "a VehicleParams")
        for n in ("position", "attitude", "velocity", "rates"):
            object.__setattr__(self, n, vector3(f"vehicle.{self.name}.{n}", getattr(self, n)))
        object.__setattr__(self, "disturbance", per_channel(self.disturbance))
        lag = nonnegative(f"vehicle.{self.name}.actuator_lag", self.actuator_lag)
        if lag > MAX_ACTUATOR_LAG:
            raise ConfigError(f"vehicle.{self.name}.actuator_lag", self.actuator_lag,
                              f"a time constant >= 0 and <= {MAX_ACTUATOR_LAG:g} s")
        object.__setattr__(self, "actuator_lag", lag)
        try:
            object.__setattr__(self, "plant", Plant(self.plant))
        except ValueError:
            names = [p.value for p in Plant]
            raise ConfigError(f"vehicle.{self.name}.plant", self.plant, f"one of {names}",
                              closest(str(self.plant), names)) from None
        if not isinstance(self.sensors, Sensors):
            raise ConfigError(f"vehicle.{self.name}.sensors", self.sensors, "a Sensors")
        if self.wind is not None and not isinstance(self.wind, Wind):
            raise ConfigError(f"vehicle.{self.name}.wind", self.wind, "a Wind or None")
        object.__setattr__(self, "faults", tuple(self.faults))
        for f in self.faults:
            if not isinstance(f, RotorFault):
                raise ConfigError(f"vehicle.{self.name}.faults", f, "RotorFault objects")
        if self.plant is Plant.PAPER and (self.wind is not None and not self.wind.calm):
            raise ConfigError(f"vehicle.{self.name}.wind", self.wind, "no wind on the paper's plant (its "
                              "disturbances are additive signals); plant = 'rigid-body' for wind")
        if self.faults and (self.plant is Plant.PAPER or self.params.rotors is None):
            raise ConfigError(f"vehicle.{self.name}.faults", [f.kind for f in self.faults], "none but on the "
                              "rigid-body plant with rotors (plant = 'rigid-body', a preset with rotors)")
        if self.plant is Plant.PAPER and self.follower is not None and not self.follower.link.perfect:
            raise ConfigError(f"vehicle.{self.name}.follower.link", self.follower.link, "a perfect link on the "
                              "paper's plant (its follower reads its leader at every instant, Assumption 2); "
                              "plant = 'rigid-body' for latency and loss")
        if self.plant is Plant.PAPER and not self.sensors.ideal:
            raise ConfigError(f"vehicle.{self.name}.sensors", self.sensors, "no noise or delay on the paper's "
                              "plant (its controller is integrated with it); plant = 'rigid-body' for sensors")
        if self.follower is None and self.reference is None:
            raise ConfigError(f"vehicle.{self.name}.reference", None,
                              "a Reference for a vehicle without a leader")
        if self.follower is not None and self.reference is not None:
            raise ConfigError(f"vehicle.{self.name}.reference", self.reference.name,
                              "none for a follower (its reference comes from the formation law)")

    @property
    def model_params(self) -> VehicleParams:
        return self.model if self.model is not None else self.params

    def replace(self, **changes: object) -> VehicleSpec:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Scenario:
    """A complete simulation: vehicles and engine settings, plus a seed for any randomness."""

    vehicles: tuple[VehicleSpec, ...]
    sim: SimConfig = field(default_factory=SimConfig)
    name: str = "custom"
    description: str = ""
    seed: int = 0

    def __post_init__(self) -> None:
        vs = tuple(self.vehicles)
        if not vs:
            raise ConfigError("vehicles", [], "at least one vehicle")
        object.__setattr__(self, "vehicles", vs)
        names = [v.name for v in vs]
        for n in names:
            if names.count(n) > 1:
                raise ConfigError("vehicle.name", n, "unique names")
        for v in vs:
            if v.follower is not None:
                if v.follower.leader not in names:
                    raise ConfigError(f"vehicle.{v.name}.follower.leader", v.follower.leader,
                                      f"one of {names}", closest(v.follower.leader, names))
                if v.follower.leader == v.name:
                    raise ConfigError(f"vehicle.{v.name}.follower.leader", v.follower.leader,
                                      "another vehicle's name")
                for n in v.follower.neighbours:
                    if n not in names or n == v.name:
                        raise ConfigError(f"vehicle.{v.name}.follower.neighbours", n,
                                          f"another vehicle's name: one of {[m for m in names if m != v.name]}",
                                          closest(n, names))
        self.roots()  # raises on cycles
        for v, nbrs in zip(vs, self.neighbours()):
            if len(nbrs) > MAX_NEIGHBOURS:
                raise ConfigError(f"vehicle.{v.name}.follower.neighbours", [vs[j].name for j in nbrs],
                                  f"at most {MAX_NEIGHBOURS} neighbours (name them: by default its leader and "
                                  "its followers)")
        changes = {(v.follower.change.at, v.follower.change.duration) for v in vs
                   if v.follower is not None and v.follower.change is not None}
        if len(changes) > 1:
            raise ConfigError("vehicle.follower.change", sorted(changes), "one (at, duration) for every change of "
                              "a scenario (the formation changes shape as one)")

    @functools.cached_property
    def _indices(self) -> dict[str, int]:
        return {v.name: i for i, v in enumerate(self.vehicles)}

    def index(self, name: str) -> int:
        """The index of the vehicle ``name`` (a ConfigError naming the others where there is none)."""
        try:
            return self._indices[name]
        except KeyError:
            names = [v.name for v in self.vehicles]
            raise ConfigError("vehicle", name, f"one of {names}", closest(name, names)) from None

    def roots(self) -> tuple[list[int], list[float]]:
        """For each vehicle: the index of its formation's root and its altitude offset from the root's z_d
        (its slot's height, :meth:`slots`)."""
        roots = []
        for v in self.vehicles:
            seen, cur = {v.name}, v
            while cur.follower is not None:
                cur = self.vehicles[self.index(cur.follower.leader)]
                if cur.name in seen:
                    raise ConfigError(f"vehicle.{v.name}.follower.leader", v.follower.leader,  # type: ignore[union-attr]
                                      "a leader chain that ends at a vehicle with a reference (found a cycle)")
                seen.add(cur.name)
            roots.append(self.index(cur.name))
        return roots, [float(z) for z in self.slots()[:, 2]]

    def neighbours(self) -> list[list[int]]:
        """For each vehicle, the indices of the vehicles a consensus follower listens to (its
        ``neighbours``, else its leader and the vehicles that name it as their leader); empty for the
        others."""
        followers: dict[str, list[int]] = {}
        for j, w in enumerate(self.vehicles):
            if w.follower is not None:
                followers.setdefault(w.follower.leader, []).append(j)
        out = []
        for v in self.vehicles:
            f = v.follower
            if f is None or f.law != "consensus":
                out.append([])
            elif f.neighbours:
                out.append([self.index(n) for n in f.neighbours])
            else:
                out.append([self.index(f.leader)] + followers.get(v.name, []))
        return out

    def change_window(self) -> tuple[float, float] | None:
        """The (at, duration) every shape change of the scenario shares, or None for none."""
        for v in self.vehicles:
            if v.follower is not None and v.follower.change is not None:
                return v.follower.change.at, v.follower.change.duration
        return None

    def slots(self, after: bool = False) -> np.ndarray:
        """Each vehicle's slot, shape (V, 3): its place from its formation's root on the root's axes (x, y)
        and its height above it, from the offsets of its chain (``o_F = o_L - (lam_x, lam_y)``,
        ``z_F = z_L + dz``); ``after``: those after the shape change. A root's slot is 0."""
        out = np.zeros((len(self.vehicles), 3))
        done = [v.follower is None for v in self.vehicles]
        for i in range(len(self.vehicles)):
            chain = []
            j = i
            while not done[j]:  # up to a vehicle already placed (a root at the latest)
                chain.append(j)
                j = self.index(self.vehicles[j].follower.leader)  # type: ignore[union-attr]
            for k in reversed(chain):
                f = self.vehicles[k].follower
                c = f.change if after and f.change is not None else f  # type: ignore[union-attr]
                out[k] = out[self.index(f.leader)] + np.array([-c.lam_x, -c.lam_y, c.dz])  # type: ignore[union-attr]
                done[k] = True
        return out

    def replace(self, **changes: object) -> Scenario:
        return dataclasses.replace(self, **changes)

    def with_sim(self, **changes: object) -> Scenario:
        return dataclasses.replace(self, sim=dataclasses.replace(self.sim, **changes))


def resolved_config(s: Scenario) -> dict:
    """The full configuration of a scenario as plain data (recorded in every result)."""
    cfg = to_plain(s)
    assert isinstance(cfg, dict)
    cfg["sim"]["n_steps"] = s.sim.n_steps
    cfg["sim"]["control_period"] = s.sim.control_period
    cfg["controller_kinds"] = {v.name: v.controller.kind.value for v in s.vehicles}
    return cfg


def to_plain(obj: object) -> object:
    """A JSON-ready copy of a configuration object (dataclasses, enums, tuples, inf); a registered
    law by its name, as a built-in law's kind."""
    if isinstance(obj, RegisteredLaw):
        return obj.name
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {"type": type(obj).__name__}
        for f in dataclasses.fields(obj):
            out[f.name] = to_plain(getattr(obj, f.name))
        return out
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (list, tuple)):
        return [to_plain(x) for x in obj]
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if callable(obj):
        return f"<callable {getattr(obj, '__name__', repr(obj))}>"
    return obj
