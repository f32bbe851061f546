"""Scenario files (TOML): schema, loading, overrides and building the :class:`~formflight.sim.config.Scenario`.

A file describes one base scenario plus, optionally, a comparison of controller
laws (``compare``) whose baseline gains follow one stated rule
(``baseline_rule``). Shipped files live in ``formflight/scenarios``; any other
file is given by path. See ``docs/scenarios.md`` for every key (generated from
:data:`SCHEMA`).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..control.formation import ALTITUDE_MODES, FORMATION_LAWS, FollowerSpec, FormationGains, Link, ShapeChange
from ..control.gains import (
    Bands,
    ControllerConfig,
    ControllerKind,
    FNTSMGains,
    GeometricGains,
    NSTSTSMGains,
    STSMGains,
    TSMGains,
    kind_names,
    paper_gains,
    time_scaled,
)
from ..control.registry import LawGains, RegisteredLaw
from ..core.errors import ConfigError, closest
from ..core.validation import finite, nonnegative, positive
from ..model import disturbances as D
from ..model.faults import RotorFault
from ..model.observers import ObserverGains
from ..model.params import Limits, VehicleParams, preset
from ..model.shapes import SHAPES, TOPOLOGIES
from ..model.trajectories import Axis, Reference, circle, hover, s_curve, step
from ..model.wind import Gust, Wind
from ..sim import stepwise
from ..sim.config import MAX_DT, CommandFilter, Scenario, Sensors, SimConfig, VehicleSpec
from .schema import REQUIRED, Bool, Either, Kinded, Num, Raw, Str, StrList, Table, TableList, Vec

KINDS = tuple(k.value for k in ControllerKind)  # the built-in laws; kind_names() adds the registered ones
RULES = ("equal-gains", "equal-peak", "equal-rms")

_params = Table({
    "preset": Str("paper", "preset the other keys start from", ("paper", "crazyflie")),
    "mass": Num(None, "m", "kg", lo=0, lo_open=True),
    "gravity": Num(None, "g", "m/s^2", lo=0, lo_open=True),
    "arm_length": Num(None, "l", "m", lo=0, lo_open=True),
    "inertia": Vec(3, None, "(Ix, Iy, Iz)", "kg m^2", lo=0, lo_open=True),
    "drag_translational": Num(None, "kd", "N s/m", lo=0),
    "drag_rotational": Num(None, "ktau", "N m s/rad", lo=0),
    "motor_time_constant": Num(None, "the preset's rotors' motor time constant", "s", lo=0, hi=1),
}, "vehicle parameters (Table 1 for preset 'paper'); unset keys keep the preset's value")

_axis = Table({k: Num(0.0, d, u) for k, d, u in (
    ("c0", "constant term", "m or rad"), ("c1", "linear term", "per s"), ("c2", "quadratic term", "per s^2"),
    ("amplitude", "sine amplitude", "m or rad"), ("omega", "sine frequency", "rad/s"), ("phase", "sine phase", "rad"))},
    "p(t) = c0 + c1 t + c2 t^2 + amplitude sin(omega t + phase)")

_reference = Kinded({
    "circle": Table({"radius": Num(1.0, "radius", "m", lo=0, lo_open=True),
                     "period": Num(5.0, "period", "s", lo=0, lo_open=True),
                     "altitude": Num(1.0, "z_d", "m")}, "x_d = r sin(2 pi t/T), y_d = r cos(2 pi t/T)"),
    "s_curve": Table({"amplitude": Num(0.5, "x amplitude", "m"), "period": Num(10.0, "period", "s", lo=0, lo_open=True),
                      "speed": Num(0.5, "y speed", "m/s"), "altitude": Num(1.0, "z_d", "m")},
                     "x_d = A sin(2 pi t/T), y_d = v t"),
    "hover": Table({"x": Num(0.0, unit="m"), "y": Num(0.0, unit="m"), "z": Num(1.0, unit="m"), "psi": Num(0.0, unit="rad")}),
    "step": Table({"x": Num(0.0, unit="m"), "y": Num(0.0, unit="m"), "z": Num(1.0, unit="m"),
                   "dx": Num(0.5, "step on x", "m"), "dy": Num(0.0, "step on y", "m"), "dz": Num(0.0, "step on z", "m"),
                   "at": Num(3.0, "time of the step", "s")}, "hover at (x, y, z), a step of (dx, dy, dz) at time at"),
    "custom": Table({"x": _axis, "y": _axis, "z": _axis, "psi": _axis}),
}, "the trajectory of a vehicle without a leader", default=None)

_segment = Table({"t_start": Num(0.0, unit="s"), "t_end": Num(math.inf, unit="s", allow_inf=True),
                  "offset": Num(0.0, unit="m/s^2 or rad/s^2"), "amplitude": Num(0.0), "omega": Num(0.0, unit="rad/s"),
                  "phase": Num(0.0, unit="rad")}, "offset + amplitude sin(omega t + phase) on [t_start, t_end)")

_dist_kinds = {
    "none": Table({}),
    "constant": Table({"value": Num(REQUIRED, "value", "m/s^2 or rad/s^2"), "t_start": Num(0.0, unit="s")}),
    "step_sine": Table({"step_time": Num(REQUIRED, unit="s"), "step": Num(REQUIRED), "sine_time": Num(REQUIRED, unit="s"),
                        "amplitude": Num(REQUIRED), "period": Num(REQUIRED, unit="s", lo=0, lo_open=True)},
                       "Table 6's shape"),
    "table6": Table({"row": Str(REQUIRED, "Table 6 row", tuple(D.TABLE6))}, "the paper's Table 6"),
    "segments": Table({"segments": TableList(_segment, "list of segments", min_len=1)}),
}
_dist_one = Kinded(_dist_kinds, "one disturbance signal")
_disturbance = Table({"kind": Str(None, "kind for all six channels", tuple(_dist_kinds)),
                      **{k: Num(None) for k in ("value", "t_start", "step_time", "step", "sine_time", "amplitude",
                                                 "period")},
                      "row": Str(None, choices=tuple(D.TABLE6)),
                      "segments": TableList(_segment, default=None),
                      **{c: Either((), _dist_one, f"disturbance on channel {c} only", default=None) for c in D.CHANNELS}},
                     "a disturbance for all channels (with kind) or per channel (keys x, y, z, phi, theta, psi)",
                     default={})

_gains = Table({
    "preset": Str(None, "start from the paper's NSTSTSM gains", ("paper-circle", "paper-leader", "paper-follower")),
    "beta": Vec(6, None, "NSTSTSM/TSM beta", lo=0, lo_open=True), "c": Vec(6, None, "STSM c", lo=0, lo_open=True),
    "b": Vec(6, None, "FNTSM b", lo=0, lo_open=True),
    "k1": Vec(6, None, "k1 (NSTSTSM, STSM)", lo=0, lo_open=True), "k2": Vec(6, None, "k2", lo=0, lo_open=True),
    "k3": Vec(6, None, "k3 (NSTSTSM)", lo=0, lo_open=True),
    "ka": Vec(6, None, "FNTSM ka", lo=0, lo_open=True), "kb": Vec(6, None, "FNTSM kb", lo=0, lo_open=True),
    "k": Vec(6, None, "TSM k", lo=0, lo_open=True),
    "p1": Num(None, integer=True, lo=1), "q1": Num(None, integer=True, lo=1),
    "p": Num(None, integer=True, lo=1), "q": Num(None, integer=True, lo=1),
    "a": Num(None, lo=0, lo_open=True), "gamma1": Num(None, lo=0, lo_open=True), "r": Num(None, lo=0, lo_open=True),
    "eps": Num(None, lo=0, lo_open=True),
    "kx": Num(None, "geometric: position gain per unit mass", "1/s^2", lo=0, lo_open=True),
    "kv": Num(None, "geometric: velocity gain per unit mass", "1/s", lo=0, lo_open=True),
    "kR": Num(None, "geometric: attitude gain per unit inertia", "1/s^2", lo=0, lo_open=True),
    "kOmega": Num(None, "geometric: body-rate gain per unit inertia", "1/s", lo=0, lo_open=True),
}, "gains of the law; for a baseline in 'compare', set by baseline_rule instead; a registered law's gains by "
   "the names it declares", extra=Vec(6, None, "a gain of a registered law"))

_controller = Table({
    "kind": Str("nststsm", "trajectory controller (a built-in law, or a registered one)", kind_names),
    "gains": Either(("paper-circle", "paper-leader", "paper-follower"), _gains, default="paper-circle"),
    "use_observer": Bool(True, "compensate with the observer estimate d_hat"),
    "anti_windup": Bool(False, "stop the integrators z of (34) where the limits cut the input they drive"),
    "bands": Either(("none", "recommended"), Table({"e2": Vec(6, 0.0, "band on e2", "m/s, rad/s", lo=0),
                                                    "s": Vec(6, 0.0, "band on s", "m, rad", lo=0)}),
                    "boundary bands: 'none' = the law as written", default="none"),
    "observer": Table({"kd1": Vec(6, 4.0, "kd1", lo=0, lo_open=True), "kd2": Vec(6, 200.0, "kd2", lo=0, lo_open=True),
                       "gamma": Num(5.0 / 7.0, "gamma_d", lo=0.5, hi=1.0, lo_open=True, hi_open=True)},
                      "finite-time disturbance observer (21)"),
    "time_scale": Num(1.0, "run the NSTSTSM law lambda times slower (beta/l^1.4, k1/l^2, k2/l^3)", lo=0, lo_open=True),
})

_follower = Table({
    "leader": Str(REQUIRED, "name of the vehicle it follows"),
    "lam_x": Num(REQUIRED, "desired lambda_x (7)", "m"), "lam_y": Num(REQUIRED, "desired lambda_y (7)", "m"),
    "psi_rel": Num(0.0, "desired psi_F - psi_L", "rad"),
    "dz": Num(0.0, "desired height above its leader (offsets add down a chain)", "m"),
    "link": Table({"latency": Num(0.0, "age of the leader's state on arrival (whole control periods)", "s", lo=0),
                   "loss": Num(0.0, "probability that a control period's packet is lost (the last one kept)",
                               lo=0, hi=1, hi_open=True)},
                  "what the follower receives of its leader's state (rigid-body plant; default: all, at once)"),
    "gains": Table({"c_m": Vec(3, 1.0, lo=0, lo_open=True), "k_m1": Vec(3, 2.0, lo=0, lo_open=True),
                    "k_m2": Vec(3, 0.1, lo=0, lo_open=True), "k_m3": Vec(3, 0.01, lo=0, lo_open=True),
                    "band": Num(0.0, "band on s_m (0: as written)", lo=0),
                    "c_z": Num(1.0, "c_m of the altitude channel", lo=0, lo_open=True),
                    "k_z1": Num(2.0, "k_m1 of the altitude channel", lo=0, lo_open=True),
                    "k_z2": Num(0.1, "k_m2 of the altitude channel", lo=0, lo_open=True),
                    "k_z3": Num(0.01, "k_m3 of the altitude channel", lo=0, lo_open=True)},
                   "formation law (54)-(55) (consensus: c_m and c_z are its gains)"),
    "altitude": Str("reference", "altitude from the root's z_d plus the offsets, or from the formation law on lam_z",
                    ALTITUDE_MODES),
    "law": Str("leader-follower", "the paper's law on its leader, or consensus over its neighbours", FORMATION_LAWS),
    "neighbours": StrList([], "consensus: the vehicles it listens to (default: its leader and its followers)"),
    "change": Table({"at": Num(REQUIRED, "start of the move", "s", lo=0),
                     "duration": Num(REQUIRED, "its length", "s", lo=0, lo_open=True),
                     "lam_x": Num(REQUIRED, "desired lambda_x after it", "m"),
                     "lam_y": Num(REQUIRED, "desired lambda_y after it", "m"),
                     "dz": Num(0.0, "desired height above its leader after it", "m")},
                    "a move to a new place (a shape change; every change of a scenario shares at and duration)",
                    default=None),
}, "the vehicle's place in a formation", default=None)

_limits = Table({
    "tilt_max_deg": Num(60.0, "limit on |phi_d|, |theta_d|", "deg", lo=0, hi=90, lo_open=True, hi_open=True),
    "uz_floor": Num(0.1, "floor on uz + g in (4)", "m/s^2", lo=0, lo_open=True),
    "thrust_min": Num(0.0, unit="N", lo=0), "thrust_max": Num(math.inf, unit="N", lo=0, lo_open=True, allow_inf=True),
    "roll_pitch_input_max": Num(math.inf, "|u2|, |u3| bound", "N", lo=0, lo_open=True, allow_inf=True),
    "yaw_torque_max": Num(math.inf, "|u4| bound", "N m", lo=0, lo_open=True, allow_inf=True),
    "rotor_thrust_max": Num(math.inf, "thrust of each of four rotors (plus configuration); finite: the commands the "
                            "rotors can give, roll and pitch first, then thrust, then yaw", "N", lo=0, lo_open=True,
                            allow_inf=True),
    "drag_to_thrust": Num(0.016, "the propellers' drag-torque to thrust ratio kappa", "m", lo=0, lo_open=True),
})

_vehicle = Table({
    "name": Str(REQUIRED, "unique vehicle name"),
    "params": Either(("paper", "crazyflie"), _params, "plant parameters", default="paper"),
    "model": Either(("paper", "crazyflie"), _params, "nominal parameters of the controller (default: params)",
                    default=None),
    "position": Vec(3, [0.0, 0.0, 0.0], "initial position", "m"),
    "attitude": Vec(3, [0.0, 0.0, 0.0], "initial (phi, theta, psi)", "rad"),
    "velocity": Vec(3, [0.0, 0.0, 0.0], "initial velocity", "m/s"),
    "rates": Vec(3, [0.0, 0.0, 0.0], "initial Euler rates", "rad/s"),
    "reference": _reference,
    "follower": _follower,
    "controller": _controller,
    "disturbance": _disturbance,
    "limits": _limits,
    "actuator_lag": Num(0.0, "first-order motor lag between command and delivered thrust/torques (0: ideal)", "s",
                        lo=0, hi=1),
    "actuator_model": Str("none", "'rotors': the controller's actuator model from the preset's rotors (their motor "
                          "lag as actuator_lag, their thrust and drag in limits)", ("none", "rotors")),
    "plant": Str("paper", "'paper': the model (1)-(2); 'rigid-body': quaternion rigid body with the preset's "
                 "rotors, sampled control, sensors", ("paper", "rigid-body")),
    "sensors": Table({"position_noise": Num(0.0, "noise standard deviation on x, y, z", "m", lo=0),
                      "velocity_noise": Num(0.0, "on the velocity", "m/s", lo=0),
                      "angle_noise": Num(0.0, "on phi, theta, psi", "rad", lo=0),
                      "rate_noise": Num(0.0, "on the Euler rates", "rad/s", lo=0),
                      "delay": Num(0.0, "measurement delay, whole control periods", "s", lo=0)},
                     "what the controller measures (plant 'rigid-body' only)"),
    "wind": Table({"mean": Vec(3, [0.0, 0.0, 0.0], "mean wind (inertial x, y, z)", "m/s"),
                   "turbulence": Bool(False, "Dryden turbulence (MIL-F-8785C low altitude)"),
                   "speed_at_6m": Num(None, "W20, the wind speed at 6 m that sets the turbulence's intensities "
                                            "(default: the mean wind's horizontal speed)", "m/s", lo=0),
                   "altitude": Num(1.0, "altitude that sets the length scales (the model takes at least 10 ft)",
                                   "m", lo=0, lo_open=True),
                   "gust": Table({"start": Num(REQUIRED, unit="s"),
                                  "rise": Num(REQUIRED, "rise time of the 1-cosine", "s", lo=0, lo_open=True),
                                  "amplitude": Vec(3, REQUIRED, "gust velocity", "m/s"),
                                  "hold": Num(0.0, "time held at the amplitude", "s", lo=0)},
                                 "a discrete 1-cosine gust", default=None)},
                  "wind through the drag model (plant 'rigid-body' only)", default=None),
    "fault": TableList(Table({"rotor": Num(REQUIRED, "rotor number", integer=True, lo=1, hi=4),
                              "at": Num(REQUIRED, "start of the fault", "s"),
                              "kind": Str("loss", "loss of effectiveness or a stuck rotor", ("loss", "stuck")),
                              "fraction": Num(0.0, "lost fraction of thrust (loss)", lo=0, hi=1),
                              "speed": Num(0.0, "the speed it sticks at (stuck)", "rad/s", lo=0)}),
                       "rotor faults (plant 'rigid-body' with rotors only)", default=[], min_len=0),
    "model_error": Table({"mass": Num(0.0, "the controller's mass off by this fraction", lo=-0.9, hi=10),
                          "inertia": Num(0.0, "its inertia off by this fraction", lo=-0.9, hi=10)},
                         "parameter mismatch: the controller's model is model (or params) scaled by 1 + error"),
})

_sim = Table({
    "dt": Num(5e-4, "fixed integration step", "s", lo=0, hi=MAX_DT, lo_open=True),
    "t_final": Num(20.0, "simulated time", "s", lo=0, lo_open=True),
    "integrator": Str("rk4", "fixed-step method", ("rk4", "euler")),
    "control_every": Num(1, "controller update period, in steps", integer=True, lo=1),
    "record_every": Num(1, "recording decimation, in steps", integer=True, lo=1),
    "divergence_bound": Num(1e6, "stop when a state exceeds this magnitude", lo=0, lo_open=True),
    "command_filter": Table({"kind": Str("linear", "attitude reference filter", ("linear", "levant")),
                             "wn": Num(100.0, "natural frequency", "rad/s", lo=0, lo_open=True),
                             "zeta": Num(0.9, "damping", lo=0, lo_open=True),
                             "lipschitz": Num(1000.0, "Levant differentiator's Lipschitz constant", "rad/s^3",
                                              lo=0, lo_open=True),
                             "formation_wn": Num(100.0, "formation output filter frequency", "rad/s", lo=0, lo_open=True),
                             "formation_zeta": Num(0.9, "formation output filter damping", lo=0, lo_open=True)}),
})

_analysis = Table({
    "steady_window": Vec(2, None, "window [t0, t1] of the steady-state figures (default: second half)", "s"),
    "band": Num(0.01, "absolute convergence band", "m (rad for attitude)", lo=0, lo_open=True),
    "relative_band": Num(0.02, "relative convergence band, fraction of the initial error", lo=0, hi=1, lo_open=True),
    "observer_band": Num(0.1, "observer convergence band", "m/s^2 or rad/s^2", lo=0, lo_open=True),
    "chatter_window": Vec(2, None, "window of the chattering figures (default: steady window)", "s"),
    "safety_distance": Num(None, "distance no two vehicles may come closer than (reported when broken)", "m",
                           lo=0, lo_open=True),
    "stop_at_breach": Bool(False, "stop a run at the first breach of safety_distance (its records end there)"),
})

#: A scenario's ``[formation]`` (expanded into vehicles before :data:`SCHEMA` sees the file:
#: :func:`expand_formation`).
FORMATION = Table({
    "shape": Str(REQUIRED, "where the vehicles stand, on the leader's axes", SHAPES),
    "count": Num(REQUIRED, "vehicles, the leader included (per layer)", integer=True, lo=1),
    "spacing": Num(1.0, "distance between neighbours", "m", lo=0, lo_open=True),
    "topology": Str("tree", "who follows whom: nearest vehicle nearer the leader, the one before, or the leader",
                    TOPOLOGIES),
    "layers": Num(1, "copies of the shape stacked upward", integer=True, lo=1),
    "layer_spacing": Num(None, "height between layers (default: spacing)", "m", lo=0, lo_open=True),
    "offsets": Raw("shape = 'offsets': [x, y] or [x, y, z] of each vehicle, the leader's [0, 0] first", "list"),
    "gains": _follower.fields["gains"],
    "link": _follower.fields["link"],
    "law": Str("leader-follower", "every follower's formation law: the paper's on its leader, or consensus over "
               "its leader and followers", FORMATION_LAWS),
    "altitude": Str("reference", "every follower's altitude: the root's z_d plus the offsets, or the formation "
                    "law on lam_z", ALTITUDE_MODES),
    "change": Table({"at": Num(REQUIRED, "start of the change", "s", lo=0),
                     "duration": Num(REQUIRED, "its length", "s", lo=0, lo_open=True),
                     "shape": Str(None, "the new shape (default: the same)", SHAPES),
                     "spacing": Num(None, "its spacing (default: the same)", "m", lo=0, lo_open=True),
                     "layer_spacing": Num(None, "its layer spacing (default: the same)", "m", lo=0, lo_open=True),
                     "offsets": Raw("shape = 'offsets': the new offsets", "list")},
                    "a change to another shape: vehicle k moves to place k of it, its desired offsets along a "
                    "quintic (who follows whom stays)", default=None),
    "follower": Raw("every follower's vehicle keys (as [[vehicle]], without name, position and follower)", "table",
                    {}),
}, "vehicles placed in a shape behind the file's one [[vehicle]], its leader")

SCHEMA = Table({
    "name": Str(REQUIRED, "scenario name"),
    "description": Str("", "one line on what it shows"),
    "seed": Num(0, "seed of any randomness", integer=True, lo=0),
    "compare": StrList([], "controller kinds to run side by side on the same plant and reference", kind_names,
                       unique=True),
    "baseline_rule": Str("equal-gains", "how the baselines' gains are chosen", RULES),
    "baseline_bands": Table({k: Num(0.0, f"boundary layer on s of the {k.upper()} baseline (0: as written)", lo=0)
                             for k in KINDS if k != "nststsm"},
                            "a boundary layer for a compared baseline: sign(s) becomes s / band inside the band"),
    "sim": _sim,
    "analysis": _analysis,
    "vehicle": TableList(_vehicle, "one [[vehicle]] table per vehicle"),
})


@dataclass
class ScenarioFile:
    """A validated scenario file: the base scenario plus comparison and analysis settings."""

    name: str
    description: str
    scenario: Scenario
    compare: list[str]
    baseline_rule: str
    analysis: dict[str, Any]
    raw: dict[str, Any] = field(repr=False, default_factory=dict)
    source: str = ""
    baseline_bands: dict[str, float] = field(default_factory=dict)


def shipped() -> dict[str, Path]:
    """Names and paths of the scenario files shipped with the package."""
    root = resources.files("formflight") / "scenarios"
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".toml")}


def locate(name_or_path: str) -> Path:
    """A shipped scenario by name, or a file by path."""
    ship = shipped()
    if name_or_path in ship:
        return ship[name_or_path]
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ConfigError("scenario", name_or_path, "an existing .toml file")
        return p
    raise ConfigError("scenario", name_or_path, f"a shipped scenario {sorted(ship)} or a path to a .toml file",
                      closest(name_or_path, ship))


def read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}", "malformed TOML", f"valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), f"byte {exc.start} (0x{exc.object[exc.start]:02x})",
                          "a UTF-8 text file (TOML files are UTF-8)") from None
    except OSError as exc:
        raise ConfigError("scenario", str(path), f"a readable file ({exc.strerror})") from None


def parse_value(text: str) -> Any:
    """A ``--set`` value: parsed as TOML (numbers, booleans, lists, quoted strings), else kept as text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(raw: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted key in the raw file. ``vehicle.<name or index>.…`` addresses one vehicle."""
    parts = key.split(".")
    if not all(parts):
        raise ConfigError("--set", key, "a dotted key such as sim.dt or vehicle.leader.controller.kind")
    node: Any = raw
    for part in parts[:-1]:
        if isinstance(node, list):
            names = [v.get("name") for v in node]
            if part in names:
                node = node[names.index(part)]
            elif part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            else:
                raise ConfigError("--set", key, f"a vehicle name or index: {names}", closest(part, [str(n) for n in names]))
            continue
        if part not in node or not isinstance(node[part], (dict, list)):
            node[part] = {} if node.get(part) is None or not isinstance(node.get(part), (dict, list)) else node[part]
        node = node[part]
    if isinstance(node, list):
        raise ConfigError("--set", key, "a key inside one vehicle: vehicle.<name>.<key>")
    node[parts[-1]] = value


def load(name_or_path: str, overrides: dict[str, Any] | None = None) -> ScenarioFile:
    """Load, override, validate and build a scenario file."""
    path = locate(name_or_path)
    raw = apply_overrides(read_toml(path), overrides or {})
    return build(raw, source=str(path))


def apply_overrides(raw: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``raw`` with each ``--set`` override applied (:func:`apply_override`); a key of a vehicle that a
    ``[formation]`` places (``vehicle.f3.follower.link.loss``) expands the formation first, so that its
    followers can be addressed. Returns the table (expanded where that was needed)."""
    for k, v in overrides.items():
        try:
            apply_override(raw, k, v)
        except ConfigError:
            if "formation" not in raw or not k.startswith("vehicle."):
                raise
            raw = expand_formation(raw)  # the followers exist once placed
            apply_override(raw, k, v)
    return raw


def build(raw: dict[str, Any], source: str = "") -> ScenarioFile:
    """Validate a raw scenario table (as read from TOML) and build its objects (a ``[formation]`` table
    first expanded into its vehicles: :func:`expand_formation`; the ScenarioFile keeps the table as given,
    so that an override of ``formation.count`` places the vehicles again)."""
    return objects(SCHEMA.check("", copy.deepcopy(expand_formation(raw))), raw, source)


def expand_formation(raw: dict[str, Any]) -> dict[str, Any]:
    """A scenario table whose ``[formation]`` (shape, count, spacing, topology, layers, layer_spacing,
    offsets, gains, follower: :func:`formflight.model.shapes.formation_tables`) is replaced by the
    ``[[vehicle]]`` tables it places: the file's one vehicle leads, the others follow it. A table
    without ``[formation]`` is returned as it is."""
    if "formation" not in raw:
        return raw
    from ..model.shapes import formation_tables

    form = raw["formation"]
    if not isinstance(form, dict):
        raise ConfigError("formation", form, "a table (shape, count, spacing, topology, follower, ...)")
    vehicles = raw.get("vehicle", [])
    if not isinstance(vehicles, list) or len(vehicles) != 1 or not isinstance(vehicles[0], dict):
        raise ConfigError("vehicle", f"{len(vehicles) if isinstance(vehicles, list) else vehicles} tables",
                          "exactly one [[vehicle]] with [formation]: the formation's leader")
    form = FORMATION.check("formation", copy.deepcopy(form))
    for key in ("gains", "link", "law", "altitude"):  # given or not at all (each follower's own defaults)
        if key not in raw["formation"]:
            del form[key]
    form = {k: v for k, v in form.items() if v is not None}
    if "change" in form:
        form["change"] = {k: v for k, v in form["change"].items() if v is not None}
    out = {k: v for k, v in raw.items() if k != "formation"}
    out["vehicle"] = formation_tables(copy.deepcopy(vehicles[0]), form)
    return out


def objects(cfg: dict[str, Any], raw: dict[str, Any] | None = None, source: str = "") -> ScenarioFile:
    """The objects of a scenario table already checked by :data:`SCHEMA` (defaults filled).

    The constructors check every value again (the API is as strict as the files): the tests
    hand this function values the schema refuses and expect the same refusal from them.
    """
    sim = _build_sim(cfg["sim"])
    vehicles = tuple(_build_vehicle(f"vehicle[{i}]", v) for i, v in enumerate(cfg["vehicle"]))
    scen = _wrap("vehicle", lambda: Scenario(vehicles=vehicles, sim=sim, name=cfg["name"],
                                             description=cfg["description"], seed=cfg["seed"]))
    a = cfg["analysis"]
    t_final = sim.t_final
    if a["steady_window"] is None:
        a["steady_window"] = [t_final / 2, t_final]
    if a["chatter_window"] is None:
        a["chatter_window"] = list(a["steady_window"])
    if a.get("stop_at_breach") and a.get("safety_distance") is None:
        raise ConfigError("analysis.stop_at_breach", True, "a safety_distance to stop at (analysis.safety_distance)")
    for key in ("steady_window", "chatter_window"):
        t0, t1 = a[key]
        if t1 > t_final:  # a shortened run (e.g. --t-final): clip the window, or use the second half
            t0, t1 = (t0, t_final) if t0 < t_final else (t_final / 2, t_final)
            a[key] = [t0, t1]
        if not 0 <= t0 < t1:
            raise ConfigError(f"analysis.{key}", a[key], "[t0, t1] with 0 <= t0 < t1")
    return ScenarioFile(cfg["name"], cfg["description"], scen, cfg["compare"], cfg["baseline_rule"], a,
                        cfg if raw is None else raw, source,
                        {k: b for k, b in cfg["baseline_bands"].items() if nonnegative(f"baseline_bands.{k}", b) > 0})


def _wrap(prefix: str, make):
    """Build an object; re-raise a constructor's ConfigError under the file's key path."""
    try:
        return make()
    except ConfigError as err:
        if err.field.startswith(prefix):
            raise
        leaf = err.field.split(".", 1)[-1] if "." in err.field else err.field
        raise ConfigError(f"{prefix}.{leaf}", err.value, err.allowed, err.hint) from None


def _build_sim(s: dict[str, Any]) -> SimConfig:
    cf = s["command_filter"]
    return _wrap("sim", lambda: SimConfig(
        dt=s["dt"], t_final=s["t_final"], integrator=s["integrator"], control_every=s["control_every"],
        record_every=s["record_every"], divergence_bound=s["divergence_bound"],
        command_filter=CommandFilter(**cf)))


def _params_from(path: str, v: Any) -> VehicleParams | None:
    if v is None:
        return None
    if isinstance(v, str):
        return preset(v)
    base = preset(v["preset"])
    tau = v.get("motor_time_constant")
    if tau is not None:
        if base.rotors is None:
            raise ConfigError(f"{path}.motor_time_constant", tau, f"a preset with rotors, not {v['preset']!r}")
        base = base.replace(rotors=base.rotors.replace(motor_time_constant=tau))
    changes = {k: (tuple(x) if k == "inertia" else x) for k, x in v.items()
               if k not in ("preset", "motor_time_constant") and x is not None}
    return _wrap(path, lambda: base.replace(**changes))


def _reference_from(r: dict[str, Any] | None) -> Reference | None:
    if r is None:
        return None
    k = r["kind"]
    if k == "circle":
        return circle(r["radius"], r["period"], r["altitude"])
    if k == "s_curve":
        return s_curve(r["amplitude"], r["period"], r["speed"], r["altitude"])
    if k == "hover":
        return hover(r["x"], r["y"], r["z"], r["psi"])
    if k == "step":
        return step(r["x"], r["y"], r["z"], r["dx"], r["dy"], r["dz"], r["at"])
    return Reference(**{a: Axis(**r[a]) for a in ("x", "y", "z", "psi")})


def _one_disturbance(d: dict[str, Any]) -> D.Disturbance:
    k = d["kind"]
    if k == "none":
        return D.NONE
    if k == "constant":
        return D.constant(d["value"], d.get("t_start", 0.0) or 0.0)
    if k == "step_sine":
        return D.step_sine(d["step_time"], d["step"], d["sine_time"], d["amplitude"], d["period"])
    if k == "table6":
        return D.TABLE6[d["row"]]
    return D.Disturbance(tuple(D.Segment(**s) for s in d["segments"]), description="segments")


def _disturbance_from(path: str, d: dict[str, Any]) -> tuple[D.Disturbance, ...]:
    per = {c: d[c] for c in D.CHANNELS if d.get(c) is not None}
    if d.get("kind") is not None:
        if per:
            raise ConfigError(f"{path}.kind", d["kind"], "either kind (all channels) or per-channel keys, not both")
        flat = {k: v for k, v in d.items() if v is not None and k not in D.CHANNELS}
        one = _dist_one.check(path, flat)
        return (_wrap(path, lambda: _one_disturbance(one)),) * 6
    stray = [k for k, v in d.items() if v is not None and k not in D.CHANNELS]
    if stray:
        raise ConfigError(f"{path}.{stray[0]}", d[stray[0]], "a key of a disturbance with kind (set kind too)")
    return tuple(_wrap(f"{path}.{c}", lambda c=c: _one_disturbance(per[c])) if c in per else D.NONE
                 for c in D.CHANNELS)


_GAIN_KEYS = {"nststsm": ("beta", "k1", "k2", "k3", "p1", "q1"), "stsm": ("c", "k1", "k2"),
              "fntsm": ("b", "ka", "kb", "a", "gamma1", "r", "p", "q"), "tsm": ("beta", "k", "p", "q", "eps"),
              "geometric": ("kx", "kv", "kR", "kOmega")}
_GAIN_CLS = {"nststsm": NSTSTSMGains, "stsm": STSMGains, "fntsm": FNTSMGains, "tsm": TSMGains,
             "geometric": GeometricGains}


def gains_from(path: str, kind: str, g: Any):
    """Gains of law ``kind`` from a preset name or a table (unset keys: the law's defaults)."""
    law = ControllerKind.parse(kind)
    if isinstance(law, RegisteredLaw):
        if isinstance(g, str) or g.get("preset"):
            raise ConfigError(f"{path}.preset" if not isinstance(g, str) else path, g if isinstance(g, str) else
                              g["preset"], f"a gains table for the registered law {kind!r} (presets are NSTSTSM gains)")
        given = {k: v for k, v in g.items() if v is not None}
        for k in given:
            if k not in law.gains:
                raise ConfigError(f"{path}.{k}", given[k], f"a gain of {kind}: {list(law.gains)}",
                                  closest(k, law.gains))
        return _wrap(path, lambda: LawGains(kind, {k: tuple(v) for k, v in given.items()}))
    if isinstance(g, str):
        if kind != "nststsm":
            raise ConfigError(path, g, f"a gains table for kind {kind!r} (presets are NSTSTSM gains)")
        return paper_gains(g.removeprefix("paper-"))
    base = paper_gains(g["preset"].removeprefix("paper-")) if g.get("preset") else None
    if base is not None and kind != "nststsm":
        raise ConfigError(f"{path}.preset", g["preset"], f"no preset for kind {kind!r}")
    given = {k: v for k, v in g.items() if v is not None and k != "preset"}
    for k in given:
        if k not in _GAIN_KEYS[kind]:
            raise ConfigError(f"{path}.{k}", given[k], f"a gain of {kind}: {list(_GAIN_KEYS[kind])}",
                              closest(k, _GAIN_KEYS[kind]))
    cls = _GAIN_CLS[kind]
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in given.items()}
    if base is not None:
        kwargs = {**{f: getattr(base, f) for f in _GAIN_KEYS["nststsm"]}, **kwargs}
    return _wrap(path, lambda: cls(**kwargs))


def _controller_from(path: str, c: dict[str, Any]) -> ControllerConfig:
    kind = _wrap(path, lambda: ControllerKind.parse(c["kind"])).value
    gains = gains_from(f"{path}.gains", kind, c["gains"])
    if _wrap(path, lambda: positive("time_scale", c["time_scale"])) != 1.0:
        if kind != "nststsm":
            raise ConfigError(f"{path}.time_scale", c["time_scale"], "1 for laws other than nststsm")
        gains = time_scaled(gains, c["time_scale"])
    b = c["bands"]
    bands = Bands() if b == "none" else Bands.recommended() if b == "recommended" else Bands(tuple(b["e2"]), tuple(b["s"]))
    obs = _wrap(f"{path}.observer", lambda: ObserverGains(c["observer"]["kd1"], c["observer"]["kd2"],
                                                          c["observer"]["gamma"]))
    return _wrap(path, lambda: ControllerConfig(kind=kind, gains=gains, observer=obs, use_observer=c["use_observer"],
                                                bands=bands, anti_windup=c["anti_windup"]))


def _build_vehicle(path: str, v: dict[str, Any]) -> VehicleSpec:
    name = v["name"]
    params = _params_from(f"{path}.params", v["params"])
    model = _params_from(f"{path}.model", v["model"])
    err = v["model_error"]
    if err["mass"] or err["inertia"]:
        base = model or params
        model = _wrap(f"{path}.model_error", lambda: base.replace(
            mass=base.mass * (1 + err["mass"]), inertia=tuple(i * (1 + err["inertia"]) for i in base.inertia)))
    lim = dict(v["limits"])
    lag = v["actuator_lag"]
    if v["actuator_model"] == "rotors":
        rotors = params.rotors
        if rotors is None:
            raise ConfigError(f"{path}.actuator_model", "rotors", "a params preset with rotors (e.g. 'crazyflie')")
        if lag:
            raise ConfigError(f"{path}.actuator_lag", lag, "unset with actuator_model = 'rotors' (the rotors' motor "
                              f"time constant, {rotors.motor_time_constant:g} s, is the lag)")
        lag = rotors.motor_time_constant
        lim["rotor_thrust_max"] = rotors.thrust_max
        lim["drag_to_thrust"] = rotors.drag_to_thrust
    follower = None
    if v["follower"] is not None:
        f = v["follower"]
        fg = f["gains"]
        gains = _wrap(f"{path}.follower.gains", lambda: FormationGains(fg["c_m"], fg["k_m1"], fg["k_m2"], fg["k_m3"],
                                                                       fg["band"], fg["c_z"], fg["k_z1"], fg["k_z2"],
                                                                       fg["k_z3"]))
        link = _wrap(f"{path}.follower.link", lambda: Link(f["link"]["latency"], f["link"]["loss"]))
        change = None if f["change"] is None else _wrap(f"{path}.follower.change", lambda: ShapeChange(**f["change"]))
        follower = _wrap(f"{path}.follower", lambda: FollowerSpec(
            f["leader"], f["lam_x"], f["lam_y"], f["psi_rel"], f["dz"], gains, link, f["altitude"], f["law"],
            tuple(f["neighbours"]), change))
    tilt = _wrap(f"{path}.limits", lambda: math.radians(finite("tilt_max_deg", lim["tilt_max_deg"])))
    limits = _wrap(f"{path}.limits", lambda: Limits(tilt, lim["uz_floor"], lim["thrust_min"], lim["thrust_max"],
                                                    lim["roll_pitch_input_max"], lim["yaw_torque_max"],
                                                    lim["rotor_thrust_max"], lim["drag_to_thrust"]))
    ref = _reference_from(v["reference"])
    if follower is None and ref is None:
        raise ConfigError(f"{path}.reference", "missing", "a reference table for a vehicle without follower")
    if follower is not None and ref is not None:
        raise ConfigError(f"{path}.reference", ref.name, "no reference for a follower (the formation law gives it)")
    return VehicleSpec(name=name, params=params, model=model, controller=_controller_from(f"{path}.controller",
                                                                                          v["controller"]),
                       reference=ref, follower=follower, position=v["position"], attitude=v["attitude"],
                       velocity=v["velocity"], rates=v["rates"],
                       disturbance=_disturbance_from(f"{path}.disturbance", v["disturbance"]), limits=limits,
                       actuator_lag=lag, plant=v["plant"],
                       sensors=_wrap(f"{path}.sensors", lambda: Sensors(**v["sensors"])),
                       wind=_wind_from(f"{path}.wind", v["wind"]),
                       faults=tuple(_wrap(f"{path}.fault[{k}]", lambda f=f: RotorFault(**f))
                                    for k, f in enumerate(v["fault"])))


def _wind_from(path: str, w: dict[str, Any] | None) -> Wind | None:
    if w is None:
        return None
    gust = None if w["gust"] is None else _wrap(f"{path}.gust", lambda: Gust(**w["gust"]))
    return _wrap(path, lambda: Wind(mean=w["mean"], turbulence=w["turbulence"], speed_at_6m=w["speed_at_6m"],
                                    altitude=w["altitude"], gust=gust))


# TrackingController.from_scenario takes names and paths through this module's loader
stepwise.set_scenario_loader(lambda name_or_path: load(name_or_path).scenario)
