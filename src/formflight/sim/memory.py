"""How much memory a run's recordings may take, and the refusal of one that would not fit."""

from __future__ import annotations

import os

from ..core.errors import ConfigError
from . import layout as L

#: The environment variable that sets the largest recording a batch may allocate (bytes, or with a
#: suffix K, M, G, T: ``8G``); by default :data:`MEMORY_FRACTION` of the machine's memory.
MAX_MEMORY_ENV = "FORMFLIGHT_MAX_MEMORY"
MEMORY_FRACTION = 0.5


def parse_size(text: str, field: str = MAX_MEMORY_ENV) -> int:
    """A size in bytes from ``"123"``, ``"1.5G"``, ``"800M"`` (K, M, G, T: powers of 1024)."""
    t = str(text).strip().upper().removesuffix("B")
    scale = 1
    if t and t[-1] in "KMGT":
        scale = 1024 ** ("KMGT".index(t[-1]) + 1)
        t = t[:-1]
    try:
        value = float(t) * scale
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise ConfigError(field, text, "a size in bytes, or with K, M, G or T (e.g. 8G)")
    return int(value)


def memory_limit() -> tuple[int, str]:
    """The largest recording a batch may allocate, in bytes, and where that limit comes from."""
    if os.environ.get(MAX_MEMORY_ENV, "").strip():
        return parse_size(os.environ[MAX_MEMORY_ENV]), MAX_MEMORY_ENV
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 62, "no limit known"
    return int(MEMORY_FRACTION * total), f"{MEMORY_FRACTION:.0%} of this machine's {total / 2**30:.1f} GiB"


def recording_bytes(n_runs: int, n_vehicles: int, sim) -> int:
    """Bytes of the recordings of ``n_runs`` runs of ``n_vehicles`` vehicles with engine settings ``sim``."""
    return n_runs * n_vehicles * (L.NS + L.NA) * (sim.n_steps // sim.record_every + 1) * 8


def check_size(n_runs: int, n_vehicles: int, sim) -> None:
    """Refuse, before anything is allocated, a batch whose recordings exceed :func:`memory_limit`."""
    need = recording_bytes(n_runs, n_vehicles, sim)
    limit, source = memory_limit()
    if need > limit:
        raise ConfigError("sim.record_every", sim.record_every,
                          f"a recording that fits the limit of {limit / 2**30:.2f} GiB ({source}): this run needs "
                          f"{need / 2**30:.2f} GiB for {n_runs} run(s) of {sim.n_steps} steps; record every N-th "
                          "step (sim.record_every), shorten t_final, record the end points only (sim.record_every "
                          f"= n_steps), or raise the limit ({MAX_MEMORY_ENV}, formflight run --max-memory)")
