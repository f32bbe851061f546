"""``formflight reproduce``: both experiments, figures, Tables 2-5, the claims and REPORT.md."""

from __future__ import annotations

import math
import multiprocessing
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import claims as C
from ..analysis import evaluation as ev
from ..analysis import metrics as M
from ..analysis import tables as T
from ..core.signals import as_worker, signals_held
from ..core.version import __version__
from ..scenarios.files import load
from .drawing import transportable
from .experiment import run_study
from .outputs import dump_json, staging, study_figures, study_metrics

RULES = ("equal-gains", "equal-peak", "equal-rms")
FORMATION_BAND = 1e-3  # the band on s_m of the "with bands" runs (equations.md)

# A vehicle of Table 1's mass with the actuators four rotors give it: thrust at most twice hover (a
# thrust-to-weight ratio of 2, usual for a 2 kg multirotor), so each rotor gives at most F = m g / 2
# (9.8 N); |u2|, |u3| at most F (one rotor full, its opposite off: a torque of l F = 1.96 N m on
# Table 1's 0.2 m arm); |u4| at most 2 kappa F with an assumed propeller drag-to-thrust ratio
# kappa = 0.016 m (two rotors full). Within these bounds, the four rotors give what they can of
# the command, roll and pitch first, then thrust, then yaw (formflight.model.rotors).
THRUST_TO_WEIGHT = 2.0
DRAG_TO_THRUST_M = 0.016


def actuator_limits(sf) -> dict[str, float]:
    """``--set`` overrides that give every vehicle of a scenario file the limits above."""
    out = {}
    for v in sf.scenario.vehicles:
        hover = v.params.mass * v.params.gravity
        rotor = THRUST_TO_WEIGHT * hover / 4
        out |= {f"vehicle.{v.name}.limits.thrust_max": THRUST_TO_WEIGHT * hover,
                f"vehicle.{v.name}.limits.roll_pitch_input_max": rotor,
                f"vehicle.{v.name}.limits.yaw_torque_max": 2 * DRAG_TO_THRUST_M * rotor,
                f"vehicle.{v.name}.limits.rotor_thrust_max": rotor,
                f"vehicle.{v.name}.limits.drag_to_thrust": DRAG_TO_THRUST_M}
    return out
SENS_DT = (1e-3, 5e-4, 2.5e-4)
SENS_WN = (50.0, 100.0, 200.0)

CHOICES = [
    ("(4) limits", "arcsin argument clipped to [-1, 1]; uz + g floored at 0.1 m/s^2; phi_d, theta_d clipped to 60 deg"),
    ("(5) position rows", "the plant receives the thrust vector of the measured attitude; the difference from the "
                          "commanded virtual control is part of the lumped disturbance"),
    ("(21) observer form", "generalized super-twisting: phi1 = sig^gd(e) + e, phi2 = phi1' phi1"),
    ("(21) applied input", "b u in the observer's position rows is eq (3) at the measured attitude and applied thrust, "
                           "not the commanded virtual control (with the commanded one the loop diverges)"),
    ("(33) exponent", "the condition is 1 < p1/q1 < 2 (the text's 1 < q1/p1 < 2 contradicts its own p1 = 7, q1 = 5)"),
    ("(34) attitude reference derivatives", "second-order linear command filter on phi_d, theta_d from (4) "
                                            "(wn = 100 rad/s, zeta = 0.9); its output is the attitude reference"),
    ("follower k3", "followers use the leader's k3 (the paper's follower list repeats k_m3)"),
    ("(7) sign", "lam = leader minus follower on the leader's body axes (makes the paper's triangle)"),
    ("(55) follower reference", "u_m drives the follower's reference pose through (6); lam uses the leader's measured "
                                "pose and that reference; reference acceleration from a filter on u_m "
                                "(wn = 100 rad/s); altitude reference = the leader's z_d"),
    ("Table 6 timing", "step at 10 s, sine added at 30 s (Table 6 and the figure discussion; the text's '20 s' is "
                       "read as a typo)"),
    ("baseline gains", "not given by the paper: shown under three rules (equal gains, equal peak and equal RMS "
                       "virtual control over the first 3 s); FNTSM a = 0.25, gamma1 = 1.5, r = 1/2; TSM guard "
                       "eps = 1e-4 on |e1|"),
    ("timing", "controller updated every step, outputs held (zero-order hold) over the step; plant, observers, "
               "integrators, filters and follower references integrated together with RK4"),
]


def _f(x: Any, d: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never"
    if isinstance(x, dict):
        return ", ".join(f"{k}: {_f(v, d)}" for k, v in x.items())
    if isinstance(x, float):
        return f"{x:.{d}g}"
    return str(x)


def _chatter_row(label: str, res, vehicle: str, win: tuple[float, float]) -> list[Any]:
    t = res.time
    tq = res.signal("torques", vehicle)
    u2 = res.signal("inputs", vehicle)[:, 0]
    sc, p2p = M.chattering(t, tq[:, 0], *win)
    ep = np.linalg.norm(res.signal("position_error", vehicle), axis=1)
    ea = np.linalg.norm(res.signal("attitude_error", vehicle)[:, :2], axis=1)
    return [label, vehicle, float(np.ptp(u2[(t >= win[0]) & (t <= win[1])])), p2p, sc,
            M.steady_state_error(t, ep, *win)[0], M.steady_state_error(t, ea, *win)[0]]


def reproduce(out: Path, sensitivity: bool = True, log: Callable[[str], None] = print,
              force: bool = False) -> tuple[list[dict], bool]:
    """Run everything and write the report into ``out`` (whole or not at all; an existing folder only
    with ``force``, replaced whole); returns (claims, any run diverged)."""
    t_start = time.perf_counter()
    with staging(out, force) as tmp:
        # the robustness study (beyond the paper) shares nothing with the rest: it flies in a process
        # of its own meanwhile, and the report waits for its rows at the end
        log("robustness study of crazyflie-circle (in a second process, meanwhile) ...")
        robustness = None
        try:
            from ..analysis import figures

            robustness = Background(robustness_outputs, tmp / "robustness", list(figures.FORMATS))
            claims, diverged = _reproduce_in(tmp, robustness, sensitivity, log, t_start)
        finally:
            if robustness is not None:
                robustness.stop()
    return claims, diverged


def _reproduce_in(tmp: Path, robustness: Background, sensitivity: bool, log: Callable[[str], None],
                  t_start: float) -> tuple[list[dict], bool]:
    """The body of :func:`reproduce`, writing into the staging folder ``tmp``."""
    written: list[Path] = []
    diverged = False
    # ------------------------------------------------------------ experiment 1 under each rule
    e1 = load("paper-circle")
    e1_runs: dict[str, list[dict]] = {}
    e1_studies = {}
    for rule in RULES:
        log(f"experiment 1, baseline rule {rule} ...")
        st = run_study(e1, rule)
        e1_studies[rule] = st
        doc = study_metrics(st, e1)
        e1_runs[rule] = doc["runs"]
        dump_json(tmp / "metrics" / f"paper-circle.{rule}.json", doc)
        diverged |= any(not r.ok for r in st.results.values())
    main = e1_studies["equal-gains"]
    log("experiment 1, TSM as written (no boundary layer) ...")
    tsm_rows = _tsm_rows(e1, main)
    study_figures(main, e1, tmp / "figures", written, prefix="e1_")
    tabs = T.paper_tables(e1_runs["equal-gains"], "uav")
    T.write(tabs, tmp / "tables", written)
    # ------------------------------------------------------------ experiment 1 disturbed, observer on/off
    log("experiment 1 under a constant 0.5 disturbance, observer on and off ...")
    e1d = load("paper-circle-disturbed")
    e1d_on = run_study(e1d)
    e1d_off = run_study(load("paper-circle-disturbed", {"vehicle.uav.controller.use_observer": False}))
    dump_json(tmp / "metrics" / "paper-circle-disturbed.json", study_metrics(e1d_on, e1d))
    study_figures(e1d_on, e1d, tmp / "figures", written, prefix="e1d_")
    dist_rows = []
    for lab in e1d_on.results:
        row = [lab]
        for st in (e1d_on, e1d_off):
            m = ev.vehicle_metrics(st.results[lab], "uav", e1d.analysis)
            row += [max((x if x is not None else math.inf) for x in m["position"]["convergence_time"].values()),
                    m["position"]["steady_state"]["norm_max"]]
        dist_rows.append(row)
    # ------------------------------------------------------------ experiment 2
    log("experiment 2 (formation, Table 6) ...")
    e2 = load("paper-formation")
    e2_st = run_study(e2)
    e2_doc = study_metrics(e2_st, e2)
    dump_json(tmp / "metrics" / "paper-formation.json", e2_doc)
    study_figures(e2_st, e2, tmp / "figures", written, prefix="e2_")
    diverged |= any(not r.ok for r in e2_st.results.values())
    # ------------------------------------------------------------ as written vs boundary bands
    log("boundary bands ...")
    e1b = run_study(load("paper-circle", {"compare": ["nststsm"], "vehicle.uav.controller.bands": "recommended"}))
    bset = {f"vehicle.{n}.controller.bands": "recommended" for n in ("leader", "follower1", "follower2")}
    bset.update({f"vehicle.{n}.follower.gains.band": FORMATION_BAND for n in ("follower1", "follower2")})
    e2b = run_study(load("paper-formation", bset))
    win1 = tuple(e1.analysis["chatter_window"])
    win2 = tuple(e2.analysis["chatter_window"])
    band_rows = [_chatter_row("E1 as written", main.results["nststsm"], "uav", win1),
                 _chatter_row("E1 with bands", e1b.results["nststsm"], "uav", win1)]
    r2a, r2b = e2_st.results[e2_st.variants[0].label], e2b.results[e2b.variants[0].label]
    for v in r2a.vehicles:
        band_rows.append(_chatter_row("E2 as written", r2a, v, win2))
    for v in r2b.vehicles:
        band_rows.append(_chatter_row("E2 with bands", r2b, v, win2))
    e2b_doc = study_metrics(e2b, e2)
    dump_json(tmp / "metrics" / "paper-formation.bands.json", e2b_doc)
    # ------------------------------------------------------------ claims
    claims = C.evaluate(e1_runs, e2_doc["runs"])
    dump_json(tmp / "claims.json", claims)
    # ------------------------------------------------------------ with the actuators a vehicle has
    log("both experiments with actuator limits ...")
    e1l = load("paper-circle", actuator_limits(e1))
    e1l_runs = {}
    for rule in RULES:
        st = run_study(e1l, rule)
        e1l_runs[rule] = study_metrics(st, e1l)["runs"]
    e2l = load("paper-formation", actuator_limits(e2))
    e2l_doc = study_metrics(run_study(e2l), e2l)
    dump_json(tmp / "metrics" / "paper-circle.limited.json", {"runs": e1l_runs})
    dump_json(tmp / "metrics" / "paper-formation.limited.json", e2l_doc)
    claims_limited = C.evaluate(e1l_runs, e2l_doc["runs"])
    dump_json(tmp / "claims.limited.json", claims_limited)
    limited = (e1l, e2l, claims_limited, e1l_runs, e2l_doc)
    # ------------------------------------------------------------ sensitivity
    sens_rows: list[list[Any]] = []
    if sensitivity:
        log("sensitivity to the step and the command filter ...")
        grid = [(dt, 100.0) for dt in SENS_DT] + [(5e-4, wn) for wn in SENS_WN if wn != 100.0]
        for dt, wn in grid:
            ov = {"sim.dt": dt, "sim.command_filter.wn": wn}
            s1 = run_study(load("paper-circle", ov))
            s2 = run_study(load("paper-formation", ov))
            r1 = [ev.run_metrics(lab, r, e1.analysis) for lab, r in s1.results.items()]
            r2 = [ev.run_metrics(lab, r, e2.analysis) for lab, r in s2.results.items()]
            c = {x["id"]: x for x in C.evaluate({"equal-gains": r1}, r2)}
            nst = {x["label"]: x for x in r1}["nststsm"]
            res1 = s1.results["nststsm"]
            u2p2p = float(np.ptp(res1.signal("torques", "uav")[res1.time >= e1.analysis["steady_window"][0], 0]))
            sens_rows.append([dt, wn, C.t_conv(nst, "uav"), C.ss_pos(nst, "uav"), u2p2p,
                              c["E1-faster-than-STSM-20pct"]["measured"], c["E1-steady-error-50pct-below-FNTSM"]["measured"],
                              max(c["E2-followers-converge-5s"]["measured"].values()),
                              max(c["E2-observer-converges-0.5s"]["measured"].values(), default=None),
                              max(c["abstract-formation-steady-error-0.01"]["measured"].values()),
                              "ok" if all(r.ok for r in list(s1.results.values()) + list(s2.results.values()))
                              else "diverged"])
    # ------------------------------------------------------------ report
    log("leader-follower against consensus ...")
    law_rows = formation_law_rows(tmp / "metrics", {"paper-formation": e2_doc})  # experiment 2 as run above
    rob_rows = robustness.result()
    text = _report(e1, e2, e1_studies, e1_runs, tabs, dist_rows, band_rows, claims, sens_rows, e2_doc,
                   time.perf_counter() - t_start, (win1, win2), tsm_rows, limited)
    text += _robustness_section(rob_rows)
    text += _formation_law_section(law_rows)
    (tmp / "REPORT.md").write_text(text)
    return claims, diverged


def robustness_outputs(out: Path, formats: list[str] | None = None) -> list:
    """The robustness study of ``crazyflie-circle`` (:mod:`formflight.study.robustness`), its outputs
    written into ``out`` (its figures in ``formats``, :data:`formflight.analysis.figures.FORMATS`, as the
    caller's); returns its rows."""
    from ..analysis import figures
    from .robustness import run_robustness, write_robustness

    if formats is not None:
        figures.FORMATS[:] = formats

    cf = load("crazyflie-circle")
    rows = run_robustness(cf)
    write_robustness(rows, cf, out)
    return rows


def _child(fn: Callable, args: tuple, conn) -> None:
    """A :class:`Background` process's body: ``fn(*args)`` sent back, or its error
    (:func:`formflight.study.drawing.transportable`) with its traceback's text."""
    import traceback

    as_worker()  # (started with the stop signals held back)
    try:
        conn.send(("value", fn(*args)))
    except BaseException as err:  # sent back to be raised in the parent
        conn.send(("error", transportable(err), traceback.format_exc()))
    finally:
        conn.close()


class Background:
    """``fn(*args)`` evaluated in a new process meanwhile (``spawn``: none of this one's threads or
    state carried over; ``fn`` a module-level function), or here at once where no process can be
    started.

    Parameters
    ----------
    fn : callable
        A function importable by its module and name; its value must pickle.
    *args
        Its arguments (they must pickle).
    """

    def __init__(self, fn: Callable, *args: Any):
        ctx = multiprocessing.get_context("spawn")
        self._value: Any = None
        self._proc = None
        try:
            self._conn, child = ctx.Pipe(duplex=False)
            with signals_held():  # a stop signal now would leave the process behind, unseen
                self._proc = ctx.Process(target=_child, args=(fn, args, child), daemon=True)
                self._proc.start()
            child.close()
        except OSError:
            self._proc = None
            self._value = fn(*args)

    def result(self) -> Any:
        """The function's value (waits for the process); its error raised here as itself (or as
        :func:`formflight.study.drawing.transportable` makes it), the process's traceback as a note."""
        if self._proc is None:
            return self._value
        try:
            message = self._conn.recv()
        except EOFError:
            self._proc.join()
            raise RuntimeError(f"the background process ended without a result "
                               f"(exit status {self._proc.exitcode})") from None
        self._proc.join()
        if message[0] == "error":
            err = message[1]
            err.add_note(f"(raised in the background process)\n{message[2]}")
            raise err
        return message[1]

    def stop(self) -> None:
        """End the process if it is still running (the caller failed meanwhile)."""
        with signals_held():
            if self._proc is not None and self._proc.is_alive():
                self._proc.terminate()
                self._proc.join()


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_f(x) for x in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _gains_lines(e1_studies) -> str:
    lines = []
    for rule, st in e1_studies.items():
        for v in st.variants:
            g = v.scenario.vehicles[0].controller.gains
            args = ", ".join(f"{k}={_fmt_g(x)}" for k, x in vars(g).items())
            lines.append(f"| {rule} | {v.label} | {type(g).__name__}({args}) | {v.note} |")
    return "| rule | law | gains | how |\n|---|---|---|---|\n" + "\n".join(lines) + "\n"


def _fmt_g(x: Any) -> str:
    if isinstance(x, tuple):
        return "[" + ",".join(f"{y:.4g}" for y in x) + "]"
    return f"{x:.4g}" if isinstance(x, float) else str(x)


VERDICTS = ("holds", "partly", "fails", "untestable")


def _vec(x: Any) -> str:
    vals = tuple(x) if isinstance(x, (tuple, list)) else (x,)
    return f"{vals[0]:g}" if len(set(vals)) == 1 else "[" + ", ".join(f"{v:g}" for v in vals) + "]"


def _limits_text(lim) -> str:
    caps = [(n, getattr(lim, a)) for n, a in (("thrust", "thrust_max"), ("|u2|, |u3|", "roll_pitch_input_max"),
                                              ("|u4|", "yaw_torque_max"))]
    held = [f"{n} <= {v:g}" for n, v in caps if math.isfinite(v)]
    return (f"tilt {math.degrees(lim.tilt_max):.0f} deg, uz + g >= {lim.uz_floor:g} m/s^2, "
            + (", ".join(held) if held else "no thrust or torque limits"))


def setup_lines(name: str, sf) -> list[str]:
    """The setup of one experiment, every figure read from its resolved configuration."""
    sc = sf.scenario
    a = sf.analysis
    lines = []
    groups: dict[str, list[str]] = {}
    for v in sc.vehicles:
        ob = v.controller.observer
        key = (f"observer (21) kd1 = {_vec(ob.kd1)}, kd2 = {_vec(ob.kd2)}, gamma_d = {ob.gamma:.4g}; "
               f"{v.controller.kind.value} gains {type(v.controller.gains).__name__}("
               + ", ".join(f"{k}={_fmt_g(x)}" for k, x in vars(v.controller.gains).items()) + "); "
               f"bands e2 = {_vec(v.controller.bands.e2)}, s = {_vec(v.controller.bands.s)}; "
               f"limits: {_limits_text(v.limits)}; actuator lag {v.actuator_lag:g} s")
        if v.follower is not None:
            g = v.follower.gains
            key += (f"; formation (54)-(55) c_m = {_vec(g.c_m)}, k_m1 = {_vec(g.k_m1)}, k_m2 = {_vec(g.k_m2)}, "
                    f"k_m3 = {_vec(g.k_m3)}, band {g.band:g}")
        groups.setdefault(key, []).append(v.name)
    for key, names in groups.items():
        lines.append(f"- {name}, {', '.join(names)}: {key}.")
    lines.append(f"- {name}, analysis: convergence band {a['band']:g} m (rad for attitude), relative band "
                 f"{a['relative_band']:g} of the initial error, observer band {a['observer_band']:g}; steady window "
                 f"{a['steady_window'][0]:g}-{a['steady_window'][1]:g} s, chattering window "
                 f"{a['chatter_window'][0]:g}-{a['chatter_window'][1]:g} s.")
    return lines


def e2_rows(e2_doc: dict[str, Any]) -> list[list[Any]]:
    """Experiment 2's table: per vehicle, position, attitude, observer (after the events) and formation."""
    def worst(xs, missing):
        xs = list(xs)
        if not xs:
            return None
        if any(x is None for x in xs):
            return missing  # never converged (inf) or no data (nan), whatever the others
        return max(xs)

    rows = []
    for v, m in e2_doc["runs"][0]["vehicles"].items():
        f = m.get("formation", {}).get("measured", {})
        evs = m["observer"]["events"]
        rows.append([v, worst(m["position"]["convergence_time"].values(), math.inf),
                     m["position"]["steady_state"]["norm_max"],
                     worst((m["attitude"]["convergence_time"]["phi"], m["attitude"]["convergence_time"]["theta"]),
                           math.inf),
                     worst([e["convergence_time"] for e in evs], math.inf),
                     worst([e["steady_error"] for e in evs], math.nan),
                     f.get("convergence_time_norm"), f.get("steady_state", {}).get("norm_max")])
    return rows


def _tsm_rows(e1, main) -> list[list[Any]]:
    """The TSM baseline as written and as compared (with the file's boundary layer), equal gains."""
    band = e1.baseline_bands.get("tsm", 0.0)
    if "tsm" not in e1.compare or band == 0.0:
        return []
    rows = []
    bare = run_study(load("paper-circle", {"compare": ["nststsm", "tsm"], "baseline_bands.tsm": 0.0}),
                     "equal-gains").results["tsm"]
    for what, res in (("as written (sign)", bare), (f"boundary layer {band:g} on s (compared)", main.results["tsm"])):
        m = ev.vehicle_metrics(res, "uav", e1.analysis)
        r = {"label": "tsm", "status": res.status, "vehicles": {"uav": m}}
        rows.append([what, res.status, C.t_conv(r, "uav"), C.ss_pos(r, "uav"),
                     m["chattering"]["roll_torque"]["peak_to_peak"]])
    return rows


def _report(e1, e2, e1_studies, e1_runs, tabs, dist_rows, band_rows, claims, sens_rows, e2_doc, seconds,
            windows, tsm_rows, limited) -> str:
    s1 = e1.scenario
    sim = s1.sim
    p = s1.vehicles[0].params
    counts = {k: sum(c["verdict"] == k for c in claims) for k in VERDICTS}
    out = ["# Reproduction report: Dou et al., Sci Rep 15, 24039 (2025)\n",
           f"Generated by formflight {__version__} (`formflight reproduce`) on Python {platform.python_version()}, "
           f"{seconds:.0f} s on this machine. Every figure below was measured by this run; nothing is copied from "
           f"the paper.\n",
           f"**Verdicts: {counts['holds']} claims hold, {counts['partly']} hold partly, {counts['fails']} fail, "
           f"{counts['untestable']} cannot be tested here.**\n",
           "## Setup\n",
           f"- Plant: Table 1, m = {p.mass} kg, g = {p.gravity}, l = {p.arm_length} m, I = {p.inertia} kg m^2, "
           f"kd = {p.drag_translational}, ktau = {p.drag_rotational}.",
           f"- Integration: fixed-step {sim.integrator.value.upper()}, dt = {sim.dt:g} s, controller updated every "
           f"{sim.control_every} step(s) ({sim.control_period:g} s), outputs held between updates.",
           f"- Command filter: {sim.command_filter.kind.value}, wn = {sim.command_filter.wn:g} rad/s, "
           f"zeta = {sim.command_filter.zeta:g}; formation output filter wn = {sim.command_filter.formation_wn:g} rad/s.",
           *setup_lines("Experiment 1", e1), *setup_lines("Experiment 2", e2),
           "- Convergence time: first time after which the error stays inside the band; steady-state error: max "
           "over the steady window. Where a figure reads two ways (attitude against the raw or the filtered command, "
           "followers against their reference or their slot, the formation error over the window or its later "
           "half), claims.json keeps both under `readings`, the paper's likely reading first.\n",
           "### Gains of experiment 1 under each baseline rule\n", _gains_lines(e1_studies),
           *(["\n### The TSM baseline\n",
              "The traditional TSM with a sign reaching law does not fly in this cascade; the comparisons use it "
              "with a boundary layer, the smallest of a grid with which it converges (see the scenario file).\n",
              _table(["TSM", "status", "position conv. (s)", "position steady (m)", "roll torque p-p (N m)"],
                     tsm_rows)] if tsm_rows else []),
           "\n### Choices where the paper is silent or inconsistent (as implemented)\n",
           "| where | choice |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in CHOICES) + "\n",
           "## Claims\n",
           "Comparative claims of experiment 1 are evaluated under all three baseline rules: *holds* = under every "
           "rule, *partly* = under some, *fails* = tested and held under none, *untestable* = no rule could test it. "
           "Under a rule where a baseline does not fly (diverged, or never inside the band) the comparison is "
           "untestable: a claim never holds because a baseline failed. The measured value shown is the "
           "equal-gains one.\n",
           "| id | claim | measured | threshold | verdict | why |\n|---|---|---|---|---|---|"]
    for c in claims:
        out.append(f"| {c['id']} | {c['claim']} | {_f(c['measured'])} | {c['threshold']} | **{c['verdict']}** | "
                   f"{c['why']} |")
    out.append("\n## Experiment 1: circle (Tables 2-5, equal-gains baselines)\n")
    titles = {"table2_position_convergence": "Table 2: position convergence time (s, 0.01 m band)",
              "table3_position_steady_error": "Table 3: position steady-state error (m, 10-20 s)",
              "table4_attitude_convergence": "Table 4: attitude convergence time (s, 0.01 rad band)",
              "table5_attitude_steady_error": "Table 5: attitude steady-state error (rad, 10-20 s)"}
    for name, (h, rows) in tabs.items():
        out.append(f"### {titles[name]}\n\n" + T.markdown(h, rows))
    out.append("### Under the other rules (all-axes convergence time / steady error norm)\n")
    rows = []
    for rule, runs in e1_runs.items():
        for r in runs:
            rows.append([rule, r["label"], C.t_conv(r, "uav"), C.ss_pos(r, "uav"), C.t_att(r, "uav"), C.ss_att(r, "uav")])
    out.append(_table(["rule", "law", "position conv. (s)", "position steady (m)", "roll/pitch conv. (s)",
                       "roll/pitch steady (rad)"], rows))
    for name, cap in (("e1_trajectories_3d", "Fig. 5: 3-D trajectories"), ("e1_position_tracking", "Fig. 6: tracking"),
                      ("e1_position_errors", "Fig. 7: position errors (right: steady window, full resolution)"),
                      ("e1_attitude_tracking", "Fig. 8: attitude tracking"), ("e1_attitude_errors", "Fig. 9: attitude errors"),
                      ("e1_inputs", "Thrust and torques (right: 1 s at full resolution, where chattering shows)")):
        out.append(f"![{cap}](figures/{name}.png)\n\n*{cap}.*\n")
    out.append("### Under a constant 0.5 disturbance on every channel\n")
    out.append(_table(["law", "conv. (s), observer on", "steady (m), observer on", "conv. (s), observer off",
                       "steady (m), observer off"], dist_rows))
    out.append("![observer](figures/e1d_observer.png)\n\n*Observer estimates against the true disturbance "
               "(experiment 1, constant 0.5).*\n")
    out.append("## Experiment 2: formation under Table 6\n")
    rows = e2_rows(e2_doc)
    out.append(_table(["vehicle", "position conv. (s)", "position steady (m)", "roll/pitch conv. (s)",
                       "observer conv. after event (s)", "observer steady error", "formation conv. (s)",
                       "formation steady (m)"], rows))
    for name, cap in (("e2_trajectories_3d", "Fig. 11: 3-D formation"), ("e2_xy_projection", "Fig. 12: x-y projection"),
                      ("e2_position_tracking", "Fig. 13: tracking"), ("e2_position_errors", "Fig. 14: position errors"),
                      ("e2_formation_variables", "Fig. 15: formation variables"),
                      ("e2_formation_errors", "Fig. 16: formation errors (measured positions)"),
                      ("e2_attitude_tracking", "Fig. 17: attitude"), ("e2_attitude_errors", "Fig. 18: attitude errors"),
                      ("e2_observer", "Figs 19-20: observer estimates and errors"), ("e2_inputs", "Thrust and torques")):
        out.append(f"![{cap}](figures/{name}.png)\n\n*{cap}.*\n")
    out.extend(_limited_section(claims, limited, e1_runs["equal-gains"]))
    out.append("## Chattering: the laws as written against boundary bands\n")
    b = e1.scenario.vehicles[0].controller.bands.recommended()
    out.append(f"Bands: {_vec(b.e2)} on e2, {_vec(b.s)} on s for every channel, {FORMATION_BAND:g} on s_m "
               "(equations.md). "
               f"Window: {windows[0][0]:g}-{windows[0][1]:g} s (E1), {windows[1][0]:g}-{windows[1][1]:g} s (E2).\n")
    out.append(_table(["run", "vehicle", "u2 peak-to-peak (N)", "roll torque p-p (N m)", "roll torque sign changes/s",
                       "position error max (m)", "roll/pitch error max (rad)"], band_rows))
    if sens_rows:
        out.append("## Sensitivity to the step and the command filter\n")
        out.append("Each row reruns both experiments (equal-gains baselines). A figure that moves between rows is a "
                   "property of the discretisation, not of the law.\n")
        out.append(_table(["dt (s)", "wn (rad/s)", "E1 NSTSTSM conv. (s)", "E1 steady (m)", "E1 roll torque p-p (N m)",
                           "time saved vs STSM", "steady ratio vs FNTSM", "E2 slowest follower conv. (s)",
                           "E2 slowest observer (s)", "E2 formation steady (m)", "status"], sens_rows))
    out.append("## Reading the verdicts\n")
    out.extend(_readings_of_verdicts(claims, band_rows, e1_studies))
    return "\n".join(out) + "\n"


def _readings_of_verdicts(claims: list[dict], band_rows: list[list[Any]], e1_studies) -> list[str]:
    """The closing paragraphs, each sentence from the claims and tables above."""
    by = {c["id"]: c for c in claims}
    lines = []
    ch = by["E1-chattering-reduced"]
    m = ch["measured"]
    if m:
        lines.append(f"- Chattering ({ch['threshold']}, equal gains): NSTSTSM's roll torque swings "
                     f"{m['nststsm']['roll_torque']['peak_to_peak']:.3g} N m peak to peak and changes sign "
                     f"{m['nststsm']['roll_torque']['sign_changes_per_s']:.3g} times a second, STSM's "
                     f"{m['stsm']['roll_torque']['peak_to_peak']:.3g} N m and "
                     f"{m['stsm']['roll_torque']['sign_changes_per_s']:.3g}/s, FNTSM's "
                     f"{m['fntsm']['roll_torque']['peak_to_peak']:.3g} N m and "
                     f"{m['fntsm']['roll_torque']['sign_changes_per_s']:.3g}/s: the claim of reduced chattering "
                     f"**{ch['verdict']}** over the three rules ({ch['why']}).")
    written = next((r for r in band_rows if r[0] == "E1 as written"), None)
    banded = next((r for r in band_rows if r[0] == "E1 with bands"), None)
    if written and banded:
        lines.append(f"- With boundary bands NSTSTSM's roll torque swings {banded[3]:.3g} N m peak to peak instead of "
                     f"{written[3]:.3g}, and its steady position error is {banded[5]:.3g} m instead of "
                     f"{written[5]:.3g} (experiment 1).")
    tsm = [by["abstract-faster-than-TSM-20pct"], by["abstract-steady-error-50pct-below-TSM"]]
    grounded = {r: d["untestable"] for r, d in tsm[0]["by_rule"].items() if d["holds"] is None}
    if grounded:
        lines.append("- The traditional TSM does not fly under " + ", ".join(f"{r} ({w})" for r, w in grounded.items())
                     + f": the two claims against it are {tsm[0]['verdict']} and {tsm[1]['verdict']}, from the "
                     "rules where it does.")
    notes = {r: st.variants for r, st in e1_studies.items()}
    spread = {c["id"]: {r: d["holds"] for r, d in c["by_rule"].items()} for c in claims if "by_rule" in c}
    mixed = [cid for cid, d in spread.items() if len({x for x in d.values() if x is not None}) > 1]
    if mixed:
        lines.append(f"- The paper does not say how its baselines were tuned; {len(mixed)} of the comparative claims "
                     f"({', '.join(mixed)}) change verdict between the rules ({', '.join(notes)}), so each is shown "
                     "under every rule.")
    return [ln + "\n" for ln in lines]


def _robustness_section(rows) -> str:
    """The report's robustness section: the survival table of crazyflie-circle and where to look."""
    from .robustness import survival_table

    ok = sum(r.success for r in rows)
    return ("\n## Beyond the paper: how each law holds up on a small quadrotor\n\n"
            "`formflight robustness crazyflie-circle` (docs/flying.md): the paper's circle flown by a Crazyflie on "
            "the full rigid body (rotors, 72 ms motor lag, noise, 500 Hz, 1 m/s of wind with turbulence), one "
            f"factor at a time over ten levels, every law: {len(rows)} runs, {ok} of them with a steady maximum "
            "error within 0.1 m. The levels each law survives, counted from the factor's nominal level (the rows, "
            "a table per factor and the figures are in `robustness/`):\n\n" + T.markdown(*survival_table(rows)))


#: The comparisons of the formation laws: scenario, overrides that make its followers consensus followers.
CONSENSUS_CASES = (
    ("paper-formation", {f"vehicle.{f}.follower.{k}": v for f, other in (("follower1", "follower2"),
                                                                         ("follower2", "follower1"))
                         for k, v in (("law", "consensus"), ("neighbours", ["leader", other]))}),
    ("wedge-10", {"formation.law": "consensus"}),
)


def formation_law_rows(metrics_dir: Path | None = None, as_shipped: dict[str, dict] | None = None) -> list[list[Any]]:
    """Each case of :data:`CONSENSUS_CASES` under the paper's leader-follower law and under consensus (the
    same shape, disturbances and gains ``c_m``): per run the worst follower's measured formation error
    (x-y, steady window), its convergence time, the largest link amplification down a chain and the
    closest approach of two vehicles. Writes each run's metrics into ``metrics_dir`` where given.
    ``as_shipped``: the metrics of scenarios already run as shipped (their leader-follower run), by name."""
    rows = []
    known = as_shipped or {}
    for name, consensus in CONSENSUS_CASES:
        for law, overrides in (("leader-follower", {}), ("consensus", consensus)):
            if not overrides and name in known:
                doc = known[name]
            else:
                sf = load(name, overrides)
                doc = study_metrics(run_study(sf), sf)
            if metrics_dir is not None:
                dump_json(metrics_dir / f"{name}.{law}.json", doc)
            run = doc["runs"][0]
            meas = [m["formation"]["measured"] for m in run["vehicles"].values() if "formation" in m]
            conv = [m["convergence_time_norm"] for m in meas]
            form = run.get("formation") or {}
            rows.append([name, law, max(m["steady_state"]["norm_max"] for m in meas),
                         math.inf if any(c is None for c in conv) else max(conv),
                         _or_dash((form.get("string_stability") or {}).get("largest_l2")),
                         _or_dash((form.get("separation") or {}).get("closest_m"))])
    return rows


def _or_dash(x: Any) -> Any:
    """A figure, or '-' where there is none (no chain of two links, say)."""
    return "-" if x is None else x


def _formation_law_section(rows: list[list[Any]]) -> str:
    """The report's section on the distributed alternative (the paper's future work 2)."""
    return ("\n## Beyond the paper: leader-follower against consensus\n\n"
            "The paper's future work 2, a distributed formation: each consensus follower drives its reference pose "
            "from its neighbours' estimates of the formation's centre (its leader and its followers, or the named "
            "`neighbours`; docs/formations.md), a linear law with the same c_m as the paper's (54)-(55) but none of "
            "its super-twisting terms. Experiment 2 (Table 6 disturbances; each follower listens to the leader and "
            "the other follower) and `wedge-10` (two chains of four, no disturbance), each law on the same shape, "
            "disturbances and vehicles; formation errors from the measured positions, x-y, over each file's steady "
            "window (metrics in `metrics/*.leader-follower.json`, `metrics/*.consensus.json`):\n\n"
            + _table(["scenario", "law", "worst steady formation error (m)", "worst convergence (s)",
                      "largest link amplification (L2)", "closest approach (m)"], rows))


def _peak_roll(runs: list[dict]) -> float | None:
    """NSTSTSM's peak roll torque in experiment 1 (equal gains), from its metrics."""
    return next((r["vehicles"]["uav"]["peak"]["roll_torque"] for r in runs if r["label"] == "nststsm"), None)


def _limited_section(claims: list[dict], limited, unlimited_runs: list[dict]) -> list[str]:
    """Each claim with unlimited actuators beside the same claim with the limits of :func:`actuator_limits`."""
    e1l, e2l, claims_limited, e1l_runs, e2l_doc = limited
    lim1, lim2 = e1l.scenario.vehicles[0].limits, e2l.scenario.vehicles[0].limits
    out = ["## With the actuators a vehicle has\n",
           f"Both experiments again, every vehicle limited as a {e1l.scenario.vehicles[0].params.mass:g} kg "
           f"quadrotor with four rotors of {lim1.roll_pitch_input_max:.3g} N each (thrust-to-weight "
           f"{THRUST_TO_WEIGHT:g}): thrust <= {lim1.thrust_max:.3g} N, |u2|, |u3| <= {lim1.roll_pitch_input_max:.3g} N "
           f"(roll and pitch torque <= {lim1.roll_pitch_input_max * e1l.scenario.vehicles[0].params.arm_length:.3g} "
           f"N m on the {e1l.scenario.vehicles[0].params.arm_length:g} m arm), |u4| <= {lim1.yaw_torque_max:.3g} N m "
           f"(an assumed drag-to-thrust ratio of {DRAG_TO_THRUST_M:g} m); experiment 2 the same "
           f"(thrust <= {lim2.thrust_max:.3g} N). Within these bounds the four rotors (plus configuration, "
           f"{lim1.rotor_thrust_max:.3g} N each) give what they can of the command, roll and pitch first, then "
           "thrust, then yaw (`formflight.model.rotors.prioritized_inputs`). Files: claims.limited.json, "
           "metrics/*.limited.json.\n"]
    status = [f"{r['label']} ({rule}): {r['message']}" for rule, runs in e1l_runs.items() for r in runs
              if r["status"] != "ok"]
    status += [f"experiment 2: {r['message']}" for r in e2l_doc["runs"] if r["status"] != "ok"]
    if status:
        out.append("Runs that diverged with the limits: " + "; ".join(status) + ".\n")
    peaks = []
    for name, runs in (("experiment 1, NSTSTSM", [r for r in e1l_runs["equal-gains"] if r["label"] == "nststsm"]),
                       ("experiment 2", e2l_doc["runs"])):
        for r in runs:
            for v, m in r["vehicles"].items():
                peaks.append([f"{name}, {v}", m["peak"]["thrust"], m["peak"]["roll_torque"],
                              C.t_conv(r, v), C.ss_pos(r, v)])
    out.append(_table(["run (limited)", "peak thrust (N)", "peak roll torque (N m)", "position conv. (s)",
                       "position steady (m)"], peaks))
    p = e1l.scenario.vehicles[0].params
    e1_peak = _peak_roll(unlimited_runs)
    asks = (f"; without limits the law asks for up to {e1_peak:.3g} N m (experiment 1, NSTSTSM's peak roll torque)"
            if e1_peak is not None else "")
    out.append(f"With Table 1's inertia (Ix = {p.inertia[0]:g} kg m^2) that roll torque is an angular acceleration of "
               f"at most {lim1.roll_pitch_input_max * p.arm_length / p.inertia[0]:.3g} rad/s^2{asks}.\n")
    lim = {c["id"]: c for c in claims_limited}
    rows = [[c["id"], c["verdict"], lim[c["id"]]["verdict"], _f(lim[c["id"]]["measured"])] for c in claims]
    moved = sum(r[1] != r[2] for r in rows)
    out.append(f"{moved} of {len(rows)} verdicts move with the limits.\n")
    out.append(_table(["claim", "unlimited", "limited", "measured, limited"], rows))
    return out
