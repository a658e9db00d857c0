"""Scalar figures of merit of a run: tracking error, effort, saturation, state norms.

All functions take a :class:`~neuroarm.sim.SimResult`; windows are ``(t0, t1)`` in s, inclusive.
Integrals use the trapezoidal rule over the logged samples.

:func:`summary`, the figures of ``metrics.json``, reads them from the running figures the engine
accumulated while it logged (:mod:`neuroarm.sim.metric_kernels`), or, for other windows, runs
the same compiled accumulation over the stored rows; the numpy functions of this module give
the same numbers (the tests hold the two together) and serve single figures.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from neuroarm.sim import metric_kernels as mk


def _masked(result, window):
    t0, t1 = (0.0, np.inf) if window is None else window
    mask = result.window(t0, t1)
    if not mask.any():
        return mask, None
    return mask, result.t[mask]


def rms_error(result, window=None) -> np.ndarray:
    """Per-joint RMS of ``e = q_d - q`` over the window, (n,) rad; NaN if the window is empty."""
    mask, _ = _masked(result, window)
    if not mask.any():
        return np.full(result.n_dof, np.nan)
    return np.sqrt(np.mean(result.error[mask] ** 2, axis=0))


def max_error(result, window=None) -> np.ndarray:
    """Per-joint max |e| over the window, (n,) rad."""
    mask, _ = _masked(result, window)
    if not mask.any():
        return np.full(result.n_dof, np.nan)
    return np.max(np.abs(result.error[mask]), axis=0)


def mean_error(result, window=None) -> np.ndarray:
    """Per-joint mean of e over the window (a steady-state offset), (n,) rad."""
    mask, _ = _masked(result, window)
    if not mask.any():
        return np.full(result.n_dof, np.nan)
    return np.mean(result.error[mask], axis=0)


def _integral(t, y) -> np.ndarray:
    if t.size < 2:
        return np.zeros(y.shape[1:])
    return np.trapezoid(y, t, axis=0)


def integrated_squared_error(result, window=None) -> np.ndarray:
    """Per-joint integral of e^2 dt, (n,) rad^2 s."""
    mask, t = _masked(result, window)
    return _integral(t, result.error[mask] ** 2) if t is not None else np.full(result.n_dof, np.nan)


def effort(result, window=None) -> np.ndarray:
    """Per-joint integral of tau^2 dt (applied torque), (n,) N^2 m^2 s."""
    mask, t = _masked(result, window)
    return _integral(t, result.tau[mask] ** 2) if t is not None else np.full(result.n_dof, np.nan)


def peak_torque(result, window=None, commanded: bool = False) -> np.ndarray:
    """Per-joint max |tau| (applied, or commanded), (n,) N m."""
    mask, _ = _masked(result, window)
    sig = result.tau_cmd if commanded else result.tau
    if not mask.any():
        return np.full(result.n_dof, np.nan)
    return np.max(np.abs(sig[mask]), axis=0)


def saturation_fraction(result, window=None) -> np.ndarray:
    """Per-joint fraction of samples where the commanded torque exceeded the limit, (n,)."""
    mask, _ = _masked(result, window)
    if not mask.any():
        return np.full(result.n_dof, np.nan)
    limit = result.plant.torque_limit() if result.plant is not None else np.full(result.n_dof, np.inf)
    return np.mean(np.abs(result.tau_cmd[mask]) >= limit, axis=0)


def state_norm_max(result) -> dict[str, float]:
    """Largest norm over the run of each ``norm_<name>`` series of the controller's diagnostics."""
    out = {}
    for name, series in result.diagnostics().items():
        if name.startswith("norm_") and len(series):
            out[name[len("norm_"):]] = float(np.max(series))
    return out


def joint_limit_excursions(result) -> tuple[np.ndarray, list[float | None]]:
    """Travel-limit violations per joint, as the arm's ``q_min`` / ``q_max`` promise.

    Returns
    -------
    fraction : (n,)
        Fraction of logged samples with ``q_j`` outside ``[q_min_j, q_max_j]`` (0 without limits).
    first : list of n floats or None
        Time of the first such sample, s; None when the joint never leaves its range.
    """
    lo, hi = _travel(result)
    outside = (result.q < lo) | (result.q > hi)
    fraction = outside.mean(axis=0) if len(result.t) else np.zeros(result.n_dof)
    first = [float(result.t[np.argmax(col)]) if col.any() else None for col in outside.T]
    return fraction, first


def _travel(result) -> tuple[np.ndarray, np.ndarray]:
    n = result.n_dof
    q_min = getattr(result.plant, "q_min", None)
    q_max = getattr(result.plant, "q_max", None)
    lo = np.full(n, -np.inf) if q_min is None else np.asarray(q_min, dtype=float)
    hi = np.full(n, np.inf) if q_max is None else np.asarray(q_max, dtype=float)
    return lo, hi


def logged_samples(window, t_final: float, dt: float, save_every: int = 1) -> int:
    """How many samples a run of ``t_final`` s at step ``dt`` logging every ``save_every``-th
    step (plus the final state) keeps within ``window = (t0, t1)`` s, without running it."""
    n_steps = int(round(t_final / dt))
    last = n_steps // save_every
    h = dt * save_every
    t0, t1 = window
    eps = 1e-9
    k0 = max(0, int(np.ceil(t0 / h - eps)))
    k1 = min(last, int(np.floor(t1 / h + eps)))
    count = max(0, k1 - k0 + 1)
    if n_steps % save_every and t0 - eps * max(1.0, t0) <= t_final <= t1 + eps * max(1.0, t1):
        count += 1
    return count


def clip_window(window, horizon: float) -> tuple[tuple[float, float] | None, bool]:
    """``window`` (s) cut at the horizon, and whether it reached past it."""
    if window is None:
        return None, False
    t0, t1 = float(window[0]), float(window[1])
    if t1 > horizon * (1 + 1e-12):
        return (t0, float(horizon)), True
    return (t0, t1), False


def _clip(name: str, window, horizon: float, warnings: list[str]):
    """``window`` cut at the horizon, with a warning when it reached past it."""
    clipped, cut = clip_window(window, horizon)
    if cut:
        t0, t1 = float(window[0]), float(window[1])
        warnings.append(f"metrics.{name} [{t0:g}, {t1:g}] s reaches past the horizon {horizon:g} s: "
                        f"clipped to [{t0:g}, {min(t1, horizon):g}] s")
    return clipped


def _finite_or_null(value, key: str, warnings: list[str]):
    """``value`` with every NaN or infinity replaced by None, one warning per key."""
    if isinstance(value, dict):
        return {k: _finite_or_null(v, f"{key}.{k}", warnings) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        out = [_finite_or_null(v, key, []) for v in value]
        if any(o is None and v is not None for o, v in zip(out, value)):
            warnings.append(f"{key}: {[_fmt(v) for v in value]} is not finite; written as null")
        return out
    if isinstance(value, float) and not np.isfinite(value):
        warnings.append(f"{key}: {value} is not finite; written as null")
        return None
    return value


def _fmt(v) -> str:
    return "null" if v is None else f"{v:.3g}"


def _joints(values, cond) -> list[int]:
    return [j for j, v in enumerate(values) if v is not None and cond(j, v)]


SATURATION_WARN = 0.05
"""Fraction of the run with the torque at its limit above which a warning is given."""
COMMAND_OVER_LIMIT_WARN = 10.0
"""Peak commanded torque, in multiples of the limit, above which a warning is given."""

FINAL_ERROR_FLOOR_RAD = 1e-3
"""A final tracking error below this norm, rad, is not reported as larger than the initial one
(a run started on the reference has |e(0)| = 0)."""


def run_warnings(result, figures: dict, *, ends=None) -> list[str]:
    """What a reader of a run's figures must not miss, one line each: torque saturated more
    than 5 % of the time, commanded torque above 10x the limit, joint travel exceeded, a final
    tracking error larger than the initial one (and than 1 mrad).

    ``ends``: ``(e_first, e_last, t_last)``, the first and last logged error (n,) rad and the time
    of the last sample, s, when there are at least 2 samples; default from the result's rows.
    """
    warnings = []
    limit = _limit(result)
    sat = figures["saturation_fraction"]
    for j in _joints(sat, lambda j, v: v > SATURATION_WARN):
        warnings.append(f"joint {j + 1}: torque at its {limit[j]:.3g} N m limit {100 * sat[j]:.3g} % of the time")
    cmd = figures["peak_torque_cmd_nm"]
    for j in _joints(cmd, lambda j, v: np.isfinite(limit[j]) and v > COMMAND_OVER_LIMIT_WARN * limit[j]):
        warnings.append(f"joint {j + 1}: commanded torque peaks at {cmd[j]:.3g} N m, {cmd[j] / limit[j]:.3g}x "
                        f"its {limit[j]:.3g} N m limit (the arm received at most {limit[j]:.3g} N m)")
    lo, hi = _travel(result)
    frac, first = figures["q_limit_exceeded_fraction"], figures["q_limit_first_exceed_s"]
    for j in _joints(first, lambda j, v: True):
        warnings.append(f"joint {j + 1}: outside its travel [{lo[j]:.3g}, {hi[j]:.3g}] rad {100 * frac[j]:.3g} % "
                        f"of the time, first at t = {first[j]:.4g} s")
    if ends is None and len(result.t) >= 2:
        ends = (result.error[0], result.error[-1], result.t[-1])
    if ends is not None:
        e0, e1 = (float(np.linalg.norm(e)) for e in ends[:2])
        if e1 > max(e0, FINAL_ERROR_FLOOR_RAD):
            warnings.append(f"final tracking error |e({ends[2]:.4g} s)| = {e1:.3g} rad is larger than the "
                            f"initial |e(0)| = {e0:.3g} rad")
    return warnings


def _limit(result) -> np.ndarray:
    return result.plant.torque_limit() if result.plant is not None else np.full(result.n_dof, np.inf)


def _result_parameters(result, rms_window=None, max_window=None) -> tuple[np.ndarray, tuple[str, ...]]:
    """The parameters ``mp`` of :func:`neuroarm.sim.metric_kernels.metrics_sample` for a result's
    arm and controller over the given windows (already cut at the horizon), and the names of
    its state norms."""
    slices = {} if result.controller is None or result.plant is None else result.controller.norm_slices(result.plant)
    n_xc = int(np.asarray(result.x_stop).size) - 2 * result.n_dof
    ranges = [sl.indices(n_xc)[:2] for sl in slices.values()]
    plant = result.plant
    mp = mk.metric_parameters(result.n_dof, ranges, torque_limit=_limit(result),
                              q_min=getattr(plant, "q_min", None), q_max=getattr(plant, "q_max", None),
                              rms_window=rms_window, max_window=max_window)
    return mp, tuple(slices)


def accumulate(result, rms_window=None, max_window=None) -> mk.AccumulatedMetrics:
    """The running figures of ``result`` over the windows (s, already cut at the horizon): the
    engine's when it accumulated these windows, else one compiled pass over the stored rows."""
    acc = result.accumulated
    if acc is not None and acc.matches(rms_window, max_window):
        return acc
    result.require_rows(f"metrics over rms_window = {rms_window}, max_window = {max_window} "
                        f"(the run accumulated {None if acc is None else acc.rms_window} and "
                        f"{None if acc is None else acc.max_window})")
    mp, names = _result_parameters(result, rms_window, max_window)
    k = len(names)
    norms = result.state_norms
    if k and norms is not None:
        norm_rows, xc = np.column_stack([norms[name] for name in names]), result.xc[:0]
    else:
        norm_rows, xc = np.empty((0, 0)), (result.require_states("the state norms") if k else result.xc)
    out = mk.new_accumulator(mp)
    mk.accumulate_rows(mp, out, result.t, result.q, result.q_ref, result.tau_cmd, result.tau, xc, norm_rows,
                       np.empty(k))
    return mk.AccumulatedMetrics(mp=mp, acc=out, rms_window=rms_window, max_window=max_window, names=names)


def summary(result, *, rms_window=None, max_window=None, t_final=None) -> dict:
    """The metrics.json figures of a run (lists per joint; names carry units).

    Parameters
    ----------
    rms_window, max_window : (t0, t1), optional
        Windows of ``rms_error_rad`` / ``mean_error_rad`` and ``max_error_rad``, s; cut at the
        horizon with a warning when they reach past it.
    t_final : float, optional
        The configured horizon, s; default the time the run reached.

    Returns
    -------
    dict
        JSON-ready: no NaN (a figure that cannot be computed is None, with a warning saying
        why), and ``warnings``, a list of one-line strings (see :func:`run_warnings`).

    Notes
    -----
    The figures come from the running figures the engine accumulated (``result.accumulated``)
    when they are those of these windows, else from one compiled pass over the stored rows
    (:func:`accumulate`); either way they equal the numpy functions of this module over the
    logged samples.  A controller whose ``norm_<name>`` diagnostics are not block norms
    (``norm_diagnostics`` False) has ``state_norm_max`` from its diagnostics.
    """
    warnings: list[str] = []
    horizon = float(result.t_stop if t_final is None else t_final)
    rms_window = _clip("rms_window", rms_window, horizon, warnings)
    max_window = _clip("max_window", max_window, horizon, warnings)
    running = accumulate(result, rms_window, max_window)
    a = mk.unpack(running.mp, running.acc)
    n = result.n_dof
    count = int(a["count"])
    nan = np.full(n, np.nan)

    def lst(v):
        return [float(x) for x in np.asarray(v)]

    def over(total, held):
        return total / held if held else nan

    def windowed(values, window, held, key):
        if window is not None and held < 2:
            why = f" (the run stopped at t = {result.t_stop:.6g} s)" if not result.ok else ""
            warnings.append(f"{key}: null, its window [{window[0]:g}, {window[1]:g}] s holds {held} logged "
                            f"sample{'s' * (held != 1)}{why}")
            return [None] * n
        return lst(values)

    held_rms, held_max = int(a["count_rms"]), int(a["count_max"])
    if not count:
        norm_max = {}
    elif not needs_rows(result.controller):
        norm_max = {name: float(v) for name, v in zip(running.names, a["norm_max"])}
    else:
        norm_max = running.state_norm_max if running.state_norm_max is not None else state_norm_max(result)
    figures = {
        "status": result.status,
        "message": result.message,
        "t_final_s": float(result.t_stop),
        "dt_s": float(result.dt),
        "control_period_s": result.control_period,
        "rms_window_s": None if rms_window is None else list(rms_window),
        "max_window_s": None if max_window is None else list(max_window),
        "rms_error_rad": windowed(np.sqrt(over(a["sum_e2_rms"], held_rms)), rms_window, held_rms, "rms_error_rad"),
        "max_error_rad": windowed(a["max_abs_e"] if held_max else nan, max_window, held_max, "max_error_rad"),
        "mean_error_rad": windowed(over(a["sum_e_rms"], held_rms), rms_window, held_rms, "mean_error_rad"),
        "rms_error_full_rad": lst(np.sqrt(over(a["sum_e2"], count))),
        "ise_rad2s": lst(a["ise"] if count else nan),
        "effort_nm2s": lst(a["effort"] if count else nan),
        "peak_torque_nm": lst(a["peak_tau"] if count else nan),
        "peak_torque_cmd_nm": lst(a["peak_tau_cmd"] if count else nan),
        "saturation_fraction": lst(over(a["n_saturated"], count)),
        "q_limit_exceeded_fraction": lst(a["n_outside"] / count if count else np.zeros(n)),
        "q_limit_first_exceed_s": [float(v) if v >= 0 else None for v in a["first_outside"]],
        "state_norm_max": norm_max,
    }
    figures = {k: _finite_or_null(v, k, warnings) for k, v in figures.items()}
    ends = (a["e_first"], a["e_last"], a["t_last"]) if count >= 2 else None
    figures["warnings"] = warnings + run_warnings(result, figures, ends=ends)
    return figures


def without_rows(result, *, rms_window=None, max_window=None, t_final=None):
    """``result`` with no row kept (``SimResult.without_rows``), carrying the running figures of
    these windows (cut at the horizon as :func:`summary` cuts them), so that :func:`summary`
    gives the figures of the logged run."""
    horizon = float(result.t_stop if t_final is None else t_final)
    rms_window, max_window = clip_window(rms_window, horizon)[0], clip_window(max_window, horizon)[0]
    running = accumulate(result, rms_window, max_window)
    if needs_rows(result.controller) and running.state_norm_max is None:
        running = replace(running, state_norm_max=state_norm_max(result) if len(result.t) else {})
    return replace(result.without_rows(), accumulated=running)


def needs_rows(controller) -> bool:
    """Whether :func:`summary` needs a run's stored rows however it ran: for a controller whose
    ``norm_<name>`` diagnostics are its own (``norm_diagnostics`` False)."""
    return not getattr(type(controller), "norm_diagnostics", True)
