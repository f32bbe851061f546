"""formflight: quadrotor trajectory tracking and leader-follower formation flight with sliding-mode control.

Implements Dou, Wu, Xie et al., "Trajectory tracking and formation control of
quadrotor UAVs based on modified super twisting sliding mode method", Sci Rep 15,
24039 (2025): the plant (1)-(5), finite-time disturbance observers (21)-(22),
the NSTSTSM controller (33)-(34), the formation model (6)-(11) and controller
(54)-(55), and the STSM, FNTSM and TSM baselines.
"""

from .control.formation import FollowerSpec, FormationGains, Link, ShapeChange
from .control.gains import (
    Bands,
    ControllerConfig,
    ControllerKind,
    FNTSMGains,
    NSTSTSMGains,
    STSMGains,
    TSMGains,
    equal_gain_baseline,
    paper_gains,
    time_scaled,
)
from .control.registry import LawGains, RegisteredLaw, register_law, registered_names, unregister_law
from .core.errors import ConfigError
from .core.version import __version__  # noqa: F401
from .model.disturbances import TABLE6, Disturbance, Segment, constant, from_function, step_sine
from .model.dynamics import plant_rhs
from .model.observers import ObserverGains
from .model.params import CRAZYFLIE, PAPER, Limits, VehicleParams, preset
from .model.trajectories import Axis, Reference, circle, hover, s_curve, step
from .scenarios import files as _scenario_files  # noqa: F401  (names and paths for from_scenario)
from .sim.config import CommandFilter, Integrator, Scenario, SimConfig, VehicleSpec
from .sim.engine import simulate, simulate_batch
from .sim.result import BatchResult, SimResult
from .sim.stepwise import TrackingController

__all__ = [
    "Axis", "Bands", "BatchResult", "CRAZYFLIE", "CommandFilter", "ConfigError", "ControllerConfig",
    "ControllerKind", "Disturbance", "FNTSMGains", "FollowerSpec", "FormationGains", "Link", "Integrator", "LawGains",
    "Limits", "NSTSTSMGains", "ObserverGains", "PAPER", "Reference", "RegisteredLaw", "STSMGains", "Scenario", "Segment",
    "ShapeChange", "SimConfig",
    "SimResult", "TABLE6", "TSMGains", "VehicleParams", "VehicleSpec", "circle", "constant",
    "equal_gain_baseline", "from_function", "hover", "paper_gains", "preset", "register_law", "registered_names",
    "s_curve", "simulate", "simulate_batch", "step", "step_sine", "time_scaled", "TrackingController", "plant_rhs",
    "unregister_law",
]
