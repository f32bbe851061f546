"""Figures equivalent to the paper's Figs 5-20 (matplotlib, written as PNG; SVG or PDF on request).

One colour per controller or vehicle, kept across figures; axes labelled with
units; a zoomed panel where a steady-state error is too small to see at full
scale; long series are thinned for the vector files (every sample kept in zoom
panels, where chattering shows).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..sim.result import SimResult

COLORS = {"nststsm": "#d62728", "stsm": "#1f77b4", "fntsm": "#2ca02c", "tsm": "#9467bd",
          "leader": "#d62728", "follower1": "#1f77b4", "follower2": "#2ca02c", "reference": "#000000"}
_PALETTE = ["#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
LABELS = {"nststsm": "NSTSTSM", "stsm": "STSM", "fntsm": "FNTSM", "tsm": "TSM", "pd": "PD", "geometric": "geometric"}
MAX_POINTS = 4000
FORMATS = ["png"]  # what save() writes; the CLI's --figure-format sets it (a vector copy doubles the time)
PNG_DPI = 150  # 1050 x 1200 pixels for a 7 x 8 inch figure: sharp on a screen; SVG or PDF for print


def color(name: str, k: int = 0) -> str:
    return COLORS.get(name, _PALETTE[k % len(_PALETTE)])


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 100,
                         "savefig.bbox": "tight", "svg.fonttype": "none"})
    return plt


def prepare() -> None:
    """Import and configure matplotlib now (a process forked after this inherits it ready)."""
    _plt()


def _thin(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every k-th sample, at most :data:`MAX_POINTS` (for paths in space, where no extreme in time matters)."""
    step = max(1, len(t) // MAX_POINTS)
    return t[::step], y[::step]


def envelope(t: np.ndarray, y: np.ndarray, bins: int = MAX_POINTS // 2) -> tuple[np.ndarray, np.ndarray]:
    """A long signal as the per-bin minimum and maximum of ``bins`` equal runs of samples, in time order.

    A figure cannot show more points than it has pixels; a stride would skip the peaks of a
    chattering torque, this keeps every bin's extremes (so the signal's global ones too) as samples
    of the signal itself. Signals of at most ``2 bins`` samples are returned whole. NaN samples
    (after a divergence) stay NaN, so the line breaks there.
    """
    n = len(t)
    if n <= 2 * bins:
        return t, y
    k = -(-n // bins)
    nb = -(-n // k)
    pad = nb * k - n
    yy = np.concatenate([y, np.full(pad, np.nan)]) if pad else y
    lo_src = np.where(np.isnan(yy), np.inf, yy).reshape(nb, k)
    hi_src = np.where(np.isnan(yy), -np.inf, yy).reshape(nb, k)
    base = np.arange(nb) * k
    imin = np.minimum(base + lo_src.argmin(axis=1), n - 1)
    imax = np.minimum(base + hi_src.argmax(axis=1), n - 1)
    idx = np.column_stack([np.minimum(imin, imax), np.maximum(imin, imax)]).ravel()
    return t[idx], y[idx]


def _grid_layout(fig, rows: int, cols: int, row_gap: float = 0.45, col_gap: float = 1.0) -> None:
    """Fixed margins and gaps (inches) for a grid of axes with a suptitle.

    Room for tick labels and axis labels between the axes; the saved file is cropped to its
    contents (``savefig.bbox = "tight"``). matplotlib's ``tight_layout`` would measure every
    text first, a third of the time a figure takes to draw.
    """
    w, h = fig.get_size_inches()
    left, right, bottom, top = 0.9, 0.15, 0.5, 0.55
    axes_h = (h - bottom - top - row_gap * (rows - 1)) / rows
    axes_w = (w - left - right - col_gap * (cols - 1)) / cols
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=row_gap / axes_h, wspace=col_gap / axes_w)


def _plain_ticks():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _pos: f"{v:g}")


def _no_ticks():
    from matplotlib.ticker import NullFormatter

    return NullFormatter()


def save(fig, out: Path, name: str, written: list[Path], crop: bool = True) -> None:
    """Write ``name.<ext>`` for each of :data:`FORMATS` (PNG at :data:`PNG_DPI`; SVG and PDF are vector).

    The figure is cropped to its contents (the tight box is measured once for all the formats)
    unless ``crop`` is false, for a figure laid out with :func:`_grid_layout`, whose margins hold
    its labels already (measuring the box is a fifth of such a figure's time). The PNG is
    compressed at zlib level 1: a third larger than level 6, four times faster to write.
    """
    out.mkdir(exist_ok=True)  # (not its parents: a staging folder removed meanwhile is not made again)
    box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(0.1) if crop else fig.bbox_inches
    for ext in FORMATS:
        kw = {"dpi": PNG_DPI, "pil_kwargs": {"compress_level": 1}} if ext == "png" else {}
        p = out / f"{name}.{ext}"
        fig.savefig(p, bbox_inches=box, **kw)
        written.append(p)
    _plt().close(fig)


Series = list[tuple[str, SimResult, str]]  # (label, result, vehicle)


def _label(name: str) -> str:
    return LABELS.get(name, name)


def trajectories_3d(series: Series, title: str, out: Path, name: str, written: list[Path], reference: bool = True):
    plt = _plt()
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for k, (lab, res, v) in enumerate(series):
        p = res.signal("position", v)
        t, pp = _thin(res.time, p)
        ax.plot(pp[:, 0], pp[:, 1], pp[:, 2], color=color(lab, k), lw=1.2, label=_label(lab))
        if reference and (k == 0 or res.config["vehicles"][res.vehicles.index(v)].get("follower")):
            r = _thin(res.time, res.signal("reference_position", v))[1]
            ax.plot(r[:, 0], r[:, 1], r[:, 2], "--", color="k", lw=0.8, label="reference" if k == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    save(fig, out, name, written)


def xy_projection(series: Series, title: str, out: Path, name: str, written: list[Path]):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for k, (lab, res, v) in enumerate(series):
        p = _thin(res.time, res.signal("position", v))[1]
        r = _thin(res.time, res.signal("reference_position", v))[1]
        ax.plot(p[:, 0], p[:, 1], color=color(lab, k), lw=1.2, label=_label(lab))
        ax.plot(r[:, 0], r[:, 1], "--", color=color(lab, k), lw=0.7, alpha=0.7)
        ax.plot(p[0, 0], p[0, 1], "o", color=color(lab, k), ms=4)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title + " (dashed: references, dots: start)")
    ax.legend(fontsize=8)
    save(fig, out, name, written)


def channels(series: Series, signal: str, ref_signal: str | None, comps: list[tuple[int, str, str]], title: str,
             out: Path, name: str, written: list[Path], zoom: tuple[float, float] | None = None):
    """One row per component of a recorded signal (and its reference, dashed), plus a zoomed column."""
    arrays = [res.signal(signal, v) for _, res, v in series]
    refs = None if ref_signal is None else [res.signal(ref_signal, v) for _, res, v in series]
    derived_channels(series, arrays, comps, title, out, name, written, zoom=zoom, references=refs)


def derived_channels(series: Series, arrays: list[np.ndarray], comps: list[tuple[int, str, str]], title: str,
                     out: Path, name: str, written: list[Path], zoom: tuple[float, float] | None = None,
                     symlog: dict[int, float] | None = None, references: list[np.ndarray] | None = None):
    """One row per component of precomputed arrays (one per series entry), plus a zoomed column over ``zoom``.

    ``references`` are drawn dashed (black when several series share one reference).
    ``symlog`` maps row indices to the linear threshold of a symmetric-log axis, so a
    torque of a few N m stays visible beside one of thousands. The full-run column is
    drawn through its per-bin envelope (:func:`envelope`); the zoom column keeps every sample.
    """
    plt = _plt()
    ncol = 2 if zoom else 1
    fig, axes = plt.subplots(len(comps), ncol, figsize=(7 if zoom else 5.5, 2.0 * len(comps)), squeeze=False)
    for row, (j, cname, unit) in enumerate(comps):
        for col in range(ncol):
            ax = axes[row, col]
            for k, ((lab, res, _v), arr) in enumerate(zip(series, arrays)):
                t = res.time
                m = np.ones_like(t, bool) if col == 0 else (t >= zoom[0]) & (t <= zoom[1])
                pick = envelope if col == 0 else (lambda a, b: (a, b))
                ax.plot(*pick(t[m], arr[m, j]), color=color(lab, k), lw=1.0, label=_label(lab))
                if references is not None:
                    ref_color = "k" if len(series) > 1 and k == 0 else color(lab, k)
                    ax.plot(*pick(t[m], references[k][m, j]), "--", color=ref_color, lw=0.8,
                            label="reference" if k == 0 else None, alpha=0.8)
            if symlog is not None and row in symlog:
                ax.set_yscale("symlog", linthresh=symlog[row])
                ax.yaxis.set_major_formatter(_plain_ticks())  # plain text: mathtext labels cost 0.3 s a figure
                ax.yaxis.set_minor_formatter(_no_ticks())
            ax.set_ylabel(f"{cname} ({unit})")
            if row == len(comps) - 1:
                ax.set_xlabel("t (s)")
            if col == 1:
                ax.set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s", fontsize=8)
            if row == 0 and col == 0:
                long = max(len(_label(lab)) for lab, _r, _v in series) > 12  # "law: vehicle" labels
                ax.legend(fontsize=7, ncol=2 if long else min(5, len(series) + 1), loc="upper right")
    fig.suptitle(title)
    _grid_layout(fig, len(comps), ncol)
    save(fig, out, name, written, crop=False)


def observer(series: Series, title: str, out: Path, name: str, written: list[Path]):
    """Estimate against the true disturbance (left) and the estimation error (right), six channels."""
    plt = _plt()
    names = [("x", "m/s^2"), ("y", "m/s^2"), ("z", "m/s^2"), ("phi", "rad/s^2"), ("theta", "rad/s^2"), ("psi", "rad/s^2")]
    fig, axes = plt.subplots(6, 2, figsize=(8, 11), sharex=True)
    for j, (c, unit) in enumerate(names):
        for k, (lab, res, v) in enumerate(series):
            t = res.time
            dh, d = res.signal("disturbance_estimate", v)[:, j], res.signal("disturbance", v)[:, j]
            axes[j, 0].plot(*envelope(t, dh), color=color(lab, k), lw=1.0, label=f"{_label(lab)} estimate")
            axes[j, 0].plot(*envelope(t, d), "--", color=color(lab, k), lw=0.8, alpha=0.8, label=f"{_label(lab)} true")
            axes[j, 1].plot(*envelope(t, dh - d), color=color(lab, k), lw=1.0, label=_label(lab))
        axes[j, 0].set_ylabel(f"d_{c} ({unit})")
        axes[j, 1].set_ylabel(f"error ({unit})")
        axes[j, 1].set_ylim(-0.3, 0.3)
    axes[0, 0].legend(fontsize=6, ncol=2)
    axes[0, 1].set_title("estimation error (clipped to +-0.3)", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("t (s)")
    fig.suptitle(title)
    _grid_layout(fig, 6, 2)
    save(fig, out, name, written, crop=False)


def inputs(series: Series, title: str, out: Path, name: str, written: list[Path], zoom: tuple[float, float]):
    """Thrust and the three torques, full run and a short zoom where chattering can be seen."""
    arrays = [np.column_stack([res.signal("thrust", v)[:, 0], res.signal("torques", v)]) for _, res, v in series]
    comps = [(0, "u1", "N"), (1, "roll l u2", "N m, symlog"), (2, "pitch l u3", "N m, symlog"),
             (3, "yaw u4", "N m, symlog")]
    derived_channels(series, arrays, comps, title, out, name, written, zoom=zoom, symlog={1: 1.0, 2: 1.0, 3: 0.1})


def robustness_curves(rows, factor: str, unit: str, title: str, out: Path, name: str, written: list[Path]) -> None:
    """One factor of a robustness study: each law's steady RMS position error against the factor's level
    (log scale), failed runs marked with a cross at the top of the axes (a row per law)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    mine = [r for r in rows if r.factor == factor]
    for k, law in enumerate(dict.fromkeys(r.law for r in mine)):
        rs = [r for r in mine if r.law == law]
        x = np.array([r.level for r in rs])
        y = np.array([r.steady_rms if r.success else np.nan for r in rs])
        line, = ax.plot(x, y, "o-", color=color(law, k), label=_label(law), ms=4)
        bad = np.array([not r.success for r in rs])
        if bad.any():
            ax.plot(x[bad], np.full(bad.sum(), 1.0 - 0.04 * k), "x", color=line.get_color(), ms=8, clip_on=False,
                    transform=ax.get_xaxis_transform())  # one row of crosses per law, at the top
    ax.set_yscale("log")
    ax.set_xlabel(f"{factor} ({unit})")
    ax.set_ylabel("steady RMS position error (m)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, out, name, written)


def string_stability(chains: list[tuple[str, list[list[str]], list[list[float]]]], separation: list, title: str,
                     out: Path, name: str, written: list[Path]):
    """Left: each chain's spacing-error RMS (m, log scale) against the depth of its vehicles (links from
    the root), one line per chain and run; right: the closest distance between any two vehicles over time,
    with the safety distance dashed. ``chains``: (label, chains' vehicles, their RMS); ``separation``:
    (label, :class:`formflight.analysis.formations.Separation`, safety distance or None)."""
    plt = _plt()
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(9, 3.6))
    for k, (lab, _vehicles, rms) in enumerate(chains):
        for c, r in enumerate(rms):  # (the chains' vehicles name them in metrics.json)
            a0.semilogy(np.arange(1, len(r) + 1), r, "o-", ms=2.5, lw=0.9, color=color(lab, k), alpha=0.8,
                        label=_label(lab) if c == 0 else None)
    a0.set_xlabel("depth (links from the formation's root)")
    a0.set_ylabel("spacing error RMS (m)")
    a0.set_title("along each chain", fontsize=9)
    a0.legend(fontsize=7)
    for k, (lab, sep, safety) in enumerate(separation):
        m = np.isfinite(sep.distance)
        a1.plot(sep.time[m], sep.distance[m], color=color(lab, k), lw=1.0, label=_label(lab))
        if safety is not None and k == 0:
            a1.axhline(safety, color="k", ls="--", lw=0.8, label="safety distance")
    a1.set_xlabel("t (s)")
    a1.set_ylabel("closest distance (m)")
    a1.set_title("between any two vehicles", fontsize=9)
    a1.legend(fontsize=7)
    fig.suptitle(title)
    save(fig, out, name, written)
