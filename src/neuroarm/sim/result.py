"""The read-only record of one closed-loop run."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from neuroarm.errors import ConfigError


def _readonly(a) -> np.ndarray:
    """A read-only float64 view of ``a`` (no copy: the engine's log columns are kept as views)."""
    v = np.asarray(a, dtype=np.float64).view()
    v.setflags(write=False)
    return v


@dataclass(frozen=True)
class SimResult:
    """Logged signals of a simulation, one row per saved sample.

    Attributes
    ----------
    t : (N,) s
    q, qd : (N, n) rad, rad/s
    q_ref, qd_ref, qdd_ref : (N, n) the reference q_d, qd_d, qdd_d
    tau_cmd : (N, n) N m, the control law's output
    tau : (N, n) N m, the torque applied after the actuator limit
    tau_d : (N, n) N m, the load disturbance acting on the arm
    xc : (N, n_xc) controller state (weights, estimates); (N, 0) when the run logged only the
        state norms (``states_logged`` False: use :meth:`require_states`, which says so)
    status : "ok" or "diverged"
    message : why the run stopped early, empty when ok
    t_stop : time the run reached, s
    x_stop : state at ``t_stop`` (the offending state when diverged)
    dt, control_period : integration step and (sampled mode) control period, s
    plant, controller, reference : the configurations that produced the run (None when loaded
        from a file without them)
    meta : free-form facts (scenario id, engine, wall time)
    state_norms : dict of str to (N,), or None
        The Euclidean norm of each range of :meth:`Controller.norm_slices` at every sample, as
        the engine logged it (None: not logged; :meth:`norm_series` then takes them from ``xc``).
    states_logged : bool
        Whether ``xc`` holds the controller states (``log_states = "all"``, or a controller
        without states).
    rows_kept : bool
        False for a run made with ``keep_logs=False``: no row is kept (every logged array has
        0 rows), only the status, the stop time and state, the configurations, ``meta`` and
        ``accumulated``, from which :func:`neuroarm.metrics.summary` gives the figures of the
        logged run bit for bit.
    accumulated : AccumulatedMetrics, optional
        The metric figures the engine accumulated over the logged samples, and their windows
        (:mod:`neuroarm.sim.metric_kernels`).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    tau_d: np.ndarray
    xc: np.ndarray
    status: str
    message: str
    t_stop: float
    x_stop: np.ndarray
    dt: float
    control_period: float | None = None
    plant: Any = None
    controller: Any = None
    reference: Any = None
    meta: dict = field(default_factory=dict)
    state_norms: dict | None = None
    states_logged: bool = True
    rows_kept: bool = True
    accumulated: Any = None

    _ARRAYS = ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tau_d", "xc", "x_stop")
    _ROWS = ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tau_d", "xc")

    def __post_init__(self):
        for name in self._ARRAYS:
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        if self.state_norms is not None:
            object.__setattr__(self, "state_norms", {k: _readonly(v) for k, v in self.state_norms.items()})

    # ------------------------------------------------------------------ what was logged
    def require_rows(self, what: str) -> None:
        """Raise :class:`ConfigError` naming ``what`` when the run kept no rows (``keep_logs=False``)."""
        if not self.rows_kept:
            raise ConfigError(f"{what} cannot be computed: this result kept no logged sample (a run with "
                              "keep_logs=False); rerun it with keep_logs=True")

    def require_states(self, what: str) -> np.ndarray:
        """``xc``, or :class:`ConfigError` naming ``what`` when the run logged only the state norms."""
        self.require_rows(what)
        if not self.states_logged:
            raise ConfigError(f"{what} cannot be computed: this run logged only the norms of the controller "
                              'states (log_states = "norms"); run it with log_states = "all" (scenario key '
                              'sim.log_states = "all")')
        return self.xc

    def norm_series(self) -> dict[str, np.ndarray]:
        """The Euclidean norm of each range of the controller's :meth:`~Controller.norm_slices`,
        name -> (N,): as logged, or from ``xc`` when the norms were not logged."""
        if self.state_norms is not None:
            return dict(self.state_norms)
        if self.controller is None or self.plant is None:
            return {}
        slices = self.controller.norm_slices(self.plant)
        xc = self.require_states("the state norms") if slices else self.xc
        return {name: np.linalg.norm(xc[:, sl], axis=1) for name, sl in slices.items()}

    def without_rows(self) -> "SimResult":
        """This result with no row kept (see ``rows_kept``)."""
        empty = {name: getattr(self, name)[:0] for name in self._ROWS}
        norms = None if self.state_norms is None else {k: v[:0] for k, v in self.state_norms.items()}
        return replace(self, **empty, state_norms=norms, rows_kept=False)

    # ------------------------------------------------------------------ derived signals
    @property
    def n_dof(self) -> int:
        return self.q.shape[1]

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``e = q_d - q``, (N, n) rad."""
        return self.q_ref - self.q

    @property
    def error_rate(self) -> np.ndarray:
        """``de/dt = qd_d - qd``, (N, n) rad/s."""
        return self.qd_ref - self.qd

    def window(self, t0: float = 0.0, t1: float = np.inf) -> np.ndarray:
        """Boolean mask of samples with ``t0 <= t <= t1`` (a small tolerance keeps the ends)."""
        eps = 1e-9 * max(1.0, abs(t1) if np.isfinite(t1) else 1.0)
        return (self.t >= t0 - eps) & (self.t <= t1 + eps)

    def diagnostics(self) -> dict[str, np.ndarray]:
        """The controller's derived time series (see :meth:`Controller.diagnostics`)."""
        if self.controller is None or self.plant is None:
            return {}
        self.require_rows("the controller's diagnostics")
        return self.controller.diagnostics(self)

    # ------------------------------------------------------------------ files
    def diagnostic_columns(self) -> list[tuple[str, np.ndarray]]:
        """The controller's diagnostics as named columns, each name ending in its unit
        (``norm_W_nm``, ``lyapunov_V_j``, ``c_W_1``; see ``Controller.diagnostic_units``).
        A series whose controller declares no unit keeps its bare name."""
        units = getattr(self.controller, "diagnostic_units", {})
        cols = []
        for name, series in self.diagnostics().items():
            if np.ndim(series) == 1 and len(series) == len(self.t):
                cols.append((f"{name}_{units[name]}" if name in units else name, series))
        return cols

    def csv_columns(self) -> list[tuple[str, np.ndarray]]:
        """Named columns of ``trajectory.csv`` (units in the names)."""
        self.require_rows("a trajectory")
        n = self.n_dof
        cols: list[tuple[str, np.ndarray]] = [("t_s", self.t)]
        groups = [("q{}_rad", self.q), ("qd{}_rad_s", self.qd), ("q{}_ref_rad", self.q_ref),
                  ("qd{}_ref_rad_s", self.qd_ref), ("qdd{}_ref_rad_s2", self.qdd_ref),
                  ("e{}_rad", self.error), ("tau{}_cmd_nm", self.tau_cmd), ("tau{}_nm", self.tau),
                  ("tau{}_d_nm", self.tau_d)]
        for pattern, arr in groups:
            cols += [(pattern.format(i + 1), arr[:, i]) for i in range(n)]
        return cols + self.diagnostic_columns()

    def to_csv(self, path, *, digits: int = 17) -> None:
        """Write one column per signal; the header names the units.  ``digits`` significant
        digits (17 round-trips float64 exactly); a path ending in ``.gz`` is compressed."""
        cols = self.csv_columns()
        data = np.column_stack([c for _, c in cols])
        np.savetxt(path, data, delimiter=",", fmt=f"%.{digits}g", header=",".join(name for name, _ in cols),
                   comments="")

    def to_parquet(self, path, *, single: bool = False) -> None:
        """Write the columns of :meth:`csv_columns` to a Parquet file, zstd-compressed
        (needs pyarrow: ``pip install 'neuroarm[parquet]'``).

        ``single`` stores every signal but ``t_s`` as float32 (7 significant digits), about a
        third of the float64 file; every logged sample is kept either way.
        """
        pa, pq = _pyarrow("writing a Parquet trajectory")
        cols = self.csv_columns()
        table = pa.table({name: (np.asarray(c, dtype=np.float32) if single and name != "t_s" else np.asarray(c))
                          for name, c in cols})
        pq.write_table(table, path, compression="zstd", use_byte_stream_split=True, use_dictionary=False)

    def write_trajectory(self, path, *, single: bool = False) -> Path:
        """Write the trajectory in the format named by the suffix of ``path``: ``.csv``,
        ``.csv.gz`` (7 significant digits with ``single``, else 17) or ``.parquet``.
        :func:`read_trajectory` reads each back."""
        path = Path(path)
        kind = trajectory_format(path)
        if kind == "parquet":
            self.to_parquet(path, single=single)
        else:
            self.to_csv(path, digits=7 if single else 17)
        return path

    def save(self, path) -> None:
        """Save to a ``.npz`` file; :meth:`load` restores it (configurations as JSON)."""
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        norms = self.state_norms or {}
        arrays.update({f"state_norm_{i}": v for i, v in enumerate(norms.values())})
        acc = self.accumulated
        if acc is not None:
            arrays.update(accumulated_mp=acc.mp, accumulated_acc=acc.acc)
        info = {
            "status": self.status, "message": self.message, "t_stop": self.t_stop, "dt": self.dt,
            "control_period": self.control_period, "meta": self.meta,
            "state_norms": None if self.state_norms is None else list(norms), "states_logged": self.states_logged,
            "rows_kept": self.rows_kept,
            "accumulated": None if acc is None else {"rms_window": acc.rms_window, "max_window": acc.max_window,
                                                     "names": list(acc.names),
                                                     "state_norm_max": acc.state_norm_max},
            "plant": None if self.plant is None else self.plant.model_dump(mode="json", by_alias=True),
            "controller": None if self.controller is None else self.controller.model_dump(mode="json"),
            "reference": None if self.reference is None else self.reference.model_dump(mode="json"),
        }
        np.savez_compressed(path, info=np.array(json.dumps(info)), **arrays)

    @classmethod
    def load(cls, path) -> "SimResult":
        """Read a file written by :meth:`save`."""
        from neuroarm.controllers.base import controller_from_dict
        from neuroarm.plants import TwoLinkArm
        from neuroarm.references import reference_from_dict

        from neuroarm.sim.metric_kernels import AccumulatedMetrics

        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {name: z[name] for name in cls._ARRAYS}
                info = json.loads(str(z["info"]))
                names = info.get("state_norms")
                norms = None if names is None else {k: z[f"state_norm_{i}"] for i, k in enumerate(names)}
                acc = info.get("accumulated")
                if acc is not None:
                    acc = AccumulatedMetrics(mp=z["accumulated_mp"], acc=z["accumulated_acc"],
                                             rms_window=_window(acc["rms_window"]),
                                             max_window=_window(acc["max_window"]), names=tuple(acc["names"]),
                                             state_norm_max=acc.get("state_norm_max"))
        except (OSError, KeyError, ValueError) as err:
            raise ConfigError(f"{path}: not a neuroarm result file ({err})") from None
        plant = None if info["plant"] is None else TwoLinkArm.model_validate(info["plant"])
        controller = None if info["controller"] is None else controller_from_dict(info["controller"])
        reference = None if info["reference"] is None else reference_from_dict(info["reference"])
        return cls(**arrays, status=info["status"], message=info["message"], t_stop=info["t_stop"],
                   dt=info["dt"], control_period=info["control_period"], plant=plant, controller=controller,
                   reference=reference, meta=info["meta"], state_norms=norms,
                   states_logged=info.get("states_logged", True), rows_kept=info.get("rows_kept", True),
                   accumulated=acc)


def _window(w):
    return None if w is None else (float(w[0]), float(w[1]))


TRAJECTORY_FILES = ("trajectory.csv", "trajectory.csv.gz", "trajectory.parquet")
"""The file names ``neuroarm run`` and ``neuroarm reproduce`` give a trajectory."""


def trajectory_format(path) -> str:
    """``"csv"`` (also ``.csv.gz``) or ``"parquet"`` from a file name; ConfigError otherwise."""
    name = Path(path).name.lower()
    if name.endswith((".csv", ".csv.gz")):
        return "csv"
    if name.endswith(".parquet"):
        return "parquet"
    raise ConfigError(f"{path}: a trajectory file ends in .csv, .csv.gz or .parquet")


def _pyarrow(what: str):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ConfigError(f"{what} needs pyarrow: pip install 'neuroarm[parquet]'") from None
    return pa, pq


def read_trajectory(path) -> dict[str, np.ndarray]:
    """Read a trajectory written by ``neuroarm run`` or ``neuroarm reproduce``.

    Parameters
    ----------
    path : str or Path
        A ``trajectory.csv``, ``trajectory.csv.gz`` or ``trajectory.parquet`` file (the format
        is taken from the suffix; Parquet needs pyarrow).

    Returns
    -------
    dict of str to (N,) float64 arrays
        One entry per column, in file order, named with units (``t_s``, ``q1_rad``, ...,
        ``tau1_cmd_nm``, the controller's diagnostics).
    """
    path = Path(path)
    kind = trajectory_format(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such trajectory file")
    try:
        if kind == "parquet":
            _, pq = _pyarrow(f"reading {path}")
            table = pq.read_table(path)
            return {name: table.column(name).to_numpy().astype(np.float64) for name in table.column_names}
        import gzip

        opener = gzip.open if path.name.lower().endswith(".gz") else open
        with opener(path, "rt") as fh:
            names = fh.readline().strip().split(",")
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
    except (OSError, ValueError) as err:
        raise ConfigError(f"{path}: not a neuroarm trajectory file ({err})") from None
    if data.size == 0:
        data = np.empty((0, len(names)))
    if data.shape[1] != len(names):
        raise ConfigError(f"{path}: not a neuroarm trajectory file ({data.shape[1]} values per row, {len(names)} "
                          "column names)")
    return {name: data[:, i].copy() for i, name in enumerate(names)}
