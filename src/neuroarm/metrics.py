"""Scalar figures of merit of a run: tracking error, effort, saturation, state norms.

All functions take a :class:`~neuroarm.sim.SimResult`; windows are ``(t0, t1)`` in s, inclusive.
Integrals use the trapezoidal rule over the logged samples.
"""

from __future__ import annotations

import numpy as np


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
    """Largest norm over the run of each named controller-state block (``norm_<block>`` series)."""
    out = {}
    for name, series in result.diagnostics().items():
        if name.startswith("norm_") and len(series):
            out[name[len("norm_"):]] = float(np.max(series))
    return out


def summary(result, *, rms_window=None, max_window=None) -> dict:
    """The metrics.json figures of a run (lists per joint; names carry units)."""

    def lst(a):
        return [float(v) for v in np.asarray(a)]

    return {
        "status": result.status,
        "message": result.message,
        "t_final_s": float(result.t_stop),
        "dt_s": float(result.dt),
        "control_period_s": result.control_period,
        "rms_window_s": None if rms_window is None else list(rms_window),
        "max_window_s": None if max_window is None else list(max_window),
        "rms_error_rad": lst(rms_error(result, rms_window)),
        "max_error_rad": lst(max_error(result, max_window)),
        "mean_error_rad": lst(mean_error(result, rms_window)),
        "rms_error_full_rad": lst(rms_error(result)),
        "ise_rad2s": lst(integrated_squared_error(result)),
        "effort_nm2s": lst(effort(result)),
        "peak_torque_nm": lst(peak_torque(result)),
        "peak_torque_cmd_nm": lst(peak_torque(result, commanded=True)),
        "saturation_fraction": lst(saturation_fraction(result)),
        "state_norm_max": state_norm_max(result),
    }
