"""What a formation of many vehicles needs measured: string stability along its chains and the
separation between its vehicles.

**String stability.** A follower's spacing error is its measured relative position (7) minus the
desired one, against its own leader (:func:`formflight.analysis.evaluation.measured_formation_error`).
Along a chain root -> v1 -> v2 -> ..., the error of each vehicle is the input of the next: the chain
is string stable (in the L2 sense) when no link amplifies it, ``||e_{k+1}||_2 <= ||e_k||_2`` over the
window, and the ratio of those norms is each link's amplification (the peak ratio, the L-infinity
one, beside it).

**Separation.** The smallest distance between any two vehicles at each recorded instant, and the
first instant and pair that come closer than a safety distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import ConfigError
from ..core.validation import positive
from ..model.formation import blended_offsets, to_body_frame
from ..sim import layout as L
from ..sim.result import SimResult


def measured_formation_error(res: SimResult, vehicle: str) -> np.ndarray | None:
    """(lam_x, lam_y) of (7) from the *measured* positions minus the desired values, or None for a leader."""
    cfg = next(v for v in res.config["vehicles"] if v["name"] == vehicle)
    f = cfg.get("follower")
    if f is None:
        return None
    pl = res.signal("position", f["leader"])
    psi = res.signal("attitude", f["leader"])[:, 2]
    pf = res.signal("position", vehicle)
    # (7), evaluated by numpy: calling the compiled function would set numba up in a run that needs none
    lam = np.column_stack(to_body_frame.__wrapped__(pl[:, 0] - pf[:, 0], pl[:, 1] - pf[:, 1], np.cos(psi), np.sin(psi)))
    return lam - desired_offsets(f, res.time)[:, :2]


def desired_offsets(follower: dict, t) -> np.ndarray:
    """A follower's desired (lam_x, lam_y, dz) at times ``t`` from its recorded configuration (its
    ``change`` included), shape ``(len(t), 3)``."""
    a = (follower["lam_x"], follower["lam_y"], follower.get("dz", 0.0))
    c = follower.get("change")
    if not c:
        return blended_offsets(a, a, math.inf, 1.0, t)
    return blended_offsets(a, (c["lam_x"], c["lam_y"], c.get("dz", 0.0)), c["at"], c["duration"], t)


def amplification(parent: np.ndarray, child: np.ndarray) -> tuple[float, float]:
    """``(||child||_2 / ||parent||_2, max|child| / max|parent|)`` of two error series (rows: samples; the
    norm of a row first where they have columns), on a uniform grid: inf where only the parent's is 0, nan
    where both are."""
    p = np.linalg.norm(parent, axis=1) if parent.ndim == 2 else np.abs(parent)
    c = np.linalg.norm(child, axis=1) if child.ndim == 2 else np.abs(child)
    l2p, l2c = float(np.sqrt(np.sum(p * p))), float(np.sqrt(np.sum(c * c)))
    pkp, pkc = float(p.max()), float(c.max())
    def ratio(c, p):
        return c / p if p > 0 else (np.inf if c > 0 else np.nan)  # nan: no error on either side

    return ratio(l2c, l2p), ratio(pkc, pkp)


def leaders_of(res: SimResult) -> dict[str, str | None]:
    """Each vehicle's direct leader (None for a formation's root)."""
    return {v["name"]: (v.get("follower") or {}).get("leader") for v in res.config["vehicles"]}


def chains(res: SimResult) -> list[list[str]]:
    """Every path from a root to a vehicle that no one follows (a leaf), root first: the chains along
    which a disturbance can travel."""
    lead = leaders_of(res)
    followed = {v for v in lead.values() if v is not None}
    out = []
    for leaf in (v for v in lead if v not in followed and lead[v] is not None):
        path = [leaf]
        while lead[path[-1]] is not None:
            path.append(lead[path[-1]])
        out.append(path[::-1])
    return out


@dataclass(frozen=True)
class LinkGain:
    """The amplification of one link of a chain, from ``parent``'s spacing error to ``child``'s."""

    parent: str
    child: str
    depth: int  # the child's links from the root
    l2: float
    peak: float


def string_stability(res: SimResult, window: tuple[float, float] | None = None) -> dict:
    """Each link's amplification over ``window`` (default: the whole run), the largest, and per chain the
    spacing error's L2 norm (root-mean-square over the window) at each depth.

    Returns
    -------
    dict
        ``links`` (list of :class:`LinkGain`, every link whose parent is itself a follower),
        ``largest_l2``, ``largest_peak``, ``string_stable`` (every link's L2 ratio at most 1), and
        ``chains``: for each chain its vehicles and their spacing errors' RMS, m.
    """
    t = res.time
    m = np.ones_like(t, bool) if window is None else (t >= window[0]) & (t <= window[1])
    if not m.any():
        raise ConfigError("window", window, f"a window inside the run's [0, {t[-1]:g}] s")
    errors = {}
    for v in res.vehicles:
        fe = measured_formation_error(res, v)
        if fe is not None:
            errors[v] = fe[m]
    lead = leaders_of(res)
    links = []
    for child, parent in lead.items():
        if parent is None or lead[parent] is None:
            continue
        depth, up = 1, child
        while lead[up] is not None:
            depth, up = depth + 1, lead[up]
        l2, pk = amplification(errors[parent], errors[child])
        links.append(LinkGain(parent, child, depth - 1, l2, pk))
    links.sort(key=lambda g: (g.depth, g.child))
    rms = {v: float(np.sqrt(np.mean(np.sum(e * e, axis=1)))) for v, e in errors.items()}
    return {"links": links, "largest_l2": max((g.l2 for g in links), default=None),
            "largest_peak": max((g.peak for g in links), default=None),
            "string_stable": all(not g.l2 > 1.0 for g in links),  # (nan: no error to amplify)
            "chains": [{"vehicles": c, "rms_m": [rms[v] for v in c[1:]]} for c in chains(res)]}


#: Formations up to this many vehicles have every pair's distance taken; larger ones search a k-d tree.
BRUTE_FORCE_UP_TO = 300


@dataclass(frozen=True)
class Separation:
    """The vehicles' closest approach: ``distance[k]`` the smallest distance between any two at ``time[k]``."""

    time: np.ndarray
    distance: np.ndarray
    closest: float
    closest_at: float
    closest_pair: tuple[str, str]
    breach_at: float | None  # the first instant two came closer than the safety distance (None: never)
    breach_pair: tuple[str, str] | None


def separation(res: SimResult, safety: float | None = None, stride: int = 1) -> Separation:
    """The smallest distance between any two vehicles at each record (the 3-D positions; every
    ``stride``-th record, the others NaN), the closest approach of the run, and, with a ``safety``
    distance (m), the first record and pair closer than it.

    Up to :data:`BRUTE_FORCE_UP_TO` vehicles every pair's distance is taken (numpy); above, a k-d tree
    per record (scipy's, the ``mat`` extra), so that a thousand vehicles cost about a thousand
    log-searches a record, not half a million distances.
    """
    if len(res.vehicles) < 2:
        raise ConfigError("vehicles", list(res.vehicles), "two or more vehicles for a separation")
    if safety is not None:
        positive("safety_distance", safety)
    pos = res.state[:, :, L.PX:L.PX + 3]  # (records, vehicles, 3)
    nv = pos.shape[1]
    tree = None
    if nv > BRUTE_FORCE_UP_TO:
        try:
            from scipy.spatial import cKDTree as tree
        except ImportError as err:
            raise ConfigError("vehicles", f"{nv} vehicles", f"at most {BRUTE_FORCE_UP_TO} without scipy (pip install "
                              "'formflight[mat]') for the separation check") from err
    ok = np.isfinite(pos).all(axis=(1, 2))  # a diverged run's records after its end are NaN
    dist = np.full(len(res.time), np.nan)
    pair_at = np.zeros((len(res.time), 2), dtype=np.int64)
    far = np.diag(np.full(nv, np.inf))
    for k in np.flatnonzero(ok)[::stride]:
        if tree is None:
            d2 = np.sum((pos[k, :, None, :] - pos[k, None, :, :]) ** 2, axis=2) + far
            flat = int(np.argmin(d2))
            dist[k], pair_at[k] = math.sqrt(d2.flat[flat]), divmod(flat, nv)
        else:
            d, j = tree(pos[k]).query(pos[k], k=2)
            other = np.where(j[:, 1] == np.arange(nv), j[:, 0], j[:, 1])  # coincident vehicles: not itself
            i = int(np.argmin(d[:, 1]))
            dist[k], pair_at[k] = d[i, 1], (i, other[i])
    k = int(np.nanargmin(dist))
    names = res.vehicles
    pair = tuple(sorted((names[pair_at[k, 0]], names[pair_at[k, 1]])))
    breach_at, breach_pair = None, None
    if safety is not None:
        below = np.flatnonzero(dist < safety)  # NaN (not searched) compares False
        if below.size:
            b = int(below[0])
            breach_at = float(res.time[b])
            breach_pair = tuple(sorted((names[pair_at[b, 0]], names[pair_at[b, 1]])))
    return Separation(res.time, dist, float(dist[k]), float(res.time[k]), pair, breach_at, breach_pair)


#: At most this many records are searched for the closest approach (evenly strided): a formation's
#: vehicles move far less than their spacing between the instants searched.
SEPARATION_SAMPLES = 4000


def formation_metrics(res: SimResult, analysis: dict) -> dict | None:
    """The formation-level block of ``metrics.json`` for a run of two or more vehicles: the closest
    approach (and, with ``analysis["safety_distance"]``, the first breach) and, where some follower follows
    a follower, each link's amplification over the steady window. None for one vehicle."""
    if len(res.vehicles) < 2:
        return None
    if not np.isfinite(res.state[:, :, L.PX:L.PX + 3]).all(axis=(1, 2)).any():
        return {"separation": None}
    stride = max(1, -(-len(res.time) // SEPARATION_SAMPLES))
    safety = analysis.get("safety_distance")
    sep = separation(res, safety, stride)
    out = {"separation": {"closest_m": sep.closest, "closest_at_s": sep.closest_at, "closest_pair": list(sep.closest_pair),
                          "safety_distance_m": safety, "breach_at_s": sep.breach_at,
                          "breach_pair": list(sep.breach_pair) if sep.breach_pair else None,
                          "records_searched_every": stride}}
    lead = leaders_of(res)
    if any(p is not None and lead[p] is not None for p in lead.values()):
        ok = np.isfinite(res.state[:, :, L.PX]).all(axis=1)
        if ok.all():
            w = tuple(analysis["steady_window"])
            s = string_stability(res, w)
            out["string_stability"] = {"window_s": list(w), "string_stable": s["string_stable"],
                                       "largest_l2": s["largest_l2"], "largest_peak": s["largest_peak"],
                                       "links": [{"parent": g.parent, "child": g.child, "depth": g.depth,
                                                  "l2": g.l2, "peak": g.peak} for g in s["links"]]}
    return out


def stop_at_breach(res: SimResult, safety: float) -> SimResult:
    """The run cut at the first record at which two vehicles come closer than ``safety`` (m): its records
    after it NaN (as after a divergence), its status ``"separation breached"`` and its message saying
    when and which pair. A run that keeps its distances, or that diverged (its divergence is what it
    reports), is returned as it is. (The kernel's online summary, ``res.summary``, still covers the whole
    flight.)"""
    import dataclasses

    sep = separation(res, safety)
    if sep.breach_at is None or not res.ok:
        return res
    k = int(np.searchsorted(res.time, sep.breach_at))
    state, aux = res.state.copy(), res.aux.copy()
    state[k + 1:] = np.nan
    aux[k + 1:] = np.nan
    rotors = None
    if res.rotor_speeds is not None:
        rotors = res.rotor_speeds.copy()
        rotors[k + 1:] = np.nan
    a, b = sep.breach_pair
    message = (f"separation breached at t = {sep.breach_at:.6g} s: vehicles {a!r} and {b!r} within "
               f"{sep.distance[k]:.3g} m of each other (safety distance {safety:g} m); the run is stopped there")
    return dataclasses.replace(res, state=state, aux=aux, rotor_speeds=rotors, status="separation breached",
                               message=message, diverged_at=sep.breach_at)
