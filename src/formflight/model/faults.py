"""Rotor faults on the full rigid body: a loss of effectiveness and a stuck rotor.

A **loss** of ``fraction`` on rotor i from time ``at`` scales its thrust and drag torque by
``eta_i = 1 - fraction`` (a damaged propeller or a weak motor): ``f_i = eta_i k_f w_i^2``. A **stuck**
rotor turns at ``speed`` (rad/s) from ``at`` on, whatever it is commanded. Both act through the mixer
(:func:`formflight.model.rotors.mixer_matrix`); the controller and its observer see only their effect.
Rotors are numbered 1 to 4 as in the layouts of :data:`formflight.model.params.CONFIGURATIONS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import ConfigError, closest
from ..core.validation import finite, nonnegative

KINDS = ("loss", "stuck")


@dataclass(frozen=True)
class RotorFault:
    """One rotor's fault (module docstring).

    Attributes
    ----------
    rotor : int
        1 to 4.
    at : float
        Its start, s.
    kind : str
        ``"loss"`` or ``"stuck"``.
    fraction : float
        The lost fraction of thrust (``loss``), 0 to 1.
    speed : float
        The speed it sticks at (``stuck``), rad/s.
    """

    rotor: int
    at: float
    kind: str = "loss"
    fraction: float = 0.0
    speed: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.rotor, bool) or not isinstance(self.rotor, (int, np.integer)) or not 1 <= self.rotor <= 4:
            raise ConfigError("fault.rotor", self.rotor, "a rotor number from 1 to 4")
        finite("fault.at", self.at)
        if self.kind not in KINDS:
            raise ConfigError("fault.kind", self.kind, f"one of {list(KINDS)}", closest(str(self.kind), KINDS))
        if not 0.0 <= finite("fault.fraction", self.fraction) <= 1.0:
            raise ConfigError("fault.fraction", self.fraction, "a fraction from 0 to 1 of the rotor's thrust")
        nonnegative("fault.speed", self.speed)


def fault_arrays(faults, speed_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(loss time, effectiveness, stuck time, stuck speed)`` per rotor (4 each; inf: no fault), for the
    flight loop. Two faults of one kind on one rotor are refused; a stuck speed above ``speed_max`` too."""
    loss_t, eff = np.full(4, np.inf), np.ones(4)
    stuck_t, stuck_w = np.full(4, np.inf), np.zeros(4)
    for f in faults:
        i = f.rotor - 1
        if f.kind == "loss":
            if np.isfinite(loss_t[i]):
                raise ConfigError("fault.rotor", f.rotor, "one loss per rotor")
            loss_t[i], eff[i] = f.at, 1.0 - f.fraction
        else:
            if np.isfinite(stuck_t[i]):
                raise ConfigError("fault.rotor", f.rotor, "one stuck fault per rotor")
            if f.speed > speed_max:
                raise ConfigError("fault.speed", f.speed, f"a rotor speed up to the rotors' {speed_max:g} rad/s")
            stuck_t[i], stuck_w[i] = f.at, f.speed
    return loss_t, eff, stuck_t, stuck_w
