"""The closed-loop integration loop, written once for every controller.

This file is a template.  :mod:`neuroarm.sim.engine` binds the plant kernel, the controller
kernel and the joint count ``N_DOF`` below and either compiles the result with numba (one
cached module per binding; numba's cache cannot keep functions that take other compiled
functions as arguments, so each binding gets its own source file) or runs it as plain Python,
the reference the compiled engine is tested against.  The plant and the control law are
inlined into ``run_single``; the reference and the disturbance are called (see
:mod:`neuroarm._jit`).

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
from neuroarm.references.kernels import reference_eval
from neuroarm.sim.metric_kernels import block_norms, metrics_sample

plant_state_derivative = None  # bound by neuroarm.sim.engine
controller_step = None  # bound by neuroarm.sim.engine
scratch = None  # bound by neuroarm.sim.engine: neuroarm._jit.stack_scratch or heap_scratch
LAW_INLINED = True  # bound by neuroarm.sim.engine: controller_step is inlined into the loop
N_DOF = 2  # bound by neuroarm.sim.engine: the arm's joint count, a compile-time constant
_jit_nrt_free = njit(cache=True, _nrt=False, error_model="numpy")  # as neuroarm._jit.ERROR_MODEL
_jit_parallel = njit(cache=True, parallel=True, error_model="numpy")

# ---- engine body ----

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOUND = 2


@_jit_nrt_free
def work_size(n_params, nx, n, n_norms):
    """Length of the scratch vector ``run_single`` works in: plant parameters, the state, the
    RK4 stage state and four slopes (nx each), the reference (3 n), four torques (n each) and
    the state norms of a sample (n_norms)."""
    return n_params + 6 * nx + 7 * n + n_norms


@_jit_nrt_free
def run_single(pp0, schedule, rp, dp, cp, x0, tau_max, dt, n_steps, save_every, control_every,
               method, bound, t_log, x_log, ref_log, taucmd_log, tau_log, taud_log, norm_log, store, mp, acc,
               x_stop, work):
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
    t_log, x_log, ref_log, taucmd_log, tau_log, taud_log, norm_log : preallocated logs, one row
        every ``save_every`` steps plus the final one (when there is room); ``x_log`` keeps the
        first ``x_log.shape[1]`` state entries (2 n: the arm's, nx: every state), ``norm_log``
        (rows, K) the state norms of ``mp``.
    store : 1 to write the logs, 0 to write none (they may then have no rows).
    mp, acc : metric parameters and running figures (:mod:`neuroarm.sim.metric_kernels`): at
        every logged sample, stored or not, the state norms of ``mp`` (none if it is empty) and,
        unless ``acc`` is empty, ``metrics_sample`` into ``acc``.
    x_stop : (2 n + n_xc,) receives the state at which the run ended (the offending one on divergence).
    work : (work_size(P, nx, n, K),) scratch space; its contents on entry do not matter (unused
        when the engine keeps its scratch vectors on the stack, ``scratch = stack_scratch``).

    Returns
    -------
    status, number of logged rows, steps completed

    Notes
    -----
    The loop and every kernel it calls are compiled as one function without numba's reference
    counting (it allocates nothing on the heap: its scratch vectors are separate arrays on its
    stack, or slices of the caller's ``work``), so the kernels inline into it with no atomic
    counter updates around their array arguments.  The joint count ``N_DOF`` is
    a constant of the generated module, so the loops over the arm's state (``range(na)``) are
    unrolled; the controller's states ``na:`` have a loop of their own.
    """
    n = N_DOF
    na = 2 * n
    nx = x0.shape[0]
    npp = pp0.shape[0]
    # separate vectors (on the stack unless the engine was bound to heap_scratch): see stack_scratch
    pp = scratch(work, 0, npp)
    o = npp
    x = scratch(work, o, nx)
    xt = scratch(work, o + nx, nx)
    k1 = scratch(work, o + 2 * nx, nx)
    k2 = scratch(work, o + 3 * nx, nx)
    k3 = scratch(work, o + 4 * nx, nx)
    k4 = scratch(work, o + 5 * nx, nx)
    o += 6 * nx
    ref = scratch(work, o, 3 * n)
    tau_cmd = scratch(work, o + 3 * n, n)
    tau = scratch(work, o + 4 * n, n)
    taud = scratch(work, o + 5 * n, n)
    tau_net = scratch(work, o + 6 * n, n)
    n_norms = int(mp[1]) if mp.shape[0] > 0 else 0
    accumulate = acc.shape[0] > 0  # the figures online: a run that keeps no rows
    norms = scratch(work, o + 7 * n, n_norms)
    for i in range(npp):
        pp[i] = pp0[i]
    for i in range(nx):
        x[i] = x0[i]
        k1[i] = 0.0
        k2[i] = 0.0
        k3[i] = 0.0
        k4[i] = 0.0
    sampled = control_every > 0
    continuous = not sampled
    n_int = na if sampled else nx  # sampled: the controller state moves by Euler, once a period
    # the controller states through views indexed from 0: numba then drops the negative-index
    # wraparound and LLVM vectorises the loops (range(na, n) kept both, scalar)
    n_c = n_int - na
    xc, xtc, k1c, k2c, k3c, k4c = x[na:], xt[na:], k1[na:], k2[na:], k3[na:], k4[na:]
    next_change = 0
    n_log = 0
    next_sample = 0  # step counters instead of a modulo per step
    next_log = 0
    status = STATUS_OK
    h = dt
    rk4 = method == 0
    k = 0
    # The four RK4 stages are written out: a loop over stages measured 40 % slower.  Each stage
    # evaluates the law (continuous mode), the disturbance and the plant at its own time; stage
    # times are k dt, (k + 1/2) dt and (k + 1) dt exactly, so what stage 4 evaluates at (k + 1) dt
    # is the next step's stage-1 value and is not evaluated twice.
    # k == n_steps is a last pass that evaluates and logs the final state.
    while k <= n_steps:
        t = k * dt
        carried = rk4 and k > 0  # the disturbance (and, continuous, the reference) is already at t
        final = k == n_steps
        while next_change < schedule.shape[0] and schedule[next_change, 0] <= t + 1e-9 * dt:
            pp[int(schedule[next_change, 1])] = schedule[next_change, 2]
            next_change += 1
        sample = continuous or k == next_sample or final
        log = k == next_log or final
        if sample and sampled:
            next_sample += control_every
        if log:
            next_log += save_every
        # stage 1 at (t, x); in sampled mode k1's controller part keeps the rate of the period
        if (sample or log) and not (carried and continuous):
            reference_eval(rp, t, ref)
        if not carried:
            disturbance_eval(dp, t, taud)
        # At every stage, an inlined law and the plant at one state in one block: LLVM computes
        # the sines and cosines of q that both take once (computed torque: 20 sincos calls a
        # continuous step become 12, 13 a sampled step 11).  A called law shares nothing: with
        # LAW_INLINED false, numba prunes the second plant evaluation of each stage.
        if sample:
            controller_step(cp, t, x, ref, tau_cmd, k1)
            for i in range(n):
                tau[i] = min(max(tau_cmd[i], -tau_max[i]), tau_max[i])
                tau_net[i] = tau[i] - taud[i]
            if LAW_INLINED:
                plant_state_derivative(pp, x, tau_net, k1)
        else:
            for i in range(n):
                tau_net[i] = tau[i] - taud[i]
        if not (sample and LAW_INLINED):
            plant_state_derivative(pp, x, tau_net, k1)
        if log:
            if store and final and t_log.shape[0] <= n_log:
                break
            if n_norms > 0:
                block_norms(mp, x, na, norms)
            if accumulate:
                metrics_sample(mp, acc, t, x, ref, tau_cmd, tau, norms)
            if store:
                t_log[n_log] = t
                for i in range(x_log.shape[1]):
                    x_log[n_log, i] = x[i]
                for i in range(3 * n):
                    ref_log[n_log, i] = ref[i]
                for i in range(n):
                    taucmd_log[n_log, i] = tau_cmd[i]
                    tau_log[n_log, i] = tau[i]
                    taud_log[n_log, i] = taud[i]
                for i in range(norm_log.shape[1]):
                    norm_log[n_log, i] = norms[i]
            n_log += 1
        if final:
            break
        if method == 1:
            for i in range(na):
                x[i] += h * k1[i]
            for i in range(n_c):
                xc[i] += h * k1c[i]
        else:
            # stage 2 at t + h/2
            th = (k + 0.5) * dt
            t1 = (k + 1) * dt
            for i in range(na):
                xt[i] = x[i] + 0.5 * h * k1[i]
            for i in range(n_c):
                xtc[i] = xc[i] + 0.5 * h * k1c[i]
            disturbance_eval(dp, th, taud)
            if continuous:  # law and plant in one block, as at stage 1
                reference_eval(rp, th, ref)
                controller_step(cp, th, xt, ref, tau_cmd, k2)
                for i in range(n):
                    tau[i] = min(max(tau_cmd[i], -tau_max[i]), tau_max[i])
                    tau_net[i] = tau[i] - taud[i]
                if LAW_INLINED:
                    plant_state_derivative(pp, xt, tau_net, k2)
            else:
                for i in range(n):
                    tau_net[i] = tau[i] - taud[i]
            if not (continuous and LAW_INLINED):
                plant_state_derivative(pp, xt, tau_net, k2)
            # stage 3 at t + h/2 (the reference and disturbance are those of stage 2)
            for i in range(na):
                xt[i] = x[i] + 0.5 * h * k2[i]
            for i in range(n_c):
                xtc[i] = xc[i] + 0.5 * h * k2c[i]
            if continuous:
                controller_step(cp, th, xt, ref, tau_cmd, k3)
                for i in range(n):
                    tau[i] = min(max(tau_cmd[i], -tau_max[i]), tau_max[i])
                    tau_net[i] = tau[i] - taud[i]
                if LAW_INLINED:
                    plant_state_derivative(pp, xt, tau_net, k3)
            if not (continuous and LAW_INLINED):
                plant_state_derivative(pp, xt, tau_net, k3)
            # stage 4 at t + h
            for i in range(na):
                xt[i] = x[i] + h * k3[i]
            for i in range(n_c):
                xtc[i] = xc[i] + h * k3c[i]
            disturbance_eval(dp, t1, taud)
            if continuous:
                reference_eval(rp, t1, ref)
                controller_step(cp, t1, xt, ref, tau_cmd, k4)
                for i in range(n):
                    tau[i] = min(max(tau_cmd[i], -tau_max[i]), tau_max[i])
                    tau_net[i] = tau[i] - taud[i]
                if LAW_INLINED:
                    plant_state_derivative(pp, xt, tau_net, k4)
            else:
                for i in range(n):
                    tau_net[i] = tau[i] - taud[i]
            if not (continuous and LAW_INLINED):
                plant_state_derivative(pp, xt, tau_net, k4)
            for i in range(na):
                x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            for i in range(n_c):
                xc[i] += (h / 6.0) * (k1c[i] + 2.0 * k2c[i] + 2.0 * k3c[i] + k4c[i])
        if sampled and k + 1 == next_sample:
            period = control_every * dt
            for i in range(nx - na):
                xc[i] += period * k1c[i]
        k += 1
        within = True
        for i in range(na):
            if not abs(x[i]) <= bound:  # NaN fails this test too
                within = False
        for i in range(nx - na):
            if not abs(xc[i]) <= bound:
                within = False
        if not within:
            status = STATUS_BOUND
            for i in range(nx):
                if not math.isfinite(x[i]):
                    status = STATUS_NONFINITE
            break
    for i in range(nx):
        x_stop[i] = x[i]
    return status, n_log, min(k, n_steps)


@_jit_parallel
def run_batch(pp_batch, schedule, rp, dp, cp, x0, tau_max, dt, n_steps, control_every, method, bound,
              x_final, status, steps_done):
    """Run one simulation per row of ``pp_batch`` (B, P) on all cores; final states into ``x_final`` (B, nx)."""
    n = N_DOF
    nx = x0.shape[0]
    n_work = work_size(pp_batch.shape[1], nx, n, 0)
    for b in prange(pp_batch.shape[0]):
        work = np.empty(n_work)
        t_log = np.empty(0)
        x_log = np.empty((0, nx))
        ref_log = np.empty((0, 3 * n))
        u1 = np.empty((0, n))
        u2 = np.empty((0, n))
        u3 = np.empty((0, n))
        norm_log = np.empty((0, 0))
        no_metrics = np.empty(0)
        xs = np.empty(nx)
        st, n_log, kk = run_single(pp_batch[b], schedule, rp, dp, cp, x0, tau_max, dt, n_steps, n_steps + 1,
                                   control_every, method, bound, t_log, x_log, ref_log, u1, u2, u3, norm_log, 0,
                                   no_metrics, no_metrics, xs, work)
        for i in range(nx):
            x_final[b, i] = xs[i]
        status[b] = st
        steps_done[b] = kk
