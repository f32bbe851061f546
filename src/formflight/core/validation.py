"""Small validators shared by the configuration dataclasses."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .errors import ConfigError


def finite(field: str, value: float) -> float:
    """Return ``value`` as float, or raise if it is not a finite number (a string or a bool is not one)."""
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise ConfigError(field, value, "a finite real number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, value, "a finite real number") from None
    if not math.isfinite(v):
        raise ConfigError(field, value, "a finite real number")
    return v


def positive(field: str, value: float) -> float:
    """Return ``value`` as float, or raise unless it is finite and > 0."""
    v = finite(field, value)
    if v <= 0.0:
        raise ConfigError(field, value, "a finite number > 0")
    return v


def nonnegative(field: str, value: float) -> float:
    """Return ``value`` as float, or raise unless it is finite and >= 0."""
    v = finite(field, value)
    if v < 0.0:
        raise ConfigError(field, value, "a finite number >= 0")
    return v


def vector(field: str, value: float | Sequence[float], n: int, *, kind: str = "positive") -> tuple[float, ...]:
    """Broadcast a scalar or check a length-``n`` sequence, each element validated.

    ``kind`` is ``"positive"``, ``"nonnegative"`` or ``"finite"``.
    """
    check = {"positive": positive, "nonnegative": nonnegative, "finite": finite}[kind]
    if np.ndim(value) == 0:
        return tuple(check(field, value) for _ in range(n))
    seq = list(np.asarray(value, dtype=object).ravel())
    if len(seq) != n:
        raise ConfigError(field, value, f"a number or a list of {n} numbers")
    return tuple(check(f"{field}[{i}]", v) for i, v in enumerate(seq))


def whole_periods(field: str, value: float, period: float) -> int:
    """``value`` (s) as a whole number of ``period``s; a ConfigError naming ``field`` otherwise (to 1e-6 of
    a period: a delay of 0.02 s at 2 ms is 10 periods, whatever the round-off of 0.02 / 0.002)."""
    n = value / period
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise ConfigError(field, value, f"a whole number of control periods of {period:g} s")
    return int(round(n))


def odd_int(field: str, value: object) -> int:
    """Return ``value`` as int, or raise unless it is a positive odd integer."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) <= 0 or int(value) % 2 == 0:
        raise ConfigError(field, value, "a positive odd integer")
    return int(value)


def vector3(field: str, value: Sequence[float], allowed: str = "three numbers") -> tuple[float, float, float]:
    """Three finite numbers (no scalar broadcast, unlike :func:`vector`); ``allowed`` is the error's text."""
    if isinstance(value, (str, bytes)) or np.ndim(value) != 1 or len(value) != 3:
        raise ConfigError(field, value, allowed)
    return tuple(finite(f"{field}[{i}]", x) for i, x in enumerate(value))  # type: ignore[return-value]

