"""Running a loaded scenario and writing what ``neuroarm run`` promises."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from neuroarm import metrics as m
from neuroarm.errors import ConfigError, KinematicsError, NeuroarmError
from neuroarm.scenarios.loader import LoadedScenario

MAX_LOG_BYTES = 2 * 1024**3
"""Largest in-memory log a scenario run may allocate, bytes (``sim.save_every`` thins it)."""


def _check_windows(scenario: LoadedScenario) -> None:
    """Each metric window must keep at least 2 logged samples once cut at the horizon."""
    s, windows = scenario.config.sim, scenario.config.metrics
    h = s.dt * s.save_every
    for name in ("rms_window", "max_window"):
        window = getattr(windows, name)
        if window is None:
            continue
        t0, t1 = window[0], min(window[1], s.t_final)
        held = m.logged_samples((t0, t1), s.t_final, s.dt, s.save_every) if t0 <= t1 else 0
        if held < 2:
            raise scenario.locate(ConfigError(
                f"metrics.{name} = [{window[0]:g}, {window[1]:g}] s keeps {held} logged sample"
                f"{'s' * (held != 1)} within the horizon sim.t_final = {s.t_final:g} s (one every {h:g} s); "
                f"a metric needs at least 2: choose a window within [0, {s.t_final:g}] s"))


def _check_log_size(scenario: LoadedScenario, problem) -> None:
    """Refuse, before allocating, a log that would not fit: name its size and the fix."""
    if not problem.keep_logs:
        return
    n, nx = problem.n, problem.nx
    rows = problem.n_steps // problem.save_every + 2
    states = nx if problem.log_states == "all" else 2 * n
    size = rows * (1 + states + 6 * n + len(problem.norm_names)) * 8
    if size > MAX_LOG_BYTES:
        every = int(np.ceil(size / MAX_LOG_BYTES * problem.save_every))
        raise scenario.locate(ConfigError(
            f"sim.t_final = {scenario.config.sim.t_final:g} s at dt = {problem.dt:g} s logs {rows:.3g} samples, "
            f"{size / 1e9:.3g} GB in memory (at most {MAX_LOG_BYTES / 1e9:.3g} GB): log fewer with "
            f"sim.save_every = {every} or more, or shorten sim.t_final"))


def run_scenario(scenario: LoadedScenario, *, engine: str = "compiled", keep_logs: bool = True):
    """Simulate a scenario.

    Parameters
    ----------
    scenario : LoadedScenario
    engine : {"compiled", "python"}
    keep_logs : bool
        False: the result keeps no row (``SimResult.rows_kept`` False: status, stop time and
        state, configurations and the accumulated metrics; no log is allocated where the
        metrics do not need one), and ``metrics`` are those of the logged run bit for bit.

    Returns
    -------
    result : SimResult
    metrics : dict
        The metrics.json figures (see :func:`neuroarm.metrics.summary`) plus ``scenario`` and
        ``wall_time_s`` (the whole call, compilation included on a cold cache).

    Raises
    ------
    ConfigError
        Before anything runs, for a set-up the file cannot run (a horizon that is no multiple of
        ``dt``, an initial state of the wrong length, an unreachable reference, a metric window
        the horizon does not reach, a log too large to allocate), naming the file and line.
    """
    from neuroarm.sim.simulate import STIFF_METHODS, prepare, run

    cfg = scenario.config
    s = cfg.sim
    start = time.perf_counter()
    _check_windows(scenario)
    # the stiff solvers and a controller with norms of its own need the rows for the metrics
    rows = keep_logs or s.method in STIFF_METHODS or m.needs_rows(scenario.controller)
    try:
        problem = prepare(scenario.plant, scenario.controller, scenario.reference, t_final=s.t_final, dt=s.dt,
                          q0=s.q0, qd0=s.qd0, method=s.method, control_period=s.control_period,
                          save_every=s.save_every, disturbance=cfg.disturbance, changes=cfg.plant.changes,
                          bound=s.bound, engine=engine, log_states=s.log_states, keep_logs=rows,
                          metric_windows={"rms_window": cfg.metrics.rms_window,
                                          "max_window": cfg.metrics.max_window})
    except KinematicsError as err:  # the reference asks for what the arm cannot reach
        raise scenario.locate(ConfigError(f"reference: {err}")) from None
    except NeuroarmError as err:
        raise scenario.locate(err) from None
    _check_log_size(scenario, problem)
    result = run(problem, {"scenario": cfg.id})
    metrics = {"scenario": cfg.id,
               **m.summary(result, rms_window=cfg.metrics.rms_window, max_window=cfg.metrics.max_window,
                           t_final=s.t_final)}
    if not keep_logs and result.rows_kept:
        result = m.without_rows(result, rms_window=cfg.metrics.rms_window, max_window=cfg.metrics.max_window,
                                t_final=s.t_final)
    metrics["wall_time_s"] = time.perf_counter() - start
    return result, metrics


def _lookup(metrics: dict, key: str):
    node = metrics
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _has(metrics: dict, key: str) -> bool:
    head, _, last = key.rpartition(".")
    node = _lookup(metrics, head) if head else metrics
    return isinstance(node, dict) and last in node


def missed(metrics: dict, bands: dict) -> list[str]:
    """Why a run does not count as a success, one line each: every band of ``bands`` it
    misses (:func:`check_expected`), and a divergence no band expected."""
    lines = check_expected(metrics, bands)
    if metrics.get("status") != "ok" and "status" not in bands:
        lines.append(f"status = {metrics.get('status')!r}, and no band expects a divergence")
    return lines


def check_expected(metrics: dict, expected: dict) -> list[str]:
    """Compare metrics with a scenario's ``[expected]`` bands; one message per failure.

    A band is ``[lo, hi]`` (scalar metric, or the same band for every joint) or a list of
    per-joint bands; a string or boolean must match exactly.
    """
    failures = []
    for key, band in expected.items():
        value = _lookup(metrics, key)
        if value is None:
            failures.append(f"{key}: null (see the warnings), expected {band!r}" if _has(metrics, key)
                            else f"{key}: no such metric")
            continue
        if isinstance(band, (str, bool)):
            if value != band:
                failures.append(f"{key} = {value!r}, expected {band!r}")
            continue
        values = np.atleast_1d(np.asarray(value, dtype=float))
        bands = np.asarray(band, dtype=float)
        if bands.ndim == 1:
            bands = np.tile(bands, (values.size, 1))
        if bands.shape != (values.size, 2):
            failures.append(f"{key}: band shape {bands.shape} does not fit {values.size} values")
            continue
        for i, (v, (lo, hi)) in enumerate(zip(values, bands)):
            if np.isnan(v):
                failures.append(f"{key}[{i}] = null outside [{lo:.6g}, {hi:.6g}]")
            elif not (lo <= v <= hi):
                failures.append(f"{key}[{i}] = {v:.6g} outside [{lo:.6g}, {hi:.6g}]")
    return failures


def write_outputs(out_dir, scenario: LoadedScenario, result, metrics: dict, *, plots: bool = True,
                  figure_process=None, fmt: str = "csv", single: bool = False) -> Path:
    """Write metrics.json, trajectory.csv, scenario.toml and the figures into ``out_dir``.

    ``fmt`` names the trajectory file: "csv" (``trajectory.csv``, 17 digits), "csv.gz" or
    "parquet"; ``single`` stores its signals at 7 significant digits (see
    :meth:`SimResult.write_trajectory`).  Files an earlier run wrote into ``out_dir`` (the
    names of :data:`neuroarm.scenarios.outputs.RUN_FILES`) are removed; other files stay.

    Everything is written into a temporary folder first and moved into place at the end, so
    an interrupted run never leaves half a result.  With a started
    :class:`neuroarm.plots.worker.FigureProcess` the figures are drawn there, while this process
    writes the files; should it fail, they are drawn here.
    """
    from neuroarm.plots.signals import RunSignals

    from neuroarm.scenarios.outputs import check_out_dir, clear_run_files, trajectory_name

    out = check_out_dir(Path(out_dir))
    trajectory = trajectory_name(fmt)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".neuroarm-", dir=out.parent))
    try:
        signals = tmp.with_name(tmp.name + "-signals.npz")
        if plots and figure_process is not None:
            RunSignals.of(result).save(signals)
            figure_process.submit(signals, tmp, scenario.id)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        result.write_trajectory(tmp / trajectory, single=single)
        (tmp / "scenario.toml").write_text(scenario.to_toml())
        if plots and (figure_process is None or figure_process.wait()):
            from neuroarm.plots import run_figures

            run_figures(result, tmp, title=scenario.id)
        out.mkdir(parents=True, exist_ok=True)
        clear_run_files(out)
        for item in tmp.iterdir():
            os.replace(item, out / item.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        signals.unlink(missing_ok=True)
    return out
