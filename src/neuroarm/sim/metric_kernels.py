"""The figures of ``metrics.json`` accumulated one logged sample at a time, in compiled code.

The engine loop calls :func:`metrics_sample` at every sample it logs, whether or not it stores
the rows; :func:`neuroarm.metrics.summary` runs the same function over stored rows
(:func:`accumulate_rows`) when a result carries no running figures for the windows asked.
The definitions are those of the numpy functions of :mod:`neuroarm.metrics` (same windows
with the same tolerance, sums in sample order, the trapezoid rule over consecutive samples),
which the tests hold them to.

Two flat float64 vectors, each a head of scalars, one row per joint and one row per state norm:

``mp`` (metric parameters, :func:`metric_parameters`)
    ``n, K``, the bounds ``[lo, hi]`` of the RMS window and of the max window (tolerance
    included: a sample counts when ``lo <= t <= hi``); per joint the torque limit and the travel
    ``[q_min, q_max]``; per norm the range ``[start, stop)`` of controller states it covers.
``acc`` (running figures, :func:`new_accumulator`)
    Sample counts (all, in each window), the time of the last sample; per joint the first and
    last error (the trapezoid's previous sample and the warning "final error larger than
    initial"), the last applied torque, sums of e^2 and e over the RMS window, max |e| over
    the max window, the sum of e^2 over the run, the integrals of e^2 and tau^2, the peak
    applied and commanded torque, the count of samples at the limit and outside the travel,
    and the time of the first sample outside (-1: none); per norm its largest value.

A state norm is the Euclidean norm of a range of the controller states, its squares summed
pairwise in the order numpy's ``np.linalg.norm(xc[:, start:stop], axis=1)`` sums them, so the
logged norms equal numpy's bit for bit (with numpy 2.x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from neuroarm.layout import Layout

_jit = njit(cache=True, _nrt=False)

MP_HEAD = Layout(n=(), n_norms=(), rms_lo=(), rms_hi=(), max_lo=(), max_hi=())
MP_JOINT = Layout(limit=(), q_min=(), q_max=())
MP_NORM = Layout(start=(), stop=())
_MP_N, _MP_K, _RMS_LO, _RMS_HI, _MAX_LO, _MAX_HI = MP_HEAD.offsets(*MP_HEAD.names)
_LIMIT, _Q_MIN, _Q_MAX = MP_JOINT.offsets(*MP_JOINT.names)
_START, _STOP = MP_NORM.offsets(*MP_NORM.names)
_MPH, _MPJ, _MPN = MP_HEAD.size, MP_JOINT.size, MP_NORM.size

ACC_HEAD = Layout(count=(), count_rms=(), count_max=(), t_last=())
ACC_JOINT = Layout(e_first=(), e_last=(), tau_last=(), sum_e2_rms=(), sum_e_rms=(), max_abs_e=(), sum_e2=(),
                   ise=(), effort=(), peak_tau=(), peak_tau_cmd=(), n_saturated=(), n_outside=(),
                   first_outside=())
(_COUNT, _COUNT_RMS, _COUNT_MAX, _T_LAST) = ACC_HEAD.offsets(*ACC_HEAD.names)
(_E_FIRST, _E_LAST, _TAU_LAST, _SUM_E2_RMS, _SUM_E_RMS, _MAX_ABS_E, _SUM_E2, _ISE, _EFFORT, _PEAK_TAU,
 _PEAK_CMD, _N_SAT, _N_OUT, _FIRST_OUT) = ACC_JOINT.offsets(*ACC_JOINT.names)
_ACH, _ACJ = ACC_HEAD.size, ACC_JOINT.size

PAIRWISE_BLOCK = 128
"""numpy's pairwise summation block: below it, eight running sums; above it, halves."""


@dataclass(frozen=True)
class AccumulatedMetrics:
    """The running figures of a run: ``acc`` for the parameters ``mp``, over ``rms_window`` and
    ``max_window`` (s, already cut at the horizon; None: the whole run), with the names of the
    state norms of ``mp`` in order; ``state_norm_max``, for a controller with norms of its own
    (``norm_diagnostics`` False), its figure from the rows before they were dropped."""

    mp: np.ndarray
    acc: np.ndarray
    rms_window: tuple[float, float] | None
    max_window: tuple[float, float] | None
    names: tuple[str, ...]
    state_norm_max: dict | None = None

    def matches(self, rms_window, max_window) -> bool:
        """Whether these figures are those of the windows asked (compared exactly)."""
        return _same(self.rms_window, rms_window) and _same(self.max_window, max_window)


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return float(a[0]) == float(b[0]) and float(a[1]) == float(b[1])


def window_bounds(window) -> tuple[float, float]:
    """``(lo, hi)`` with ``lo <= t <= hi`` exactly the samples :meth:`SimResult.window` keeps
    for ``window = (t0, t1)`` s (None: the whole run)."""
    t0, t1 = (0.0, np.inf) if window is None else (float(window[0]), float(window[1]))
    eps = 1e-9 * max(1.0, abs(t1) if np.isfinite(t1) else 1.0)
    return t0 - eps, t1 + eps


def metric_parameters(n: int, norm_ranges, *, torque_limit, q_min=None, q_max=None, rms_window=None,
                      max_window=None) -> np.ndarray:
    """The vector ``mp`` of :func:`metrics_sample`.

    Parameters
    ----------
    n : int
        Joint count.
    norm_ranges : sequence of (start, stop)
        Controller-state ranges whose Euclidean norms are taken (indices into ``xc``).
    torque_limit, q_min, q_max : (n,) array_like
        N m and rad; None for ``q_min`` / ``q_max``: no travel limit.
    rms_window, max_window : (t0, t1), optional
        Windows (s) of the RMS / mean and of the max error, already cut at the horizon; None:
        the whole run.
    """
    ranges = np.asarray(list(norm_ranges), dtype=np.float64).reshape(-1, 2)
    head = MP_HEAD.pack(n=n, n_norms=len(ranges), rms_lo=window_bounds(rms_window)[0],
                        rms_hi=window_bounds(rms_window)[1], max_lo=window_bounds(max_window)[0],
                        max_hi=window_bounds(max_window)[1])
    joints = np.empty((n, _MPJ))
    joints[:, _LIMIT] = np.broadcast_to(np.asarray(torque_limit, dtype=np.float64), (n,))
    joints[:, _Q_MIN] = -np.inf if q_min is None else np.broadcast_to(np.asarray(q_min, dtype=np.float64), (n,))
    joints[:, _Q_MAX] = np.inf if q_max is None else np.broadcast_to(np.asarray(q_max, dtype=np.float64), (n,))
    return np.concatenate([head, joints.ravel(), ranges.ravel()])


def accumulator_size(n: int, n_norms: int) -> int:
    return _ACH + n * _ACJ + n_norms


def new_accumulator(mp: np.ndarray) -> np.ndarray:
    """A fresh ``acc`` for the parameters ``mp``: no sample yet."""
    n, k = int(mp[_MP_N]), int(mp[_MP_K])
    acc = np.zeros(accumulator_size(n, k))
    acc[_ACH + _FIRST_OUT:_ACH + n * _ACJ:_ACJ] = -1.0
    return acc


@_jit
def _leaf_sum_squares(a, lo, n):
    """``sum(a[lo:lo + n] ** 2)`` for ``n <= PAIRWISE_BLOCK`` in numpy's order: eight running
    sums, then the rest in turn (``pairwise_sum`` of numpy's loops)."""
    b = a[lo:lo + n]  # a view, and indices from range(): no negative-index arithmetic per load
    if n < 8:
        s = 0.0
        for i in range(n):
            s += b[i] * b[i]
        return s
    r0 = b[0] * b[0]
    r1 = b[1] * b[1]
    r2 = b[2] * b[2]
    r3 = b[3] * b[3]
    r4 = b[4] * b[4]
    r5 = b[5] * b[5]
    r6 = b[6] * b[6]
    r7 = b[7] * b[7]
    end = n - n % 8
    for i in range(8, end, 8):
        r0 += b[i] * b[i]
        r1 += b[i + 1] * b[i + 1]
        r2 += b[i + 2] * b[i + 2]
        r3 += b[i + 3] * b[i + 3]
        r4 += b[i + 4] * b[i + 4]
        r5 += b[i + 5] * b[i + 5]
        r6 += b[i + 6] * b[i + 6]
        r7 += b[i + 7] * b[i + 7]
    s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(end, n):
        s += b[i] * b[i]
    return s


@njit(_nrt=False)  # not cached: numba cannot link a cached recursive function into a new caller
def _pairwise_sum_squares(a, lo, n):
    """``sum(a[lo:lo + n] ** 2)`` in numpy's pairwise order: halves (rounded to multiples of
    8) until a part fits in a block."""
    if n <= PAIRWISE_BLOCK:
        return _leaf_sum_squares(a, lo, n)
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum_squares(a, lo, n2) + _pairwise_sum_squares(a, lo + n2, n - n2)


@_jit
def _sum_squares(a, lo, n):
    """``sum(a[lo:lo + n] ** 2)`` in numpy's pairwise order; the first split is written out, so
    that a state block of up to about 2 blocks (a CMAC's 162 weights) takes no recursive call."""
    if n <= PAIRWISE_BLOCK:
        return _leaf_sum_squares(a, lo, n)
    n2 = n // 2
    n2 -= n2 % 8
    m = n - n2
    left = _leaf_sum_squares(a, lo, n2) if n2 <= PAIRWISE_BLOCK else _pairwise_sum_squares(a, lo, n2)
    right = _leaf_sum_squares(a, lo + n2, m) if m <= PAIRWISE_BLOCK else _pairwise_sum_squares(a, lo + n2, m)
    return left + right


@_jit
def block_norms(mp, xc, base, norms):
    """The state norms of one sample into ``norms`` (K,): Euclidean norms of
    ``xc[base + start : base + stop]`` for each norm row of ``mp`` (``base = 2 n`` when ``xc``
    is the whole closed-loop state ``x``)."""
    n = int(mp[_MP_N])
    o = _MPH + n * _MPJ
    for b in range(int(mp[_MP_K])):
        start = int(mp[o + b * _MPN + _START])
        stop = int(mp[o + b * _MPN + _STOP])
        norms[b] = math.sqrt(_sum_squares(xc, base + start, stop - start))


@njit(cache=True, _nrt=False, inline="always")
def _max_into(acc, i, v):
    """``acc[i] = max(acc[i], v)``, NaN sticking as in ``np.max``."""
    m = acc[i]
    if m == m and (v != v or v > m):
        acc[i] = v


@_jit
def metrics_sample(mp, acc, t, q, q_ref, tau_cmd, tau, norms):
    """Add one logged sample to the running figures ``acc``.

    Parameters
    ----------
    mp : metric parameters (:func:`metric_parameters`).
    acc : running figures, updated in place (:func:`new_accumulator`).
    t : sample time, s.
    q, q_ref : (>= n,) joint angles and their reference, rad (only the first n entries are read:
        the loop passes the whole state and the whole reference).
    tau_cmd, tau : (n,) commanded and applied torque, N m.
    norms : (K,) the sample's state norms (:func:`block_norms`).
    """
    n = int(mp[_MP_N])
    first = acc[_COUNT] == 0.0
    in_rms = t >= mp[_RMS_LO] and t <= mp[_RMS_HI]
    in_max = t >= mp[_MAX_LO] and t <= mp[_MAX_HI]
    d = t - acc[_T_LAST]
    for j in range(n):
        a = _ACH + j * _ACJ
        p = _MPH + j * _MPJ
        e = q_ref[j] - q[j]
        e2 = e * e
        u = tau[j]
        u2 = u * u
        if in_rms:
            acc[a + _SUM_E2_RMS] += e2
            acc[a + _SUM_E_RMS] += e
        if in_max:
            _max_into(acc, a + _MAX_ABS_E, abs(e))
        acc[a + _SUM_E2] += e2
        if first:
            acc[a + _E_FIRST] = e
        else:  # numpy's trapezoid: d * (y[1:] + y[:-1]) / 2.0, summed in order
            ep = acc[a + _E_LAST]
            up = acc[a + _TAU_LAST]
            acc[a + _ISE] += d * (e2 + ep * ep) / 2.0
            acc[a + _EFFORT] += d * (u2 + up * up) / 2.0
        acc[a + _E_LAST] = e
        acc[a + _TAU_LAST] = u
        _max_into(acc, a + _PEAK_TAU, abs(u))
        _max_into(acc, a + _PEAK_CMD, abs(tau_cmd[j]))
        if abs(tau_cmd[j]) >= mp[p + _LIMIT]:
            acc[a + _N_SAT] += 1.0
        if q[j] < mp[p + _Q_MIN] or q[j] > mp[p + _Q_MAX]:
            acc[a + _N_OUT] += 1.0
            if acc[a + _FIRST_OUT] < 0.0:
                acc[a + _FIRST_OUT] = t
    o = _ACH + n * _ACJ
    for b in range(int(mp[_MP_K])):
        _max_into(acc, o + b, norms[b])
    acc[_COUNT] += 1.0
    if in_rms:
        acc[_COUNT_RMS] += 1.0
    if in_max:
        acc[_COUNT_MAX] += 1.0
    acc[_T_LAST] = t


@_jit
def accumulate_rows(mp, acc, t, q, q_ref, tau_cmd, tau, xc, norm_rows, norms):
    """:func:`metrics_sample` over stored rows, in order: ``t`` (N,), ``q``, ``q_ref``,
    ``tau_cmd``, ``tau`` (N, n); the state norms from ``norm_rows`` (N, K) when it has K
    columns, else from the states ``xc`` (N, n_xc) through :func:`block_norms`; ``norms`` (K,)
    is scratch space."""
    k = int(mp[_MP_K])
    from_rows = norm_rows.shape[1] == k
    for i in range(t.shape[0]):
        if from_rows:
            for b in range(k):
                norms[b] = norm_rows[i, b]
        else:
            block_norms(mp, xc[i], 0, norms)
        metrics_sample(mp, acc, t[i], q[i], q_ref[i], tau_cmd[i], tau[i], norms)


def unpack(mp: np.ndarray, acc: np.ndarray) -> dict:
    """The running figures by name: the head's scalars (``count``, ``count_rms``, ``count_max``,
    ``t_last``), each joint field as an (n,) array, and ``norm_max`` (K,)."""
    n = int(mp[_MP_N])
    out = ACC_HEAD.unpack(acc[:_ACH])
    out.update(ACC_JOINT.unpack(acc[_ACH:_ACH + n * _ACJ].reshape(n, _ACJ)))
    out["norm_max"] = acc[_ACH + n * _ACJ:]
    return out
