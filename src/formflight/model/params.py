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

#: Rotor layouts: the arms' angles from the body x axis (rad) for rotors 1-4, and the sign of each
#: rotor's drag torque on the body about z (rotors 1 and 3 spin one way, 2 and 4 the other).
CONFIGURATIONS = {
    "+": ((0.0, math.pi / 2, math.pi, 3 * math.pi / 2), (1.0, -1.0, 1.0, -1.0)),
    "x": ((math.pi / 4, 3 * math.pi / 4, 5 * math.pi / 4, 7 * math.pi / 4), (1.0, -1.0, 1.0, -1.0)),
}


@dataclass(frozen=True)
class Rotors:
    """Four rotors and their motors: what the full rigid-body plant (:mod:`formflight.model.rigid_body`)
    turns rotor speeds into forces and torques with.

    A rotor at speed ``w`` (rad/s) gives thrust ``k_f w^2`` along the body z axis and drag torque
    ``k_m w^2`` about it; a motor follows its speed command with a first-order lag
    ``w' = (w_cmd - w) / tau_m``, its speed within ``[speed_min, speed_max]``. Rotor drag is the
    force ``-k_rd (w_1 + ... + w_4) v_b`` on the body-frame velocity's components in the rotor plane.

    Attributes
    ----------
    thrust_coefficient : float
        k_f, N s^2/rad^2.
    torque_coefficient : float
        k_m, N m s^2/rad^2.
    speed_min, speed_max : float
        Rotor speed range, rad/s.
    motor_time_constant : float
        tau_m, s (0: the speed follows its command at once).
    configuration : str
        ``"x"`` or ``"+"`` (:data:`CONFIGURATIONS`).
    rotor_drag : float
        k_rd, N s/m per rad/s of summed rotor speed (0: none).
    rotor_inertia : float
        J_r of one rotor about its axis, kg m^2: the gyroscopic torque ``J_r (omega x e3) sum_i s_i w_i``
        (``s_i`` the sign of rotor i's drag torque on the body, opposite to its spin).
    source : str
        Where the numbers come from.
    """

    thrust_coefficient: float
    torque_coefficient: float
    speed_min: float
    speed_max: float
    motor_time_constant: float = 0.0
    configuration: str = "x"
    rotor_drag: float = 0.0
    rotor_inertia: float = 0.0
    source: str = ""

    def __post_init__(self) -> None:
        positive("rotors.thrust_coefficient", self.thrust_coefficient)
        positive("rotors.torque_coefficient", self.torque_coefficient)
        nonnegative("rotors.speed_min", self.speed_min)
        if not positive("rotors.speed_max", self.speed_max) > self.speed_min:
            raise ConfigError("rotors.speed_max", self.speed_max, f"> speed_min = {self.speed_min}")
        if not math.isfinite(self.speed_max):
            raise ConfigError("rotors.speed_max", self.speed_max, "a finite rotor speed, rad/s")
        nonnegative("rotors.motor_time_constant", self.motor_time_constant)
        if self.configuration not in CONFIGURATIONS:
            raise ConfigError("rotors.configuration", self.configuration, f"one of {sorted(CONFIGURATIONS)}",
                              closest(str(self.configuration), CONFIGURATIONS))
        nonnegative("rotors.rotor_drag", self.rotor_drag)
        nonnegative("rotors.rotor_inertia", self.rotor_inertia)

    @property
    def thrust_max(self) -> float:
        """The largest thrust of one rotor, ``k_f speed_max^2`` (N)."""
        return self.thrust_coefficient * self.speed_max ** 2

    @property
    def thrust_min(self) -> float:
        """The smallest thrust of one rotor, ``k_f speed_min^2`` (N)."""
        return self.thrust_coefficient * self.speed_min ** 2

    @property
    def drag_to_thrust(self) -> float:
        """kappa = k_m / k_f (m): a rotor's drag torque per unit of its thrust."""
        return self.torque_coefficient / self.thrust_coefficient

    def replace(self, **changes: object) -> Rotors:
        return dataclasses.replace(self, **changes)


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
    rotors : Rotors or None
        The vehicle's rotors and motors (None: the paper's ideal inputs).
    """

    mass: float
    gravity: float
    arm_length: float
    inertia: tuple[float, float, float]
    drag_translational: float = 0.0
    drag_rotational: float = 0.0
    rotors: Rotors | None = None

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
        if self.rotors is not None and not isinstance(self.rotors, Rotors):
            raise ConfigError("rotors", self.rotors, "a Rotors or None")

    def replace(self, **changes: object) -> VehicleParams:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


#: Table 1 of the paper: m = 2 kg, g = 9.8, l = 0.2 m, Ix = Iy = 1.25, Iz = 2.5 kg m^2,
#: kd = ktau = 0.01.
PAPER = VehicleParams(mass=2.0, gravity=9.8, arm_length=0.2, inertia=(1.25, 1.25, 2.5),
                      drag_translational=0.01, drag_rotational=0.01)

_RPM = 2 * math.pi / 60  # rad/s per rpm
#: The Crazyflie 2.x rotors. k_f = 3.16e-10 N/rpm^2 and k_m = 7.94e-12 N m/rpm^2 (Foerster 2015, below;
#: the values gym-pybullet-drones' cf2x model carries), converted to rad/s; speed_max from that
#: model's thrust-to-weight ratio of 2.25 (four rotors give 2.25 m g); rotor drag 9.1785e-7 N s/m per
#: rad/s of summed speed (Foerster's drag-matrix xy diagonal); rotor inertia about 3.5e-8 kg m^2,
#: estimated as a 0.2 g propeller of 46 mm span (a rod, m L^2 / 12), a value of little weight (the
#: gyroscopic torque it gives is about 1e-3 of the control torques); the motor time constant
#: 0.072 s is the first-order lag of the third-party Crazyflie simulator that issue 17's flight
#: tests used (brushed coreless motors answer in tens of ms). The X layout, as the Crazyflie flies.
CRAZYFLIE_ROTORS = Rotors(
    thrust_coefficient=3.16e-10 / _RPM ** 2, torque_coefficient=7.94e-12 / _RPM ** 2, speed_min=0.0,
    speed_max=math.sqrt(2.25 * 0.027 * 9.81 / 4 / (3.16e-10 / _RPM ** 2)), motor_time_constant=0.072,
    configuration="x", rotor_drag=9.1785e-7, rotor_inertia=3.5e-8,
    source="Foerster 2015 (ETH BSc thesis) via gym-pybullet-drones cf2x; motor lag from issue 17")

#: Bitcraze Crazyflie 2.x nano quadrotor. Mass 0.027 kg (Bitcraze datasheet, 27 g);
#: inertia Ixx = 1.395e-5, Iyy = 1.436e-5, Izz = 2.173e-5 kg m^2 and arm (centre to
#: motor) 0.046 m from J. Foerster, "System identification of the Crazyflie 2.0 nano
#: quadrocopter", BSc thesis, ETH Zurich, 2015. Linear drag lumped to about
#: 9.1e-3 N s/m and rotational drag to 1e-7 N m s from the same report's drag-matrix
#: diagonal at hover rotor speed (order of magnitude; the real drag is rotor-speed
#: dependent: the full rigid body models it so, :data:`CRAZYFLIE_ROTORS`). Maximum total
#: thrust about 0.6 N (thrust-to-weight 2.25).
CRAZYFLIE = VehicleParams(mass=0.027, gravity=9.81, arm_length=0.046,
                          inertia=(1.395e-5, 1.436e-5, 2.173e-5),
                          drag_translational=9.1e-3, drag_rotational=1e-7, rotors=CRAZYFLIE_ROTORS)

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
