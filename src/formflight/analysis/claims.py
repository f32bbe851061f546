"""The paper's quantitative claims, each checked against measured figures.

Every claim gets ``id, claim, measured, threshold, verdict, why`` (``holds``,
``partly``, ``fails`` or ``untestable``). Comparative claims of experiment 1 are
evaluated under each baseline-gain rule (``by_rule`` keeps the detail). Under a rule
where the baseline does not fly (its run diverged, or its position never stays inside
the band) the comparison is *untestable*: a claim never holds because a baseline
failed. Over the rules, the verdict is ``holds`` when the claim holds under every
rule, ``partly`` when under some, ``fails`` when it was testable and held under none,
``untestable`` when no rule could test it.

Where a figure can be read two ways, ``readings`` keeps both, the paper's likely
reading first, and the verdict is that first reading's: attitude against the raw
command of (4) (the paper's phi_d, theta_d) and against its filtered copy the law
tracks; followers against their internal reference (what Fig. 14 plots) and against
their slot in the formation; the formation's steady error over the paper's window and
over its later half, after the transient's tail.
"""

from __future__ import annotations

import math
from typing import Any

RunSet = dict[str, dict[str, Any]]  # label -> run metrics


def _runs(records: list[dict[str, Any]]) -> RunSet:
    return {r["label"]: r for r in records}


def _v(x: Any) -> float:
    return math.inf if x is None else float(x)


def t_conv(run: dict[str, Any], vehicle: str) -> float:
    """All-axes position convergence time: the latest of x, y, z (inf if one never converges)."""
    c = run["vehicles"][vehicle]["position"]["convergence_time"]
    return max(_v(c[a]) for a in ("x", "y", "z"))


def t_conv_rel(run: dict[str, Any], vehicle: str) -> float:
    c = run["vehicles"][vehicle]["position"]["convergence_time_relative"]
    return max(_v(c[a]) for a in ("x", "y", "z"))


def ss_pos(run: dict[str, Any], vehicle: str) -> float:
    """Steady-state position error: max of the error norm over the steady window."""
    return _v(run["vehicles"][vehicle]["position"]["steady_state"]["norm_max"])


ATTITUDE_READINGS = {"raw command": "attitude_command", "filtered command": "attitude"}  # the paper's first


def t_att(run: dict[str, Any], vehicle: str, block: str = "attitude") -> float:
    """Roll-pitch convergence time against the filtered command (``block="attitude"``) or the raw
    command of (4) (``"attitude_command"``)."""
    c = run["vehicles"][vehicle][block]["convergence_time"]
    return max(_v(c["phi"]), _v(c["theta"]))


def ss_att(run: dict[str, Any], vehicle: str, block: str = "attitude") -> float:
    m = run["vehicles"][vehicle][block]["steady_state"]["max"]
    return max(_v(m["phi"]), _v(m["theta"]))


def flies(run: dict[str, Any], vehicle: str) -> tuple[bool, str]:
    """Whether a run can stand in a comparison: it did not diverge and its position converged."""
    if run.get("status", "ok") != "ok":
        return False, f"{run['label']} diverged"
    if not math.isfinite(t_conv(run, vehicle)):
        return False, f"{run['label']} never stays inside the band"
    return True, ""


def combine(oks: list[bool | None]) -> str:
    """The verdict over rules from each rule's ``True`` (holds), ``False`` or ``None`` (untestable)."""
    tested = [ok for ok in oks if ok is not None]
    if not tested:
        return "untestable"
    if all(ok is True for ok in oks):
        return "holds"
    return "partly" if any(tested) else "fails"


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "never"
    return f"{x:.3g}"


def _claim(cid: str, text: str, measured: Any, threshold: str, verdict: str, why: str, **extra: Any) -> dict[str, Any]:
    return {"id": cid, "claim": text, "measured": measured, "threshold": threshold, "verdict": verdict, "why": why,
            **extra}


def _by_rule(e1: dict[str, RunSet], fn, baselines: tuple[str, ...], vehicle: str) -> tuple[dict[str, Any], str]:
    """Apply ``fn(runs) -> (value, holds)`` under each rule where every baseline flies; combine."""
    detail, oks = {}, []
    for rule, runs in e1.items():
        grounded = [why for b in baselines for ok, why in [flies(runs[b], vehicle)] if not ok]
        if grounded:
            detail[rule] = {"measured": None, "holds": None, "untestable": "; ".join(grounded)}
            oks.append(None)
            continue
        val, ok = fn(runs)
        if ok is None:  # the measure itself is undefined under this rule
            detail[rule] = {"measured": val, "holds": None,
                            "untestable": "NSTSTSM or a baseline has no value of this measure"}
            oks.append(None)
            continue
        detail[rule] = {"measured": val, "holds": bool(ok)}
        oks.append(bool(ok))
    return detail, combine(oks)


def _rules_text(detail: dict[str, Any], fmt) -> str:
    return ", ".join(f"{r} " + (f"untestable ({d['untestable']})" if d["holds"] is None else fmt(d["measured"]))
                     for r, d in detail.items())


def _reading_text(f: dict[str, Any], fmt) -> str:
    rules = f["by_rule"]
    if all(d["holds"] is None for d in rules.values()):
        return f"{f['reading']}: untestable ({next(iter(rules.values()))['untestable']})"
    return f"{f['reading']}: {f['verdict']}, main rule " + (fmt(f["measured"]) if f["measured"] else "untestable")


def evaluate(e1_by_rule: dict[str, list[dict[str, Any]]], e2: list[dict[str, Any]], main_rule: str = "equal-gains",
             e1_vehicle: str = "uav") -> list[dict[str, Any]]:
    """Every listed claim of the paper (abstract and experiments) with its verdict."""
    return evaluate_e1(e1_by_rule, main_rule, e1_vehicle) + evaluate_e2(e2)


def evaluate_e1(e1_by_rule: dict[str, list[dict[str, Any]]], main_rule: str = "equal-gains",
                e1_vehicle: str = "uav") -> list[dict[str, Any]]:
    """The claims of experiment 1 (and the abstract's about it), from its run metrics under each rule."""
    e1 = {rule: _runs(r) for rule, r in e1_by_rule.items()}
    main = e1[main_rule]
    v = e1_vehicle
    nst = main["nststsm"]
    out = []

    tc = t_conv(nst, v)
    out.append(_claim("E1-convergence-1.2s", "NSTSTSM trajectory tracking converges within 1.2 s (abstract, Exp. 1)",
                      tc, "<= 1.2 s (all axes inside 0.01 m)", "holds" if tc <= 1.2 else "fails",
                      f"latest axis enters and stays in the 0.01 m band at {_fmt(tc)} s"))

    def faster(base: str, frac: float):
        def fn(runs: RunSet):
            a, b = t_conv(runs["nststsm"], v), t_conv(runs[base], v)
            if b == 0.0:  # the baseline starts inside the band: nothing to be faster than
                return (None, None)
            gain = 1 - a / b
            return (round(gain, 4), gain >= frac)
        return fn

    for base, cid, text, frac in (
            ("stsm", "E1-faster-than-STSM-20pct", "NSTSTSM converges at least 20% faster than STSM (Exp. 1)", 0.2),
            ("fntsm", "E1-faster-than-FNTSM", "NSTSTSM converges (slightly) faster than FNTSM (Exp. 1)", 1e-9),
            ("tsm", "abstract-faster-than-TSM-20pct",
             "Convergence 20% faster than the traditional terminal sliding mode (abstract)", 0.2)):
        detail, verdict = _by_rule(e1, faster(base, frac), (base,), v)
        m = detail[main_rule]["measured"]
        out.append(_claim(cid, text, m, f"1 - T_NSTSTSM/T_{base.upper()} >= {frac:g}" if frac > 1e-6
                          else "T_NSTSTSM < T_FNTSM", verdict,
                          f"time saved vs {base.upper()}: " + _rules_text(detail, lambda x: f"{x:+.1%}"),
                          by_rule=detail))

    ss = ss_pos(nst, v)
    out.append(_claim("E1-steady-error-below-3e-4", "Steady-state position error below 0.0003 m (abstract, Exp. 1)",
                      ss, "< 3e-4 m (max error norm over the steady window)", "holds" if ss < 3e-4 else "fails",
                      f"max |e| over the steady window: {_fmt(ss)} m"))

    def smaller(base: str):
        def fn(runs: RunSet):
            a, b = ss_pos(runs["nststsm"], v), ss_pos(runs[base], v)
            if not math.isfinite(b):  # no steady error to compare with (no data in the window)
                return (None, None)
            ratio = a / b if b > 0 else math.inf
            return (round(ratio, 4), ratio <= 0.5)
        return fn

    for base, cid, text in (
            ("stsm", "E1-steady-error-50pct-below-STSM", "Steady-state error at least 50% below STSM (Exp. 1)"),
            ("fntsm", "E1-steady-error-50pct-below-FNTSM", "Steady-state error at least 50% below FNTSM (Exp. 1)"),
            ("tsm", "abstract-steady-error-50pct-below-TSM",
             "Steady-state error 50% smaller than the traditional terminal sliding mode (abstract)")):
        detail, verdict = _by_rule(e1, smaller(base), (base,), v)
        out.append(_claim(cid, text, detail[main_rule]["measured"], f"e_NSTSTSM / e_{base.upper()} <= 0.5", verdict,
                          "error ratio: " + _rules_text(detail, lambda x: f"{x:.3g}"), by_rule=detail))

    out.append(_attitude_not_faster(e1, v, main_rule))
    out.append(_attitude_smaller(e1, v, main_rule))
    out.append(_chattering(e1, v, main_rule))
    return out


def evaluate_e2(e2: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The claims of experiment 2 (and the abstract's about the formation), from its run metrics."""
    out = []
    r2 = _runs(e2)
    run = next(iter(r2.values()))
    vehicles = list(run["vehicles"])
    leader, followers = vehicles[0], vehicles[1:]
    tl = t_conv(run, leader)
    out.append(_claim("E2-leader-converges-2s", "Leader position errors converge within 2 s (Fig. 14)", tl, "<= 2 s (0.01 m)",
                      "holds" if tl <= 2 else "fails", f"leader inside 0.01 m on all axes from {_fmt(tl)} s"))
    tlr = t_conv_rel(run, leader)
    out.append(_claim("E2-leader-tracks-1s", "Leader tracks the desired trajectory within 1 s in all channels (Fig. 13)",
                      tlr, "<= 1 s (2% of the initial error)", "holds" if tlr <= 1 else "fails",
                      f"leader inside 2% of its initial error from {_fmt(tlr)} s"))
    tf = {f: t_conv(run, f) for f in followers}
    slot = {f: max(_v(x) for x in run["vehicles"][f]["formation"]["slot"]["convergence_time"].values())
            for f in followers}  # the latest axis, as t_conv for the internal reference
    readings = [{"reading": "internal reference", "measured": tf,
                 "verdict": "holds" if max(tf.values()) <= 5 else "fails"},
                {"reading": "slot in the formation", "measured": slot,
                 "verdict": "holds" if max(slot.values()) <= 5 else "fails"}]
    out.append(_claim("E2-followers-converge-5s", "Follower position errors converge within 5 s (Fig. 14)", tf,
                      "<= 5 s (0.01 m)", readings[0]["verdict"],
                      "followers inside 0.01 m of their internal reference from " + ", ".join(
                          f"{k} {_fmt(x)} s" for k, x in tf.items()) + "; of their slot (leader's pose and the "
                      "desired offsets) from " + ", ".join(f"{k} {_fmt(x)} s" for k, x in slot.items()),
                      **_readings(*readings)))
    after = {name: run["vehicles"][name]["disturbance_response"] for name in vehicles}
    with_events = [n for n in vehicles if after[n]]
    xf = {n: max(_v(r["position_error_max_after"]["x"]) for r in after[n]) for n in with_events}
    out.append(_event_claim("E2-x-fluctuation-below-0.01", "After the disturbances the x error fluctuates by less "
                            "than 0.01 m", xf, "< 0.01 m for every vehicle", lambda x: x < 0.01,
                            lambda k, x: f"{k} {x:.3g} m", "max |e_x| after each event: "))
    rec = [{"reading": reading, "measured": {n: max(_v(r[key]) for r in after[n]) for n in with_events}}
           for reading, key in (("raw command", "attitude_recovery_time_command"),
                                ("filtered command", "attitude_recovery_time"))]
    for r in rec:
        r["verdict"] = _event_verdict(r["measured"], lambda x: x <= 0.5)
    out.append(_claim("E2-attitude-recovers-0.5s", "Attitude returns to stability within 0.5 s of the 10 s step "
                      "(Figs 17-18)", rec[0]["measured"], "<= 0.5 s (roll-pitch error back inside 0.01 rad)",
                      rec[0]["verdict"], "; ".join(f"{r['reading']}: " + (", ".join(
                          f"{k} {_fmt(x)} s" for k, x in r["measured"].items()) or "no event") for r in rec),
                      **_readings(*rec)))
    att = []
    for reading, block in ATTITUDE_READINGS.items():
        ta = {name: t_att(run, name, block) for name in vehicles}
        ok_l, ok_f = ta[leader] <= 1.0, all(ta[f] <= 2.0 for f in followers)
        att.append({"reading": reading, "measured": ta,
                    "verdict": "holds" if ok_l and ok_f else "partly" if ok_l or ok_f else "fails"})
    out.append(_claim("E2-attitude-initial-convergence", "Attitude errors converge within 1 s (leader) and 2 s "
                      "(followers)", att[0]["measured"], "leader <= 1 s, followers <= 2 s (0.01 rad)",
                      att[0]["verdict"], "; ".join(f"{a['reading']}: " + ", ".join(
                          f"{k} {_fmt(x)} s" for k, x in a["measured"].items()) for a in att), **_readings(*att)))
    evs = {name: run["vehicles"][name]["observer"]["events"] for name in vehicles}
    oc = {n: max(_v(e["convergence_time"]) for e in evs[n]) for n in vehicles if evs[n]}
    oe = {n: max(_v(e["steady_error"]) for e in evs[n]) for n in vehicles if evs[n]}
    wc = max(oc.values(), default=math.nan)
    out.append(_claim("E2-observer-converges-0.5s", "Every observer converges in about 0.5 s after each disturbance "
                      "event", oc, "<= 0.5 s into the 0.1 band (partly: <= 0.75 s)",
                      "untestable" if not oc else "holds" if wc <= 0.5 else "partly" if wc <= 0.75 else "fails",
                      "slowest channel per vehicle: " + (", ".join(f"{k} {_fmt(x)} s" for k, x in oc.items())
                                                         or "no disturbance event")))
    out.append(_event_claim("E2-observer-steady-error-0.1", "Observer steady-state estimation error below 0.1", oe,
                            "< 0.1 (max from 1 s after each event to the next)", lambda x: x < 0.1,
                            lambda k, x: f"{k} {x:.3g}", "worst channel per vehicle: "))
    fc = {f: _v(run["vehicles"][f]["formation"]["measured"]["convergence_time_norm"]) for f in followers}
    out.append(_claim("E2-formation-within-5s", "lam_x, lam_y reach their desired values within 5 s (Figs 15-16, abstract)",
                      fc, "<= 5 s (measured offset within 0.01 m)", "holds" if max(fc.values()) <= 5 else "fails",
                      "measured formation offset inside 0.01 m from " + ", ".join(f"{k} {_fmt(x)} s" for k, x in fc.items())))
    form = []
    for reading, key in (("steady window", "steady_state"), ("later half of it", "steady_state_late")):
        m = {f: run["vehicles"][f]["formation"]["measured"][key] for f in followers}
        vals = {f: _v(x["norm_max"]) for f, x in m.items()}
        w = next(iter(m.values()))["window"]
        form.append({"reading": f"{reading} ({w[0]:g}-{w[1]:g} s)", "measured": vals,
                     "verdict": "holds" if max(vals.values()) < 0.01 else "fails"})
    out.append(_claim("abstract-formation-steady-error-0.01", "Formation steady-state error below 0.01 m (abstract)",
                      form[0]["measured"], "< 0.01 m (max measured offset error over the window)", form[0]["verdict"],
                      "; ".join(f"{f['reading']}: max offset error " + ", ".join(
                          f"{k} {x:.3g} m" for k, x in f["measured"].items()) for f in form), **_readings(*form)))
    return out


def _event_verdict(measured: dict[str, float], ok) -> str:
    """``holds`` when every vehicle with an event passes; ``untestable`` when no vehicle had one."""
    if not measured:
        return "untestable"
    return "holds" if all(ok(x) for x in measured.values()) else "fails"


def _event_claim(cid: str, text: str, measured: dict[str, float], threshold: str, ok, fmt, lead: str
                 ) -> dict[str, Any]:
    """A claim about the response to disturbance events: untestable where no vehicle had one."""
    return _claim(cid, text, measured, threshold, _event_verdict(measured, ok),
                  lead + (", ".join(fmt(k, x) for k, x in measured.items()) or "no disturbance event"))


def _readings(first: dict[str, Any], other: dict[str, Any]) -> dict[str, Any]:
    return {"readings": {first["reading"]: first, other["reading"]: other}}


def _attitude_readings(e1: dict[str, RunSet], v: str, main_rule: str, measure) -> list[dict[str, Any]]:
    """``measure(runs, block) -> (value, holds)`` under every rule (:func:`_by_rule`, against STSM and
    FNTSM), once for each of :data:`ATTITUDE_READINGS`: one reading each, the paper's first."""
    found = []
    for reading, block in ATTITUDE_READINGS.items():
        detail, verdict = _by_rule(e1, lambda runs, block=block: measure(runs, block), ("stsm", "fntsm"), v)
        found.append({"reading": reading, "verdict": verdict, "measured": detail[main_rule]["measured"],
                      "by_rule": detail})
    return found


def _attitude_not_faster(e1: dict[str, RunSet], v: str, main_rule: str) -> dict[str, Any]:
    """Table 4: roll/pitch of NSTSTSM converge no faster than STSM and FNTSM, under each reading."""
    def fn(runs: RunSet, block: str):
        m = {k: t_att(runs[k], v, block) for k in ("nststsm", "stsm", "fntsm")}
        if not math.isfinite(m["nststsm"]):
            return (m, None)  # NSTSTSM never settles in this measure: no time of its own to compare
        return (m, all(m["nststsm"] >= m[b] for b in ("stsm", "fntsm")))

    found = _attitude_readings(e1, v, main_rule, fn)
    first = found[0]
    m = first["measured"]
    return _claim("E1-attitude-not-faster", "Roll/pitch of NSTSTSM converge no faster than STSM and FNTSM (Table 4)",
                  m, "T_att(NSTSTSM) >= T_att(STSM) and >= T_att(FNTSM) (0.01 rad band)", first["verdict"],
                  "; ".join(_reading_text(f, lambda m: ", ".join(f"{k} {_fmt(x)}" for k, x in m.items()))
                            for f in found),
                  by_rule=first["by_rule"], **_readings(*found))


def _attitude_smaller(e1: dict[str, RunSet], v: str, main_rule: str) -> dict[str, Any]:
    """Table 5: roll/pitch steady error of NSTSTSM at most half of STSM's and FNTSM's, under each reading."""
    def fn(runs: RunSet, block: str):
        a = ss_att(runs["nststsm"], v, block)
        base = {b: ss_att(runs[b], v, block) for b in ("stsm", "fntsm")}
        if not all(math.isfinite(x) for x in [a, *base.values()]):
            return (None, None)  # a steady error missing (no data in the window)
        ratios = {b: round(a / x, 4) if x > 0 else math.inf for b, x in base.items()}
        return (ratios, all(x <= 0.5 for x in ratios.values()))

    found = _attitude_readings(e1, v, main_rule, fn)
    first = found[0]
    return _claim("E1-attitude-steady-error-far-smaller",
                  "Roll/pitch steady-state error of NSTSTSM much smaller than STSM and FNTSM (Table 5)",
                  first["measured"], "ratio <= 0.5 against each", first["verdict"],
                  "; ".join(_reading_text(f, lambda m: "NSTSTSM / baseline " + ", ".join(
                      f"{k} {x:.3g}" for k, x in m.items())) for f in found),
                  by_rule=first["by_rule"], **_readings(*found))


TORQUES = ("roll_torque", "pitch_torque")


def chattering_of(run: dict[str, Any], vehicle: str) -> dict[str, dict[str, float]]:
    """Roll and pitch torque: sign changes per second and peak-to-peak over the chatter window."""
    c = run["vehicles"][vehicle]["chattering"]
    return {n: {"sign_changes_per_s": _v(c[n]["sign_changes_per_s"]), "peak_to_peak": _v(c[n]["peak_to_peak"])}
            for n in TORQUES}


def _chattering(e1: dict[str, RunSet], v: str, main_rule: str) -> dict[str, Any]:
    """The paper's "suppresses chattering": NSTSTSM's roll and pitch torques change sign no more often
    and swing no wider than STSM's and FNTSM's (under a rule where either does not fly, untestable;
    the TSM, a sign law, is the textbook chatterer and not the paper's point of comparison here)."""
    def fn(runs: RunSet):
        mine = chattering_of(runs["nststsm"], v)
        measured = {k: chattering_of(runs[k], v) for k in ("nststsm", "stsm", "fntsm")}
        ok = all(mine[n][q] <= measured[b][n][q] for b in ("stsm", "fntsm") for n in TORQUES
                 for q in ("sign_changes_per_s", "peak_to_peak"))
        return (measured, ok)

    detail, verdict = _by_rule(e1, fn, ("stsm", "fntsm"), v)

    def brief(m: dict[str, Any]) -> str:
        return ", ".join(f"{k} {m[k]['roll_torque']['peak_to_peak']:.3g} N m p-p, "
                         f"{m[k]['roll_torque']['sign_changes_per_s']:.3g}/s" for k in m)

    window = next(iter(e1[main_rule].values()))["vehicles"][v]["chattering"]["window"]
    return _claim("E1-chattering-reduced", "NSTSTSM suppresses chattering: smoother torques than STSM and FNTSM "
                  "(abstract, Exp. 1)", detail[main_rule]["measured"],
                  f"roll and pitch torque: sign changes/s and peak-to-peak <= each baseline's, {window[0]:g}-"
                  f"{window[1]:g} s", verdict, "roll torque: " + _rules_text(detail, brief), by_rule=detail)


CLAIM_IDS = ("E1-convergence-1.2s", "E1-faster-than-STSM-20pct", "E1-faster-than-FNTSM", "abstract-faster-than-TSM-20pct",
             "E1-steady-error-below-3e-4", "E1-steady-error-50pct-below-STSM", "E1-steady-error-50pct-below-FNTSM",
             "abstract-steady-error-50pct-below-TSM", "E1-attitude-not-faster", "E1-attitude-steady-error-far-smaller",
             "E1-chattering-reduced",
             "E2-leader-converges-2s", "E2-leader-tracks-1s", "E2-followers-converge-5s", "E2-x-fluctuation-below-0.01",
             "E2-attitude-recovers-0.5s", "E2-attitude-initial-convergence", "E2-observer-converges-0.5s",
             "E2-observer-steady-error-0.1", "E2-formation-within-5s", "abstract-formation-steady-error-0.01")
