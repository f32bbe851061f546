"""Simulation results: named signals, the configuration that made them, and exports."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import layout as L

#: Per-vehicle signals: name -> (source, first index, width, unit, component labels).
SIGNALS: dict[str, tuple[str, int, int, str, tuple[str, ...]]] = {
    "position": ("state", L.X1, 3, "m", ("x", "y", "z")),
    "attitude": ("state", L.X1 + 3, 3, "rad", ("phi", "theta", "psi")),
    "velocity": ("state", L.X2, 3, "m/s", ("x", "y", "z")),
    "rates": ("state", L.X2 + 3, 3, "rad/s", ("phi", "theta", "psi")),
    "velocity_estimate": ("state", L.XHAT, 6, "m/s|rad/s", ("x", "y", "z", "phi", "theta", "psi")),
    "disturbance_estimate": ("state", L.DHAT, 6, "m/s^2|rad/s^2", ("x", "y", "z", "phi", "theta", "psi")),
    "integrator": ("state", L.ZI, 6, "m/s^2|rad/s^2", ("x", "y", "z", "phi", "theta", "psi")),
    "reference_pose": ("state", L.POSE, 3, "m|rad", ("X", "Y", "psi")),
    "applied_inputs": ("state", L.ACT, 4, "N|N|N|N m", ("u1", "u2", "u3", "u4")),
    "thrust": ("aux", L.A_U, 1, "N", ("u1",)),
    "inputs": ("aux", L.A_U + 1, 3, "N|N|N m", ("u2", "u3", "u4")),
    "virtual_control": ("aux", L.A_V, 3, "m/s^2", ("ux", "uy", "uz")),
    "reference_position": ("aux", L.A_RP, 3, "m", ("x", "y", "z")),
    "reference_velocity": ("aux", L.A_RV, 3, "m/s", ("x", "y", "z")),
    "reference_acceleration": ("aux", L.A_RA, 3, "m/s^2", ("x", "y", "z")),
    "attitude_reference": ("aux", L.A_AR, 3, "rad", ("phi", "theta", "psi")),
    "attitude_reference_rate": ("aux", L.A_ARV, 3, "rad/s", ("phi", "theta", "psi")),
    "attitude_command": ("aux", L.A_ATTCMD, 2, "rad", ("phi", "theta")),
    "sliding": ("aux", L.A_S, 6, "m|rad", ("x", "y", "z", "phi", "theta", "psi")),
    "disturbance": ("aux", L.A_D, 6, "m/s^2|rad/s^2", ("x", "y", "z", "phi", "theta", "psi")),
    "formation": ("aux", L.A_LAM, 3, "m|m|rad", ("lam_x", "lam_y", "e_psi")),
    "formation_error": ("aux", L.A_EM, 3, "m|m|rad", ("lam_x", "lam_y", "psi")),
    "formation_sliding": ("aux", L.A_SM, 3, "m|m|rad", ("lam_x", "lam_y", "psi")),
    "formation_output": ("aux", L.A_UM, 3, "m/s|m/s|rad/s", ("v_x", "v_y", "w")),
    "reference_altitude": ("state", L.ALT + L.ALT_ZR, 1, "m", ("z_r",)),
    "formation_altitude": ("aux", L.A_ALT, 4, "m|m|m|m/s", ("lam_z", "e_z", "s_z", "w_z")),
}
#: Derived signals computed from the above.
DERIVED = {
    "position_error": ("m", ("x", "y", "z")),
    "attitude_error": ("rad", ("phi", "theta", "psi")),
    "observer_error": ("m/s^2|rad/s^2", ("x", "y", "z", "phi", "theta", "psi")),
    "torques": ("N m", ("roll", "pitch", "yaw")),
}

STATUS_TEXT = {L.S_OK: "ok", L.S_NONFINITE: "diverged (non-finite state)", L.S_BOUND: "diverged (state bound exceeded)"}
STATE_NAMES = (
    [f"x1.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
    + [f"x2.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
    + [f"observer.x2_hat.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
    + [f"observer.d_hat.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
    + [f"controller.z.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
    + [f"command_filter.{a}.{k}" for a in ("phi", "theta") for k in ("y0", "y1", "y2")]
    + [f"actuator.{u}" for u in ("u1", "u2", "u3", "u4")]
    + [f"formation.reference_pose.{c}" for c in ("X", "Y", "psi")]
    + [f"formation.integral_e_m.{c}" for c in ("lam_x", "lam_y", "psi")]
    + [f"formation.z_m.{c}" for c in ("lam_x", "lam_y", "psi")]
    + [f"formation.output_filter.{c}.{k}" for c in ("v_x", "v_y", "w") for k in ("y0", "y1")]
    + [f"formation.altitude.{c}" for c in ("z_r", "integral_e_z", "z_m", "filter.y0", "filter.y1")]
    + [f"controller.z2.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
)


def online_summary(s, summ: np.ndarray, t_div: float | None) -> dict[str, dict[str, object]]:
    """Online figures of merit per vehicle (computed in the kernel at every controller update)."""
    sim = s.sim
    out = {}
    for i, v in enumerate(s.vehicles):
        m = summ[i]
        conv = {}
        for a, name in enumerate(("x", "y", "z")):
            last = m[L.M_TOUT + a]
            if t_div is not None or last >= sim.t_final - sim.control_period / 2:
                conv[name] = float("nan")  # diverged, or still outside the band at the end
            else:
                conv[name] = 0.0 if last < 0 else float(last + sim.control_period)
        n = max(m[L.M_SSN], 1.0)
        out[v.name] = {"convergence_time": conv, "band": sim.summary_band, "steady_from": sim.steady_start,
                       "steady_max": float(m[L.M_SSMAX]), "steady_rms": float(np.sqrt(m[L.M_SSSQ] / n)),
                       "attitude_steady_max": float(m[L.M_ATTMAX]), "peak_thrust": float(m[L.M_U1PK]),
                       "peak_inputs": [float(x) for x in m[L.M_TQPK:L.M_TQPK + 3]]}
    return out


@dataclass
class SimResult:
    """The result of one simulation run.

    Attributes
    ----------
    time : ndarray (n,)
        Recording times, s.
    vehicles : tuple of str
        Vehicle names, in the order of the vehicle axis.
    state : ndarray (n, V, NS)
        Closed-loop state (:mod:`formflight.sim.layout`). From the engine, a view of a
        column-major (V, NS, n) block, so that ``state[:, i, k]`` is contiguous.
    aux : ndarray (n, V, NA)
        Controller outputs and references at the recording times (the same layout).
    config : dict
        The full resolved configuration (JSON-ready) that produced the run.
    seed : int
    status : str
        ``"ok"`` or a divergence status.
    message : str
        Human-readable status: on divergence, when, which vehicle and which state.
    arm_lengths : ndarray (V,)
        l of each vehicle's plant, to turn u2, u3 into torques.
    diverged_at : float or None
        Time of divergence.
    summary : dict
        Online figures of merit per vehicle, computed by the kernel at every controller
        update (available even when recording is decimated): convergence time per axis
        (band ``sim.summary_band``), steady max/RMS of the position error norm from
        ``sim.steady_from``, roll/pitch steady max, peak thrust and inputs.
    rotor_speeds : ndarray (n, V, 4) or None
        The rotor speeds (rad/s) of a flight on the full rigid body (:mod:`formflight.sim.flight`).
    """

    time: np.ndarray
    vehicles: tuple[str, ...]
    state: np.ndarray
    aux: np.ndarray
    config: dict
    seed: int
    status: str = "ok"
    message: str = "ok"
    arm_lengths: np.ndarray = field(default_factory=lambda: np.zeros(0))
    diverged_at: float | None = None
    summary: dict = field(default_factory=dict)
    rotor_speeds: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def dt(self) -> float:
        return float(self.config["sim"]["dt"])

    def _index(self, vehicle: str | int) -> int:
        if isinstance(vehicle, (int, np.integer)):
            return int(vehicle)
        try:
            return self.vehicles.index(vehicle)
        except ValueError:
            from ..core.errors import ConfigError, closest

            raise ConfigError("vehicle", vehicle, f"one of {list(self.vehicles)}",
                              closest(str(vehicle), self.vehicles)) from None

    def signal(self, name: str, vehicle: str | int = 0) -> np.ndarray:
        """The signal ``name`` of one vehicle, shape ``(n, width)`` (see :data:`SIGNALS`, :data:`DERIVED`)."""
        i = self._index(vehicle)
        if name == "rotor_speeds" and self.rotor_speeds is not None:
            return self.rotor_speeds[:, i, :]
        if name in SIGNALS:
            src, k, w, _, _ = SIGNALS[name]
            arr = self.state if src == "state" else self.aux
            return arr[:, i, k:k + w]
        if name == "position_error":
            return self.signal("position", i) - self.signal("reference_position", i)
        if name == "attitude_error":
            return self.signal("attitude", i) - self.signal("attitude_reference", i)
        if name == "observer_error":
            return self.signal("disturbance_estimate", i) - self.signal("disturbance", i)
        if name == "torques":
            u = self.signal("inputs", i)
            return np.column_stack([self.arm_lengths[i] * u[:, 0], self.arm_lengths[i] * u[:, 1], u[:, 2]])
        from ..core.errors import ConfigError, closest

        names = list(SIGNALS) + list(DERIVED)
        raise ConfigError("signal", name, "a name from formflight.sim.result.SIGNALS or DERIVED", closest(name, names))

    def __getitem__(self, key: tuple[str, str]) -> np.ndarray:
        vehicle, name = key
        return self.signal(name, vehicle)

    # ------------------------------------------------------------------ export

    def thinned(self, every: int) -> SimResult:
        """A view keeping every ``every``-th recorded sample (for smaller exports); metrics should use the full one."""
        if every == 1:
            return self
        sl = slice(None, None, int(every))
        return dataclasses.replace(self, time=self.time[sl], state=self.state[sl], aux=self.aux[sl],
                                   rotor_speeds=None if self.rotor_speeds is None else self.rotor_speeds[sl])

    def columns(self) -> dict[str, np.ndarray]:
        """Flat columns ``"<vehicle>.<signal>.<component>"`` plus ``"time"``."""
        cols: dict[str, np.ndarray] = {"time": self.time}
        for v in self.vehicles:
            extra = [("rotor_speeds", (None, 0, 0, "rad/s", ("1", "2", "3", "4")))] if self.rotor_speeds is not None else []
            for name, spec in (list(SIGNALS.items()) + [(k, (None, 0, 0, u, c)) for k, (u, c) in DERIVED.items()]
                               + extra):
                comps = spec[4]
                arr = self.signal(name, v)
                for j, c in enumerate(comps):
                    cols[f"{v}.{name}.{c}"] = arr[:, j]
        return cols

    def to_dataframe(self):
        """A pandas DataFrame with one column per signal component and a ``time`` column."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def _meta(self) -> dict:
        return {"status": self.status, "message": self.message, "seed": self.seed, "config": self.config,
                "vehicles": list(self.vehicles)}

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write all columns to CSV, 10 significant digits, ``nan`` where a run stopped (a JSON sidecar
        ``<path>.meta.json`` holds config and status). Needs numpy only, so a core install writes it."""
        cols = self.columns()
        table = np.column_stack([np.asarray(c, dtype=np.float64) for c in cols.values()])
        p = Path(path)
        with atomic_path(p) as tmp:
            np.savetxt(tmp, table, fmt="%.10g", delimiter=",", header=",".join(cols), comments="")
        with atomic_path(p.with_suffix(p.suffix + ".meta.json")) as tmp:
            tmp.write_text(json.dumps(self._meta(), indent=2))
        return p

    def to_npz(self, path: str | os.PathLike) -> Path:
        """Write all columns as one NumPy ``.npz`` archive (uncompressed; ``np.load(path)[name]``), the
        config and status as the JSON string ``formflight_meta``. Needs numpy only, and is fast
        (experiment 2, 301 columns of 100,001 rows: 0.4 s, against 15 s for CSV)."""
        p = Path(path)
        with atomic_path(p) as tmp, open(tmp, "wb") as f:
            np.savez(f, **self.columns(), formflight_meta=np.array(json.dumps(self._meta())))
        return p

    def to_parquet(self, path: str | os.PathLike) -> Path:
        """Write all columns to Parquet (needs pyarrow: ``pip install formflight[io]``); config in the file metadata."""
        pa, pq = parquet_modules()
        arrays, names = [], []
        for name, col in self.columns().items():
            col = np.ascontiguousarray(col, dtype=np.float64)
            # Arrow over the NumPy buffer itself: no copy (pa.array would copy every column)
            arrays.append(pa.Array.from_buffers(pa.float64(), len(col), [None, pa.py_buffer(col)]))
            names.append(name)
        # required columns (a recording has no missing values; NaN is a float): Parquet then stores
        # no definition levels, 0.42 s instead of 0.54 s for experiment 2's file
        schema = pa.schema([pa.field(n, pa.float64(), nullable=False) for n in names],
                           metadata={"formflight": json.dumps(self._meta())})
        table = pa.Table.from_arrays(arrays, schema=schema)
        p = Path(path)
        with atomic_path(p) as tmp:
            # Floats split into byte streams before LZ4 (BYTE_STREAM_SPLIT, Parquet's encoding for
            # floating point): experiment 2 at dt = 5e-4, 301 columns, 116 MB instead of 162 MB.
            # Min/max statistics only for the time column (row-group pruning by time): computing
            # them for every column took a quarter of the write (docs/performance.md).
            pq.write_table(table, tmp, compression="lz4", use_dictionary=False, use_byte_stream_split=True,
                           write_statistics=["time"])
        return p

    def to_mat(self, path: str | os.PathLike) -> Path:
        """Write a MATLAB ``.mat`` file: ``time``, one struct per vehicle with each signal as a matrix, and ``config_json``."""
        savemat = mat_writer()
        data: dict[str, object] = {"time": self.time, "config_json": json.dumps(self._meta())}
        fields = matlab_names(self.vehicles)
        for v in self.vehicles:
            names = list(SIGNALS) + list(DERIVED)
            data[fields[v]] = {n: self.signal(n, v) for n in names}
        p = Path(path)
        with atomic_path(p) as tmp:
            with open(tmp, "wb") as fh:
                savemat(fh, data, do_compression=True)
        return p


def parquet_modules():
    """``(pyarrow, pyarrow.parquet)``, what :meth:`SimResult.to_parquet` writes with; an ImportError
    naming the extra where pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("Parquet export needs pyarrow: pip install 'formflight[io]'") from exc
    return pa, pq


def mat_writer():
    """``scipy.io.savemat``, what :meth:`SimResult.to_mat` writes with; an ImportError naming the extra
    where scipy is not installed."""
    try:
        from scipy.io import savemat
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("MATLAB export needs scipy: pip install 'formflight[mat]'") from exc
    return savemat


def _matlab_name(name: str) -> str:
    """A valid MATLAB field name for a vehicle: ASCII letters, digits and ``_`` (every other character
    becomes ``_``), starting with a letter (else ``v_`` first), at most 63 characters."""
    s = "".join(c if (c.isascii() and c.isalnum()) else "_" for c in name)
    return (s if s[:1].isalpha() else f"v_{s}")[:63]


#: Field names a vehicle may not take in a .mat file: the file's other variables.
_MATLAB_RESERVED = ("time", "config_json")


def matlab_names(vehicles) -> dict[str, str]:
    """The .mat field name of each vehicle (:func:`_matlab_name`); two vehicles whose names map to the
    same field, or a name that maps to one of the file's other variables, are a ConfigError."""
    from ..core.errors import ConfigError

    out: dict[str, str] = {}
    for v in vehicles:
        f = _matlab_name(v)
        clash = [w for w, g in out.items() if g == f]
        if clash or f in _MATLAB_RESERVED:
            other = f"vehicle {clash[0]!r}" if clash else "the file's own variable"
            raise ConfigError("vehicle.name", v, f"a name whose MATLAB field ({f!r}) differs from that of {other}: "
                              "in a .mat file every character but ASCII letters, digits and _ becomes _")
        out[v] = f
    return out


def _file_mode() -> int:
    """The mode ``open`` gives a new file under this process's umask (read once, at import:
    the umask can only be read by setting it, which is not safe once threads run)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


FILE_MODE = _file_mode()


class atomic_path:
    """Context manager giving a temporary path that replaces ``path`` only on success.

    The file gets the mode a plain ``open`` would give it (mkstemp's own is 0600, which
    made every export readable by its owner only).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=self.path.parent)
        os.close(fd)
        self.tmp = Path(name)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            os.chmod(self.tmp, FILE_MODE)
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)


@dataclass
class BatchResult:
    """Many runs of the same shape advanced together; ``runs[k]`` is a :class:`SimResult`.

    ``kernel`` says which compiled loop advanced them: ``"scalar"`` (:func:`formflight.sim.kernel.run_one`,
    one run at a time) or ``"lanes"`` (:mod:`formflight.sim.lanes`, several runs per SIMD instruction;
    the same equations and integrator, equal to the scalar kernel to round-off), or ``"flight"``
    (:mod:`formflight.sim.flight`: the full rigid body, one vehicle at a time).
    """

    runs: list[SimResult]
    kernel: str = "scalar"

    def __len__(self) -> int:
        return len(self.runs)

    def __getitem__(self, k: int) -> SimResult:
        return self.runs[k]

    @property
    def ok(self) -> np.ndarray:
        return np.array([r.ok for r in self.runs])
