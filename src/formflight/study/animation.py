"""An animation of a run: the vehicles and their formation in motion (``formflight animate RUN_DIR``).

Reads a run folder's time series (``timeseries/<label>.parquet``, ``.npz`` or ``.csv``, as
``formflight run`` writes them) and draws, frame by frame, a top view (x-y: each vehicle a dot, a line
from each follower to its leader, a fading trail) and a 3-D view, with the time and the largest
spacing error of that instant (a follower's measured relative position (7) to its leader minus the
desired one) in the title. GIF
through matplotlib's Pillow writer (Pillow comes with matplotlib); MP4 through its FFmpeg writer, where
an ``ffmpeg`` program is on the path. The file is written whole or not at all.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from ..analysis.formations import desired_offsets
from ..core.errors import ConfigError
from ..sim.result import atomic_path

#: The formats `formflight animate` writes.
FORMATS = ("gif", "mp4")


def read_series(run_dir: Path, label: str | None = None) -> tuple[str, dict[str, np.ndarray], dict]:
    """``(label, columns, meta)`` of one run's time series in a run folder: the named one, else the first
    (in name order). Columns as ``"<vehicle>.<signal>.<component>"`` plus ``"time"``."""
    ts = Path(run_dir) / "timeseries"
    if not ts.is_dir():
        raise ConfigError("RUN_DIR", str(run_dir), "a folder written by formflight run (with timeseries/ in it)")
    files = sorted(p for p in ts.iterdir() if p.suffix in (".parquet", ".npz", ".csv"))
    labels = sorted({p.stem for p in files})
    if not labels:
        raise ConfigError("RUN_DIR", str(run_dir), "a run folder with its time series (it has none: run without "
                          "--no-series?)")
    if label is None:
        label = labels[0]
    if label not in labels:
        raise ConfigError("--run", label, f"one of {labels}")
    path = next(p for p in files if p.stem == label)
    if path.suffix == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError as err:
            raise ConfigError("RUN_DIR", str(path), "a .npz or .csv series, or pyarrow installed "
                              "(pip install 'formflight[io]') for Parquet") from err
        table = pq.read_table(path)
        meta = json.loads(table.schema.metadata[b"formflight"])
        cols = {n: table.column(n).to_numpy() for n in table.column_names}
    elif path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            cols = {k: z[k] for k in z.files if k != "formflight_meta"}
            meta = json.loads(str(z["formflight_meta"]))
    else:
        head = path.read_text().split("\n", 1)[0].split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        cols = {n: data[:, k] for k, n in enumerate(head)}
        meta = json.loads(path.with_suffix(path.suffix + ".meta.json").read_text())
    return label, cols, meta


def animate(run_dir: Path, out: Path | None = None, label: str | None = None, fps: int = 20,
            seconds: float | None = None, trail: float = 2.0, dpi: int = 80) -> Path:
    """Write the animation of one run of ``run_dir`` (module docstring) and return its path.

    Parameters
    ----------
    out : path, optional
        ``.gif`` or ``.mp4`` (default ``RUN_DIR/animation.gif``).
    label : str, optional
        Which run of a comparison (default: the first).
    fps : int
        Frames per second of the animation.
    seconds : float, optional
        Length of the animation (default: the run's own, up to 20 s: longer runs play faster).
    trail : float
        Seconds of each vehicle's past path shown (0: none).
    """
    out = Path(out) if out is not None else Path(run_dir) / "animation.gif"
    fmt = out.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise ConfigError("--out", str(out), f"a file ending in one of {['.' + f for f in FORMATS]}")
    if not 1 <= int(fps) <= 60:
        raise ConfigError("--fps", fps, "1 to 60 frames per second")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError("--out", str(out), "a .gif (no ffmpeg program on the path for MP4)")
    label, cols, meta = read_series(run_dir, label)
    vehicles = meta["vehicles"]
    t = np.asarray(cols["time"], dtype=float)
    pos = np.stack([np.column_stack([cols[f"{v}.position.{a}"] for a in "xyz"]) for v in vehicles], axis=1)
    ok = np.isfinite(pos).all(axis=(1, 2))
    if not ok.any():
        raise ConfigError("RUN_DIR", str(run_dir), "a run with at least one finite record")
    last = int(np.flatnonzero(ok)[-1])
    leader = {v["name"]: (v.get("follower") or {}).get("leader") for v in meta["config"]["vehicles"]}
    links = [(vehicles.index(f), vehicles.index(lead)) for f, lead in leader.items() if lead is not None]
    places = {v["name"]: v["follower"] for v in meta["config"]["vehicles"] if v.get("follower")}
    errs = []
    for f, place in places.items():  # the spacing error of (7) from the measured positions, on the leader's axes
        i, j = vehicles.index(f), vehicles.index(place["leader"])
        psi = np.asarray(cols[f"{place['leader']}.attitude.psi"], dtype=float)
        dx, dy = pos[:, j, 0] - pos[:, i, 0], pos[:, j, 1] - pos[:, i, 1]
        want = desired_offsets(place, t)  # through a shape change
        errs.append(np.hypot(dx * np.cos(psi) + dy * np.sin(psi) - want[:, 0],
                             -dx * np.sin(psi) + dy * np.cos(psi) - want[:, 1]))
    form_err = np.max(np.stack(errs), axis=0) if errs else None
    length = min(t[last], 20.0) if seconds is None else float(seconds)
    if not length > 0:
        raise ConfigError("--seconds", seconds, "a length > 0 s")
    n_frames = max(2, int(round(length * fps)))
    frames = np.searchsorted(t, np.linspace(t[0], t[last], n_frames)).clip(0, last)
    dt_rec = t[1] - t[0] if len(t) > 1 else 1.0
    n_trail = int(round(trail / dt_rec)) if trail > 0 else 0

    from ..analysis.figures import _plt

    plt = _plt()
    from matplotlib import animation

    fig = plt.figure(figsize=(10, 4.6))
    ax = fig.add_subplot(1, 2, 1)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    p_ok = pos[ok]
    lo, hi = p_ok.min(axis=(0, 1)), p_ok.max(axis=(0, 1))
    pad = 0.05 * max(1e-6, float((hi - lo)[:2].max())) + 0.2
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("top view", fontsize=9)
    ax3.set_xlim(lo[0] - pad, hi[0] + pad)
    ax3.set_ylim(lo[1] - pad, hi[1] + pad)
    ax3.set_zlim(lo[2] - pad, hi[2] + pad)
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ms = 5 if len(vehicles) <= 20 else (3 if len(vehicles) <= 200 else 1.5)
    colors = ["tab:red" if leader[v] is None else "tab:blue" for v in vehicles]
    dots = ax.scatter(pos[0, :, 0], pos[0, :, 1], s=ms ** 2, c=colors, zorder=3)
    (link_lines,) = ax.plot([], [], "-", color="0.6", lw=0.6, zorder=2)
    (trails,) = ax.plot([], [], ".", color="tab:blue", ms=0.5, alpha=0.3, zorder=1)
    dots3 = ax3.scatter(pos[0, :, 0], pos[0, :, 1], pos[0, :, 2], s=ms ** 2, c=colors, depthshade=False)
    title = fig.suptitle("")
    fidx = np.array([f for f, _ in links], dtype=int)
    lidx = np.array([lead for _, lead in links], dtype=int)

    def draw(k):
        i = frames[k]
        p = pos[i]
        dots.set_offsets(p[:, :2])
        if links:
            seg = np.full((len(links) * 3, 2), np.nan)
            seg[0::3], seg[1::3] = p[fidx, :2], p[lidx, :2]
            link_lines.set_data(seg[:, 0], seg[:, 1])
        if n_trail:
            past = pos[max(0, i - n_trail):i + 1:max(1, n_trail // 40)]
            trails.set_data(past[:, :, 0].ravel(), past[:, :, 1].ravel())
        dots3._offsets3d = (p[:, 0], p[:, 1], p[:, 2])
        text = f"{meta['config'].get('name') or label}: {label}, t = {t[i]:6.2f} s"
        if form_err is not None:
            text += f", largest spacing error {form_err[i]:.3g} m"
        title.set_text(text)
        return dots, link_lines, trails, dots3, title

    anim = animation.FuncAnimation(fig, draw, frames=n_frames, blit=False)
    writer = animation.PillowWriter(fps=fps) if fmt == "gif" else animation.FFMpegWriter(fps=fps)
    with atomic_path(out) as tmp:
        tmp_fmt = tmp.with_suffix(f".{fmt}")  # the writers choose by the file's suffix
        try:
            anim.save(str(tmp_fmt), writer=writer, dpi=dpi)
            tmp_fmt.replace(tmp)
        finally:
            tmp_fmt.unlink(missing_ok=True)
            plt.close(fig)
    return out
