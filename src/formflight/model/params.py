"""Vehicle parameters (paper Table 1) and actuator/command limits.

All quantities are SI: kg, m, kg m^2, s. The drag coefficients follow the paper's
model (1)-(2): translational drag force ``-kd * v`` (N per m/s) and rotational drag
torque ``-ktau * omega`` (N m per rad/s).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from ..core.errors import ConfigError, closest
from ..core.validation import nonnegative, positive


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body parameters of one quadrotor, as used by eqs (1)-(2) and (5).

    Attributes
    ----------
    mass : float
        m, kg.
    gravity : float
        g, m/s^2.
    arm_length : float
        l, m: rotor centre to centre of mass; body roll/pitch torques are ``l u2``, ``l u3``.
    inertia : tuple of float
        (Ix, Iy, Iz), kg m^2.
    drag_translational : float
        kd, N s/m.
    drag_rotational : float
        ktau, N m s/rad.
    """

    mass: float
    gravity: float
    arm_length: float
    inertia: tuple[float, float, float]
    drag_translational: float = 0.0
    drag_rotational: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive("mass", self.mass))
        object.__setattr__(self, "gravity", positive("gravity", self.gravity))
        object.__setattr__(self, "arm_length", positive("arm_length", self.arm_length))
        inertia = tuple(self.inertia) if not isinstance(self.inertia, (int, float)) else None
        if inertia is None or len(inertia) != 3:
            raise ConfigError("inertia", self.inertia, "three positive numbers (Ix, Iy, Iz) in kg m^2")
        object.__setattr__(self, "inertia", tuple(positive(f"inertia[{i}]", v) for i, v in enumerate(inertia)))
        object.__setattr__(self, "drag_translational", nonnegative("drag_translational", self.drag_translational))
        object.__setattr__(self, "drag_rotational", nonnegative("drag_rotational", self.drag_rotational))

    def replace(self, **changes: object) -> VehicleParams:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


#: Table 1 of the paper: m = 2 kg, g = 9.8, l = 0.2 m, Ix = Iy = 1.25, Iz = 2.5 kg m^2,
#: kd = ktau = 0.01.
PAPER = VehicleParams(mass=2.0, gravity=9.8, arm_length=0.2, inertia=(1.25, 1.25, 2.5),
                      drag_translational=0.01, drag_rotational=0.01)

#: Bitcraze Crazyflie 2.x nano quadrotor. Mass 0.027 kg (Bitcraze datasheet, 27 g);
#: inertia Ixx = 1.395e-5, Iyy = 1.436e-5, Izz = 2.173e-5 kg m^2 and arm (centre to
#: motor) 0.046 m from J. Foerster, "System identification of the Crazyflie 2.0 nano
#: quadrocopter", BSc thesis, ETH Zurich, 2015. Linear drag lumped to about
#: 9.1e-3 N s/m and rotational drag to 1e-7 N m s from the same report's drag-matrix
#: diagonal at hover rotor speed (order of magnitude; the real drag is rotor-speed
#: dependent). Maximum total thrust about 0.6 N (thrust-to-weight about 2.2).
CRAZYFLIE = VehicleParams(mass=0.027, gravity=9.81, arm_length=0.046,
                          inertia=(1.395e-5, 1.436e-5, 2.173e-5),
                          drag_translational=9.1e-3, drag_rotational=1e-7)

PRESETS: dict[str, VehicleParams] = {"paper": PAPER, "crazyflie": CRAZYFLIE}


def preset(name: str) -> VehicleParams:
    """Return a named vehicle preset (``"paper"`` or ``"crazyflie"``)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ConfigError("vehicle preset", name, f"one of {sorted(PRESETS)}", closest(name, PRESETS)) from None


@dataclass(frozen=True)
class Limits:
    """Limits on the commands; recorded in every result.

    The paper has none. **[choice]** (equations.md, eq (4)): the arcsin argument is
    clipped to [-1, 1], ``uz + g`` is kept above ``uz_floor`` and the desired tilt
    angles are limited to ``tilt_max``. Thrust and torque limits default to none.

    Attributes
    ----------
    tilt_max : float
        Limit on |phi_d| and |theta_d|, rad (default 60 degrees).
    uz_floor : float
        Lower bound on ``uz + g`` in (4), m/s^2.
    thrust_min, thrust_max : float
        Bounds on u1, N.
    roll_pitch_input_max : float
        Bound on |u2|, |u3| (N; torques are ``l u2``, ``l u3``).
    yaw_torque_max : float
        Bound on |u4|, N m.
    rotor_thrust_max : float
        Thrust of each of four rotors in the plus configuration, N (inf: no rotors modelled). When
        finite, the commands pass, after the bounds above, through
        :func:`formflight.model.rotors.prioritized_inputs`: the inputs the rotors can give, roll and
        pitch first, then thrust, then yaw.
    drag_to_thrust : float
        The propellers' drag-torque to thrust ratio kappa, m (yaw torque ``kappa (f1 - f2 + f3 - f4)``).
    """

    tilt_max: float = math.radians(60.0)
    uz_floor: float = 0.1
    thrust_min: float = 0.0
    thrust_max: float = math.inf
    roll_pitch_input_max: float = math.inf
    yaw_torque_max: float = math.inf
    rotor_thrust_max: float = math.inf
    drag_to_thrust: float = 0.016

    def __post_init__(self) -> None:
        tilt = positive("limits.tilt_max", self.tilt_max)
        if tilt >= math.pi / 2:
            raise ConfigError("limits.tilt_max", self.tilt_max, "0 < tilt_max < pi/2 rad")
        positive("limits.uz_floor", self.uz_floor)
        nonnegative("limits.thrust_min", self.thrust_min)
        for name in ("thrust_max", "roll_pitch_input_max", "yaw_torque_max", "rotor_thrust_max"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(v) or v <= 0:
                raise ConfigError(f"limits.{name}", v, "a number > 0 (inf for no limit)")
        if self.thrust_max <= self.thrust_min:
            raise ConfigError("limits.thrust_max", self.thrust_max, f"> thrust_min = {self.thrust_min}")
        positive("limits.drag_to_thrust", self.drag_to_thrust)
