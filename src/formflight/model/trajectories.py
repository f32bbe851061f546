"""Reference trajectories with exact first and second derivatives.

Each axis of a reference (x, y, z in m; psi in rad) is
``p(t) = c0 + c1 t + c2 t^2 + A sin(w t + ph)``, which covers the paper's circle
and S-curve exactly and is evaluated in closed form inside the engine, plus an optional step
of size ``step`` at ``step_time`` (a jump of the value; its derivatives stay those of the rest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import ConfigError
from ..core.jit import jit, jit_inline
from ..core.validation import finite, positive
from . import rows as L


@jit_inline
def axis_state(t, c0, c1, c2, amplitude, omega, sn, cs):
    """Value, rate and acceleration at time t of the axis ``c0 + c1 t + c2 t^2 + A sin(omega t + phase)``,
    given ``sn, cs`` = sin and cos of ``omega t + phase`` (unused where ``A = 0``).

    Returns
    -------
    tuple of float
        ``(p, p', p'')``.
    """
    p = c0 + c1 * t + c2 * t * t
    v = c1 + 2.0 * c2 * t
    acc = 2.0 * c2
    if amplitude != 0.0:
        p += amplitude * sn
        v += amplitude * omega * cs
        acc -= amplitude * omega * omega * sn
    return (p, v, acc)


@jit
def axis_eval(ref, i, ax, t):
    """:func:`axis_state` of axis ``ax`` of the packed reference ``ref[i]`` (rows of
    :mod:`formflight.model.rows`), with libm's sine and cosine where the axis has a sine."""
    a = ref[i, ax, L.R_A]
    w = ref[i, ax, L.R_W]
    sn, cs = 0.0, 0.0
    if a != 0.0:
        ph = w * t + ref[i, ax, L.R_PH]
        sn = math.sin(ph)
        cs = math.cos(ph)
    p, v, acc = axis_state(t, ref[i, ax, L.R_C0], ref[i, ax, L.R_C1], ref[i, ax, L.R_C2], a, w, sn, cs)
    if t >= ref[i, ax, L.R_TS]:
        p += ref[i, ax, L.R_SZ]
    return p, v, acc


@dataclass(frozen=True)
class Axis:
    """One reference axis ``c0 + c1 t + c2 t^2 + amplitude sin(omega t + phase)``, plus ``step`` from
    ``step_time`` on (a jump: inf, the default, for none)."""

    c0: float = 0.0
    c1: float = 0.0
    c2: float = 0.0
    amplitude: float = 0.0
    omega: float = 0.0
    phase: float = 0.0
    step_time: float = math.inf
    step: float = 0.0

    def __post_init__(self) -> None:
        for n in ("c0", "c1", "c2", "amplitude", "omega", "phase", "step"):
            object.__setattr__(self, n, finite(f"reference.{n}", getattr(self, n)))
        if self.step_time != math.inf:
            object.__setattr__(self, "step_time", finite("reference.step_time", self.step_time))
        elif self.step != 0.0:
            raise ConfigError("reference.step_time", self.step_time, f"a finite time for the step of {self.step:g}")

@dataclass(frozen=True)
class Reference:
    """A reference ``(x_d, y_d, z_d, psi_d)`` built from four :class:`Axis`."""

    x: Axis = Axis()
    y: Axis = Axis()
    z: Axis = Axis()
    psi: Axis = Axis()
    name: str = "custom"

    def __post_init__(self) -> None:
        for n in ("x", "y", "z", "psi"):
            if not isinstance(getattr(self, n), Axis):
                raise ConfigError(f"reference.{n}", getattr(self, n), "an Axis")

    def evaluate(self, t: np.ndarray | float) -> dict[str, np.ndarray]:
        """Position, velocity and acceleration (each ``(..., 3)``) and psi, psi', psi''."""
        t = np.asarray(t, dtype=float)
        out = np.empty((4, 3) + t.shape)
        for i, ax in enumerate((self.x, self.y, self.z, self.psi)):
            c0, c1, c2, a, w, ph = ax.c0, ax.c1, ax.c2, ax.amplitude, ax.omega, ax.phase
            sn = np.sin(w * t + ph)
            cs = np.cos(w * t + ph)
            out[i, 0] = c0 + c1 * t + c2 * t * t + a * sn + np.where(t >= ax.step_time, ax.step, 0.0)
            out[i, 1] = c1 + 2 * c2 * t + a * w * cs
            out[i, 2] = 2 * c2 - a * w * w * sn
        return {"position": np.moveaxis(out[:3, 0], 0, -1), "velocity": np.moveaxis(out[:3, 1], 0, -1),
                "acceleration": np.moveaxis(out[:3, 2], 0, -1), "psi": out[3, 0], "psi_rate": out[3, 1],
                "psi_acc": out[3, 2]}


def circle(radius: float = 1.0, period: float = 5.0, altitude: float = 1.0) -> Reference:
    """The paper's experiment-1 circle: ``x_d = r sin(2 pi t/T), y_d = r cos(2 pi t/T), z_d = h, psi_d = 0``.

    Parameters
    ----------
    radius : float
        r > 0, m.
    period : float
        T > 0, s.
    altitude : float
        h, m.
    """
    w = 2 * math.pi / positive("reference.period", period)
    radius = positive("reference.radius", radius)
    return Reference(x=Axis(amplitude=radius, omega=w), y=Axis(amplitude=radius, omega=w, phase=math.pi / 2),
                     z=Axis(c0=finite("reference.altitude", altitude)), name="circle")


def step(x: float = 0.0, y: float = 0.0, z: float = 1.0, dx: float = 0.5, dy: float = 0.0, dz: float = 0.0,
         at: float = 3.0) -> Reference:
    """Hover at ``(x, y, z)`` (m), then a step of ``(dx, dy, dz)`` (m) at time ``at`` (s); psi_d = 0."""
    at = finite("reference.at", at)
    return Reference(x=Axis(c0=finite("reference.x", x), step_time=at, step=finite("reference.dx", dx)),
                     y=Axis(c0=finite("reference.y", y), step_time=at, step=finite("reference.dy", dy)),
                     z=Axis(c0=finite("reference.z", z), step_time=at, step=finite("reference.dz", dz)), name="step")


def s_curve(amplitude: float = 0.5, period: float = 10.0, speed: float = 0.5, altitude: float = 1.0) -> Reference:
    """The paper's experiment-2 leader path: ``x_d = A sin(2 pi t/T), y_d = v t, z_d = h, psi_d = 0``."""
    w = 2 * math.pi / positive("reference.period", period)
    return Reference(x=Axis(amplitude=finite("reference.amplitude", amplitude), omega=w),
                     y=Axis(c1=finite("reference.speed", speed)), z=Axis(c0=finite("reference.altitude", altitude)),
                     name="s-curve")


def hover(x: float = 0.0, y: float = 0.0, z: float = 1.0, psi: float = 0.0) -> Reference:
    """A constant set point."""
    return Reference(x=Axis(c0=finite("reference.x", x)), y=Axis(c0=finite("reference.y", y)),
                     z=Axis(c0=finite("reference.z", z)), psi=Axis(c0=finite("reference.psi", psi)), name="hover")
