"""Formations of many vehicles: their shapes and who follows whom.

A shape places ``n`` vehicles (the formation's leader first, at the origin) on the leader's body
axes: x forward, y to the left, z up (the axes of the relative position (7)). A topology then gives
every other vehicle a leader among them, and its desired relative position (7) to it, so that each
follower runs the formation law (54)-(55) against its own leader, as the paper's followers do:

- ``"star"``: every follower follows the formation's leader;
- ``"chain"``: each vehicle follows the one before it, in the shape's order (nearest the leader first);
- ``"tree"``: each vehicle follows the nearest of the vehicles before it in that order (a spanning tree
  that grows outward from the leader: the arms of a wedge become chains, a grid a tree of neighbours).

With every relative heading zero, the followers' body axes are the leader's, and follower i of leader
j has ``lam = (o_j - o_i)_xy`` (the leader-minus-follower offset of (7)) and an altitude offset
``dz = o_i,z`` above the formation root's reference (:class:`formflight.control.formation.FollowerSpec`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import ConfigError, closest
from ..core.validation import positive

#: The shapes :func:`shape_offsets` places.
SHAPES = ("line", "column", "wedge", "diamond", "ring", "grid", "offsets")
#: The topologies :func:`leader_graph` builds.
TOPOLOGIES = ("tree", "chain", "star")


def _check_count(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError("formation.count", n, "a whole number of vehicles, at least 1 (the leader)")
    return int(n)


def _nearest_first(points: np.ndarray, n: int) -> np.ndarray:
    """The ``n`` points nearest the origin, the origin first; ties by angle from straight behind, then
    left before right (a deterministic, symmetric order)."""
    d = np.round(np.hypot(points[:, 0], points[:, 1]), 9)
    ang = np.round(np.abs(np.arctan2(points[:, 1], -points[:, 0])), 9)
    side = np.where(points[:, 1] > 0, 0, 1)
    order = np.lexsort((side, ang, d))
    return points[order[:n]]


def shape_offsets(shape: str, n: int, spacing: float = 1.0, *, layers: int = 1, layer_spacing: float | None = None,
                  offsets=None, field: str = "formation") -> np.ndarray:
    """Positions of ``n`` vehicles in a shape, on the leader's body axes (x forward, y left, z up).

    Parameters
    ----------
    shape : str
        ``"line"`` (abreast: left, right, left, ... of the leader), ``"column"`` (astern),
        ``"wedge"`` (a V opening backward at 45 degrees either side, the leader at its point),
        ``"diamond"`` (the square lattice turned 45 degrees, behind and beside the leader: nested
        diamonds), ``"ring"`` (the others on a circle around the leader, the first straight behind
        it: radius ``spacing`` up to seven vehicles, above that neighbours ``spacing`` apart),
        ``"grid"`` (the square lattice behind and beside the leader, nearest first) or ``"offsets"``
        (``offsets`` as given, the leader's first).
    n : int
        Vehicles, the leader included. With ``layers`` > 1, per layer.
    spacing : float
        Distance between neighbours, m.
    layers : int
        Copies of the shape stacked upward (a 3-D formation), ``layer_spacing`` apart (default
        ``spacing``); the leader is vehicle 0 of the lowest layer.
    offsets : array (n, 2) or (n, 3)
        The ``"offsets"`` shape's positions (z 0 where not given); the first must be the origin.
    field : str
        The table the errors name (``formation``, or ``formation.change`` for a shape change's).

    Returns
    -------
    ndarray (n * layers, 3)
        The leader first, at the origin.
    """
    if shape not in SHAPES:
        raise ConfigError(f"{field}.shape", shape, f"one of {list(SHAPES)}", closest(str(shape), SHAPES))
    n = _check_count(n)
    d = positive(f"{field}.spacing", spacing)
    if isinstance(layers, bool) or not isinstance(layers, (int, np.integer)) or layers < 1:
        raise ConfigError(f"{field}.layers", layers, "a whole number of layers, at least 1")
    dz = d if layer_spacing is None else positive(f"{field}.layer_spacing", layer_spacing)
    k = np.arange(1, n)
    if shape == "offsets":
        if offsets is None:
            raise ConfigError(f"{field}.offsets", None, "a list of [x, y] or [x, y, z] offsets, the leader's [0, 0] first")
        try:
            pts = np.asarray(offsets, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{field}.offsets", offsets, f"{n} offsets [x, y] or [x, y, z] of numbers") from None
        if pts.ndim != 2 or pts.shape[1] not in (2, 3) or pts.shape[0] != n or not np.isfinite(pts).all():
            raise ConfigError(f"{field}.offsets", offsets, f"{n} finite offsets [x, y] or [x, y, z], one a vehicle")
        if pts.shape[1] == 2:
            pts = np.column_stack([pts, np.zeros(n)])
        if np.any(pts[0] != 0.0):
            raise ConfigError(f"{field}.offsets", offsets, "the leader's offset, the first, at [0, 0, 0]")
        base = pts
    else:
        if offsets is not None:
            raise ConfigError(f"{field}.offsets", offsets, "only with shape = 'offsets'")
        if shape == "line":
            planar = np.column_stack([np.zeros(n - 1), np.where(k % 2 == 1, 1.0, -1.0) * ((k + 1) // 2) * d])
        elif shape == "column":
            planar = np.column_stack([-k * d, np.zeros(n - 1)])
        elif shape == "wedge":
            arm = (k + 1) // 2
            c = d / math.sqrt(2.0)
            planar = np.column_stack([-arm * c, np.where(k % 2 == 1, 1.0, -1.0) * arm * c])
        elif shape == "ring":
            if n == 1:
                planar = np.zeros((0, 2))
            else:
                r = d if n <= 7 else d / (2.0 * math.sin(math.pi / (n - 1)))  # neighbours d apart, r >= d
                a = 2.0 * math.pi * (k - 1) / (n - 1)
                planar = np.column_stack([-r * np.cos(a), r * np.sin(a)])
        else:  # grid, diamond: lattices behind and beside the leader, nearest first
            m = int(math.ceil(math.sqrt(n))) + 2
            i, j = np.meshgrid(np.arange(-2 * m, 1), np.arange(-2 * m, 2 * m + 1), indexing="ij")
            if shape == "grid":
                lattice = np.column_stack([i.ravel() * d, j.ravel() * d])
            else:
                keep = (i + j) % 2 == 0  # the lattice turned 45 degrees: neighbours d apart on the diagonals
                c = d / math.sqrt(2.0)
                lattice = np.column_stack([i[keep] * c, j[keep] * c])
            planar = _nearest_first(lattice, n)[1:]
        base = np.vstack([np.zeros((1, 3)), np.column_stack([planar, np.zeros(n - 1)])])
    return np.vstack([base + np.array([0.0, 0.0, layer * dz]) for layer in range(layers)])


@dataclass(frozen=True)
class Place:
    """One follower's place: the index of the vehicle it follows and its desired relative position."""

    follower: int
    leader: int
    lam_x: float
    lam_y: float
    dz: float


def leader_graph(offsets, topology: str = "tree") -> list[Place]:
    """Who follows whom in a formation of ``offsets`` (:func:`shape_offsets`, the leader first).

    Returns
    -------
    list of Place
        One per vehicle but the first, in order; each leader comes before its followers.
    """
    if topology not in TOPOLOGIES:
        raise ConfigError("formation.topology", topology, f"one of {list(TOPOLOGIES)}", closest(str(topology), TOPOLOGIES))
    o = np.asarray(offsets, dtype=float)
    links = []
    for i in range(1, len(o)):
        if topology == "star":
            j = 0
        elif topology == "chain":
            j = i - 1
        else:
            dist = np.linalg.norm(o[:i] - o[i], axis=1)
            j = int(np.argmin(np.round(dist, 9)))  # ties: the one nearest the leader in the order
        links.append(Place(i, j, float(o[j, 0] - o[i, 0]), float(o[j, 1] - o[i, 1]), float(o[i, 2] - o[j, 2])))
    return links


def formation_tables(leader: dict, formation: dict) -> list[dict]:
    """The ``[[vehicle]]`` tables of a scenario file's ``[formation]``: the leader's table as given, then
    one table a follower, copied from ``formation.follower`` (any vehicle keys but ``name``,
    ``position`` and ``follower``), named ``f1``, ``f2``, ... and started in its place: the leader's
    initial position plus its offset turned by the leader's initial heading. ``formation.gains``, where
    given, are every follower's formation-law gains (``follower.gains``), ``formation.link`` its link
    (``follower.link``); each follower starts with the leader's initial heading unless its table says.
    ``formation`` is checked by the scenario files' ``FORMATION`` schema first (its keys and their types);
    the shape's own values are checked here, as :func:`shape_offsets` checks them."""
    offs = shape_offsets(formation["shape"], formation["count"], formation.get("spacing", 1.0),
                         layers=formation.get("layers", 1), layer_spacing=formation.get("layer_spacing"),
                         offsets=formation.get("offsets"))
    links = leader_graph(offs, formation.get("topology", "tree"))
    change = formation.get("change")
    if change is not None:  # the same vehicles, each to its slot of the new shape: who follows whom stays
        new = shape_offsets(change.get("shape", formation["shape"]), formation["count"],
                            change.get("spacing", formation.get("spacing", 1.0)),
                            layers=formation.get("layers", 1),
                            layer_spacing=change.get("layer_spacing", formation.get("layer_spacing")),
                            offsets=change.get("offsets"), field="formation.change")
        if len(new) != len(offs):
            raise ConfigError("formation.change.offsets", f"{len(new)} vehicles", f"{len(offs)}: as many as the "
                              "formation has")
    if not isinstance(formation.get("follower", {}), dict):
        raise ConfigError("formation.follower", formation["follower"], "a table of vehicle keys")
    template = dict(formation.get("follower", {}))
    for key in ("name", "position", "follower"):
        if key in template:
            raise ConfigError(f"formation.follower.{key}", template[key], "no such key: each follower's name, "
                              "position and place come from the shape")
    lead_name = leader.get("name", "leader")
    names = [lead_name] + [f"f{i}" if f"f{i}" != lead_name else f"f{i}_" for i in range(1, len(offs))]
    p0 = np.asarray(leader.get("position", [0.0, 0.0, 0.0]), dtype=float)
    psi0 = float(leader.get("attitude", [0.0, 0.0, 0.0])[2])
    c, s = math.cos(psi0), math.sin(psi0)
    tables = [leader]
    for link in links:
        o = offs[link.follower]
        t = {"attitude": [0.0, 0.0, psi0], **template, "name": names[link.follower],  # the leader's heading
             "position": [float(p0[0] + c * o[0] - s * o[1]), float(p0[1] + s * o[0] + c * o[1]), float(p0[2] + o[2])],
             "follower": {"leader": names[link.leader], "lam_x": link.lam_x, "lam_y": link.lam_y, "dz": link.dz}}
        if change is not None:
            a, b = new[link.leader], new[link.follower]
            t["follower"]["change"] = {"at": change["at"], "duration": change["duration"],
                                       "lam_x": float(a[0] - b[0]), "lam_y": float(a[1] - b[1]),
                                       "dz": float(b[2] - a[2])}
        for key in ("gains", "link", "law", "altitude"):
            if key in formation:
                t["follower"][key] = formation[key]
        tables.append(t)
    return tables
