"""From results to figures of merit: the content of ``metrics.json`` (schema in ``schemas/metrics.schema.json``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..sim.result import SimResult
from . import metrics as M
from .formations import formation_metrics, measured_formation_error

AXES = ("x", "y", "z")
ANGLES = ("phi", "theta", "psi")
CHANNELS = AXES + ANGLES
SCHEMA_ID = "formflight.metrics/1"
OBSERVER_SETTLE = 1.0  # s after an event from which the observer error counts as steady


def _num(x: float) -> float | None:
    """JSON-ready float: None for nan/inf (never converged, no data)."""
    return None if x is None or not math.isfinite(x) else float(x)


def events(res: SimResult, vehicle: str) -> list[float]:
    """Disturbance event times of a vehicle (segment starts after t = 0), sorted."""
    cfg = next(v for v in res.config["vehicles"] if v["name"] == vehicle)
    times = set()
    for d in cfg["disturbance"]:
        for s in d["segments"]:
            t0 = float(s["t_start"])
            if 0 < t0 < res.time[-1]:
                times.add(t0)
    return sorted(times)


def late_window(window: tuple[float, float]) -> tuple[float, float]:
    """The later half of a steady window: the steady state after the transient's tail.

    An error that decays exponentially is largest at the start of any window; over the paper's
    5-50 s the formation error's maximum is its value at 5 s. Half the window later the decay is
    over by many time constants (the formation law's are below a second).
    """
    t0, t1 = window
    return ((t0 + t1) / 2, t1)


def _slot_tracking(res: SimResult, vehicle: str, fe: np.ndarray, ok, t: np.ndarray, band: float, rel: float,
                   window: tuple[float, float]) -> dict[str, Any]:
    """A follower's position against its slot: ``p_L - R(psi_L) lam_d`` in x-y (on its leader's axes)
    and its formation root's altitude plus ``dz`` (the offset is the root's, as the follower's altitude
    reference is: :class:`formflight.control.formation.FollowerSpec`): ``-(lam - lam_d)`` and
    ``z_F - z_root - dz``."""
    lead = {v["name"]: (v.get("follower") or {}).get("leader") for v in res.config["vehicles"]}
    cfg = next(v for v in res.config["vehicles"] if v["name"] == vehicle)
    f = cfg["follower"]
    root = f["leader"]
    while lead[root] is not None:
        root = lead[root]
    dz = res.signal("position", vehicle)[ok, 2] - res.signal("position", root)[ok, 2] - f.get("dz", 0.0)
    e = np.column_stack([-fe, dz])
    out = _tracking(t, e, AXES, band, rel, window)
    out["convergence_time_all_axes"] = _num(M.convergence_time(t, np.linalg.norm(e, axis=1), band))
    return out


def _tracking(t: np.ndarray, e: np.ndarray, names: tuple[str, ...], band: float, rel: float,
              window: tuple[float, float]) -> dict[str, Any]:
    out: dict[str, Any] = {"convergence_time": {}, "convergence_time_relative": {}, "relative_band": {},
                           "steady_state": {"window": list(window), "max": {}, "rms": {}}, "overshoot_percent": {}}
    for j, n in enumerate(names):
        ej = e[:, j]
        rb = M.relative_band(ej, rel)
        out["convergence_time"][n] = _num(M.convergence_time(t, ej, band))
        out["convergence_time_relative"][n] = _num(M.convergence_time(t, ej, rb))
        out["relative_band"][n] = rb
        mx, rms = M.steady_state_error(t, ej, *window)
        out["steady_state"]["max"][n] = _num(mx)
        out["steady_state"]["rms"][n] = _num(rms)
        out["overshoot_percent"][n] = _num(M.overshoot(ej))
    return out


def vehicle_metrics(res: SimResult, vehicle: str, analysis: dict[str, Any]) -> dict[str, Any]:
    """Every figure of merit of one vehicle (the fields are described in docs/outputs.md)."""
    t = res.time
    ok = np.isfinite(res.state[:, res.vehicles.index(vehicle), 0])
    if ok.all():
        ok = slice(None)  # a view: no copy of every signal when nothing diverged
    t = t[ok]
    sig = lambda name: res.signal(name, vehicle)[ok]  # noqa: E731
    band, rel = analysis["band"], analysis["relative_band"]
    win = tuple(analysis["steady_window"])
    cwin = tuple(analysis["chatter_window"])
    e_pos, e_att = sig("position_error"), sig("attitude_error")  # each derived once
    # roll and pitch against the raw command of (4) too (the paper's phi_d, theta_d; the law tracks
    # their filtered copy, the "attitude" block)
    e_cmd = sig("attitude")[:, :2] - sig("attitude_command")
    out: dict[str, Any] = {
        "band": band,
        "position": _tracking(t, e_pos, AXES, band, rel, win),
        "attitude": _tracking(t, e_att, ANGLES, band, rel, win),
        "attitude_command": _tracking(t, e_cmd, ANGLES[:2], band, rel, win),
    }
    ep = np.linalg.norm(e_pos, axis=1)
    mx, rms = M.steady_state_error(t, ep, *win)
    out["position"]["steady_state"]["norm_max"] = _num(mx)
    out["position"]["steady_state"]["norm_rms"] = _num(rms)
    out["position"]["convergence_time_all_axes"] = _num(M.convergence_time(t, ep, band))
    # observer, per disturbance event and channel
    d_hat, d_true = sig("disturbance_estimate"), sig("disturbance")
    evs = events(res, vehicle)
    obs = []
    for k, te in enumerate(evs):
        tn = evs[k + 1] if k + 1 < len(evs) else float(t[-1])
        for j, c in enumerate(CHANNELS):
            tc, _ = M.observer_convergence(t, d_hat[:, j], d_true[:, j], te, tn, analysis["observer_band"])
            late = (t >= min(te + OBSERVER_SETTLE, tn)) & (t <= tn)
            err = float(np.max(np.abs(d_hat[late, j] - d_true[late, j]))) if late.any() else math.nan
            obs.append({"event_time": te, "channel": c, "convergence_time": _num(tc), "steady_error": _num(err),
                        "steady_window": [min(te + OBSERVER_SETTLE, tn), tn]})
    e_obs = d_hat - d_true
    m_obs = t >= (evs[0] + 1.0 if evs else win[0])
    out["observer"] = {
        "band": analysis["observer_band"], "events": obs,
        "steady_error_max": {c: _num(float(np.max(np.abs(e_obs[m_obs, j])))) if m_obs.any() else None
                             for j, c in enumerate(CHANNELS)},
    }
    # attitude recovery after each event
    ea = np.linalg.norm(e_att[:, :2], axis=1)
    ec = np.linalg.norm(e_cmd, axis=1)
    rec = []
    for k, te in enumerate(evs):
        tn = evs[k + 1] if k + 1 < len(evs) else float(t[-1])
        tc = M.convergence_time(t, ea, band, te, tn)
        tcc = M.convergence_time(t, ec, band, te, tn)
        pos = np.abs(e_pos[(t >= te) & (t <= tn)])
        rec.append({"event_time": te, "attitude_recovery_time": _num(tc - te),
                    "attitude_recovery_time_command": _num(tcc - te),
                    "position_error_max_after": {a: _num(float(np.max(pos[:, j]))) if pos.size else None
                                                 for j, a in enumerate(AXES)}})
    out["disturbance_response"] = rec
    # formation
    fe = measured_formation_error(res, vehicle)
    if fe is not None:
        em = sig("formation_error")
        fe = fe[ok]
        out["formation"] = {
            "reference": _tracking(t, em, ("lam_x", "lam_y", "psi"), band, rel, win),
            "measured": _tracking(t, fe, ("lam_x", "lam_y"), band, rel, win),
        }
        dist = np.linalg.norm(fe, axis=1)
        out["formation"]["measured"]["convergence_time_norm"] = _num(M.convergence_time(t, dist, band))
        out["formation"]["measured"]["steady_state"]["norm_max"] = _num(M.steady_state_error(t, dist, *win)[0])
        late = late_window(win)
        out["formation"]["measured"]["steady_state_late"] = {
            "window": list(late), "norm_max": _num(M.steady_state_error(t, dist, *late)[0])}
        out["formation"]["slot"] = _slot_tracking(res, vehicle, fe, ok, t, band, rel, win)
    # inputs: chattering and peaks
    tq = sig("torques")
    u1 = sig("thrust")[:, 0]
    out["chattering"] = {"window": list(cwin)}
    for j, n in enumerate(("roll_torque", "pitch_torque", "yaw_torque")):
        sc, p2p = M.chattering(t, tq[:, j], *cwin)
        out["chattering"][n] = {"sign_changes_per_s": _num(sc), "peak_to_peak": _num(p2p), "unit": "N m"}
    sc, p2p = M.chattering(t, u1 - np.mean(u1), *cwin)
    out["chattering"]["thrust"] = {"peak_to_peak": _num(p2p), "unit": "N"}
    out["peak"] = {"thrust": _num(M.peak(u1)), "roll_torque": _num(M.peak(tq[:, 0])),
                   "pitch_torque": _num(M.peak(tq[:, 1])), "yaw_torque": _num(M.peak(tq[:, 2])),
                   "virtual_control": _num(M.peak(np.linalg.norm(sig("virtual_control"), axis=1)))}
    out["effort"] = {"thrust_integral_sq": _num(M.control_effort(t, u1)[0]),
                     "torque_rms": {n: _num(M.control_effort(t, tq[:, j])[1])
                                    for j, n in enumerate(("roll", "pitch", "yaw"))}}
    return out


def run_metrics(label: str, res: SimResult, analysis: dict[str, Any], extra: dict[str, Any] | None = None
                ) -> dict[str, Any]:
    """Metrics of every vehicle of one run."""
    kinds = res.config["controller_kinds"]
    vehicles = {v: vehicle_metrics(res, v, analysis) for v in res.vehicles}
    for v in res.vehicles:  # a flight on the rigid body: the updates whose wrench the rotors could not give
        s = res.summary.get(v, {})
        if "saturated_updates" in s:
            vehicles[v]["rotor_saturation"] = {"saturated_updates": s["saturated_updates"],
                                               "control_updates": s["control_updates"]}
    out = {"label": label, "controller": kinds, "status": res.status, "message": res.message,
           "diverged_at": res.diverged_at, **(extra or {}), "vehicles": vehicles}
    form = formation_metrics(res, analysis)
    if form is not None:
        out["formation"] = form
    return out


def settings_of(res: SimResult) -> dict[str, Any]:
    """The step, integrator, command filter and limits of a run (stated with every figure)."""
    sim = res.config["sim"]
    return {"dt": sim["dt"], "integrator": sim["integrator"], "control_period": sim["control_period"],
            "t_final": sim["t_final"], "command_filter": sim["command_filter"],
            "limits": {v["name"]: v["limits"] for v in res.config["vehicles"]},
            "bands": {v["name"]: v["controller"]["bands"] for v in res.config["vehicles"]}}


def document(scenario: str, runs: list[dict[str, Any]], settings: dict[str, Any], rule: str | None,
             analysis: dict[str, Any]) -> dict[str, Any]:
    """The whole ``metrics.json``."""
    return {"schema": SCHEMA_ID, "scenario": scenario, "baseline_rule": rule, "settings": settings,
            "analysis": analysis, "runs": runs}
