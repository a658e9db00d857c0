"""The closed-loop integration loop, written once for every controller.

This file is a template.  :mod:`neuroarm.sim.engine` binds the four kernel names below to a
plant, a controller, the reference and the disturbance, and either compiles the result with
numba (one cached module per controller kind; numba's cache cannot keep functions that take
other compiled functions as arguments, so each binding gets its own source file) or runs it
as plain Python, the reference the compiled engine is tested against.

State layout: ``x = [q (n), qd (n), xc (n_xc)]``.  Kernel signatures::

    plant_state_derivative(pp, x, tau_net, dx)     # writes dx[:2n] = [qd, M^-1 (tau_net - C qd - g - F)]
    controller_step(cp, t, x, ref, tau_cmd, dx)    # control law; writes the controller part dx[2n:]
    reference_eval(rp, t, ref)                               # ref = [q_d, qd_d, qdd_d]
    disturbance_eval(dp, t, tau_d)                           # load torque tau_d(t)

Status codes: 0 ok, 1 a state became NaN or infinite, 2 a state exceeded the bound.
"""

import math

import numpy as np
from numba import njit, prange

from neuroarm.disturbances import disturbance_eval
from neuroarm.plants.kernels import state_derivative as plant_state_derivative
from neuroarm.references.kernels import reference_eval

controller_step = None  # bound by neuroarm.sim.engine
_jit = njit(cache=True)
_jit_parallel = njit(cache=True, parallel=True)

# ---- engine body ----

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOUND = 2


@_jit
def run_single(pp0, schedule, rp, dp, cp, x0, tau_max, n, dt, n_steps, save_every, control_every,
               method, bound, t_log, x_log, ref_log, taucmd_log, tau_log, taud_log, x_stop):
    """Integrate ``n_steps`` fixed steps of ``dt`` s from ``x0``.

    Parameters
    ----------
    pp0 : (P,) plant parameters; a copy is changed by ``schedule`` rows (t, index, value) at the
        first step starting at or after t.
    rp, dp, cp : reference, disturbance (rows) and controller parameters.
    x0 : (2 n + n_xc,) initial state.
    tau_max : (n,) torque limits, N m (inf: none).
    control_every : 0 for continuous control (controller at every integrator stage); m >= 1 for
        sampled control with period m dt: torque held, controller state advanced by Euler.
    method : 0 classical RK4, 1 explicit Euler.
    bound : largest allowed |x_i|; beyond it the run stops with status 2.
    t_log, x_log, ref_log, taucmd_log, tau_log, taud_log : preallocated logs, one row every
        ``save_every`` steps plus the final one (when there is room).
    x_stop : (2 n + n_xc,) receives the state at which the run ended (the offending one on divergence).

    Returns
    -------
    status, number of logged rows, steps completed

    Notes
    -----
    The kernels are called directly from this one function, never through helpers that pass
    arrays on (see :mod:`neuroarm._jit`).
    """
    nx = x0.shape[0]
    n_stages = 4 if method == 0 else 1
    pp = pp0.copy()
    x = x0.copy()
    xt = np.empty(nx)
    dx = np.zeros(nx)
    ks = np.empty((4, nx))
    ref = np.empty(3 * n)
    tau_cmd = np.empty(n)
    tau = np.empty(n)
    taud = np.empty(n)
    tau_net = np.empty(n)
    xc_rate = np.zeros(nx)  # sampled mode: the controller's state derivative at the last sample
    sampled = control_every > 0
    next_change = 0
    n_log = 0
    status = STATUS_OK
    h = dt
    k = 0
    # k == n_steps is a last pass that only evaluates and logs the final state, so that every
    # kernel has a single call site (each call site inlines the kernel's whole body).
    while k <= n_steps:
        t = k * dt
        final = k == n_steps
        while next_change < schedule.shape[0] and schedule[next_change, 0] <= t + 1e-9 * dt:
            pp[int(schedule[next_change, 1])] = schedule[next_change, 2]
            next_change += 1
        sample = (not sampled) or k % control_every == 0 or final
        log = k % save_every == 0 or final
        for stage in range(n_stages):
            if stage == 0:
                ts = t
                for i in range(nx):
                    xt[i] = x[i]
            elif stage == 3:
                ts = t + h
                for i in range(nx):
                    xt[i] = x[i] + h * ks[2, i]
            else:
                ts = t + 0.5 * h
                for i in range(nx):
                    xt[i] = x[i] + 0.5 * h * ks[stage - 1, i]
            if not sampled or stage == 0:
                if not sampled or sample or log:
                    reference_eval(rp, ts, ref)
                if sample:
                    controller_step(cp, ts, xt, ref, tau_cmd, dx)
                    for i in range(n):
                        tau[i] = min(max(tau_cmd[i], -tau_max[i]), tau_max[i])
                    if sampled:
                        for i in range(2 * n, nx):
                            xc_rate[i] = dx[i]
            disturbance_eval(dp, ts, taud)
            if stage == 0 and log:
                if final and t_log.shape[0] <= n_log:
                    break
                t_log[n_log] = t
                for i in range(nx):
                    x_log[n_log, i] = x[i]
                for i in range(3 * n):
                    ref_log[n_log, i] = ref[i]
                for i in range(n):
                    taucmd_log[n_log, i] = tau_cmd[i]
                    tau_log[n_log, i] = tau[i]
                    taud_log[n_log, i] = taud[i]
                n_log += 1
            if final:
                break
            for i in range(n):
                tau_net[i] = tau[i] - taud[i]
            plant_state_derivative(pp, xt, tau_net, dx)
            for i in range(nx):
                ks[stage, i] = dx[i]
        if final:
            break
        n_int = 2 * n if sampled else nx
        if n_stages == 1:
            for i in range(n_int):
                x[i] += h * ks[0, i]
        else:
            for i in range(n_int):
                x[i] += (h / 6.0) * (ks[0, i] + 2.0 * ks[1, i] + 2.0 * ks[2, i] + ks[3, i])
        if sampled and (k + 1) % control_every == 0:
            period = control_every * dt
            for i in range(2 * n, nx):
                x[i] += period * xc_rate[i]
        k += 1
        for i in range(nx):
            v = x[i]
            if not math.isfinite(v):
                status = STATUS_NONFINITE
            elif abs(v) > bound:
                status = STATUS_BOUND
        if status != STATUS_OK:
            break
    for i in range(nx):
        x_stop[i] = x[i]
    return status, n_log, min(k, n_steps)


@_jit_parallel
def run_batch(pp_batch, schedule, rp, dp, cp, x0, tau_max, n, dt, n_steps, control_every, method, bound,
              x_final, status, steps_done):
    """Run one simulation per row of ``pp_batch`` (B, P) on all cores; final states into ``x_final`` (B, nx)."""
    nx = x0.shape[0]
    for b in prange(pp_batch.shape[0]):
        t_log = np.empty(1)
        x_log = np.empty((1, nx))
        ref_log = np.empty((1, 3 * n))
        u1 = np.empty((1, n))
        u2 = np.empty((1, n))
        u3 = np.empty((1, n))
        xs = np.empty(nx)
        st, n_log, kk = run_single(pp_batch[b], schedule, rp, dp, cp, x0, tau_max, n, dt, n_steps, n_steps + 1,
                                   control_every, method, bound, t_log, x_log, ref_log, u1, u2, u3, xs)
        for i in range(nx):
            x_final[b, i] = xs[i]
        status[b] = st
        steps_done[b] = kk
