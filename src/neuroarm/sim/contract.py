"""The kernel contract, checked on a new engine's first run.

A controller kernel ``controller_step(cp, t, x, ref, tau_cmd, dx)`` writes every entry of
``tau_cmd`` (n,) and of its own part ``dx[2n:nx]`` of the state derivative, nothing else, and
reads ``cp``, ``x`` and ``ref`` without changing them.  A plant kernel
``state_derivative(pp, x, tau_net, dx)`` writes ``dx[:2n]`` and nothing else.  Compiled code
does not check array bounds: a kernel writing past its states would overwrite the engine's
other scratch vectors and still report status ``ok``.  So the first run of every new binding
calls the kernels uncompiled, on guarded arrays (sentinel-filled, with room past the end), at
the first states of a short uncompiled run, and compares that run with the compiled engine; a
broken contract is a :class:`KernelContractError` saying what was written where.  The arrays
have their true sizes (kernels may read ``tau_cmd.shape[0]`` as the joint count): a write past
the end raises IndexError in the uncompiled call, which is reported.
"""

from __future__ import annotations

import numpy as np

from neuroarm.errors import ConfigError

_SENTINEL = -3.0e301  # a value no kernel writes by chance
N_STEPS = 4


class KernelContractError(ConfigError):
    """A kernel writes outside its slots, leaves one unwritten, changes an input or returns NaN."""


def _name(kernel) -> str:
    f = getattr(kernel, "py_func", kernel)
    return f"{f.__module__}.{getattr(f, '__qualname__', f.__name__)}"


def _spans(idx) -> str:
    idx = list(idx)
    parts, start = [], None
    for i, k in enumerate(idx):
        if start is None:
            start = k
        if i + 1 == len(idx) or idx[i + 1] != k + 1:
            parts.append(f"{start}" if start == k else f"{start}..{k}")
            start = None
    return ", ".join(parts)


def _check_call(fn, args: tuple, outputs: dict, inputs: dict) -> list[str]:
    """Call ``fn(*args)``; outputs: name -> (array, first slot it owns, end); inputs: name -> array."""
    before = {k: v.copy() for k, v in inputs.items()}
    try:
        fn(*args)
    except Exception as err:  # the uncompiled kernel itself failed: that is the finding
        return [f"raised {type(err).__name__}: {err}"]
    problems = []
    for name, (arr, lo, hi) in outputs.items():
        written = arr != _SENTINEL
        outside = np.flatnonzero(written & ((np.arange(arr.size) < lo) | (np.arange(arr.size) >= hi)))
        if outside.size:
            problems.append(f"wrote {name}[{_spans(outside)}] outside its slots {name}[{lo}:{hi}]")
        unwritten = np.flatnonzero(~written[lo:hi]) + lo
        if unwritten.size:
            problems.append(f"left {name}[{_spans(unwritten)}] unwritten (a stale value from another stage "
                            f"would be used)")
        bad = np.flatnonzero(written[lo:hi] & ~np.isfinite(arr[lo:hi])) + lo
        if bad.size:
            problems.append(f"wrote NaN or infinity into {name}[{_spans(bad)}]")
    for name, arr in inputs.items():
        changed = np.flatnonzero(~((arr == before[name]) | (np.isnan(arr) & np.isnan(before[name]))))
        if changed.size:
            problems.append(f"changed its input {name}[{_spans(changed)}]")
    return problems


def check_kernels(problem, states, times, refs) -> None:
    """Guarded uncompiled calls of the plant and controller kernels at the given states.

    Raises
    ------
    KernelContractError
    """
    from neuroarm.sim.engine import uncompiled

    p = problem
    plant_k, ctrl_k = p.kernels()
    plant_f, ctrl_f = uncompiled(plant_k), uncompiled(ctrl_k)
    n, nx = p.n, p.nx
    layout = f"x = [q ({n}), qd ({n}), controller states ({nx - 2 * n})]"
    for x, t, ref in zip(states, times, refs):
        x = np.ascontiguousarray(x, dtype=np.float64)
        tau = np.full(n, _SENTINEL)
        dx = np.full(nx, _SENTINEL)
        cp, xg, rg = p.cp.copy(), x.copy(), np.ascontiguousarray(ref, dtype=np.float64).copy()
        found = _check_call(ctrl_f, (cp, float(t), xg, rg, tau, dx),
                            {"tau_cmd": (tau, 0, n), "dx": (dx, 2 * n, nx)}, {"cp": cp, "x": xg, "ref": rg})
        if found:
            raise KernelContractError(
                f"controller kernel {_name(ctrl_k)} ({p.label}) broke the kernel contract at t = {t:.6g} s: "
                f"{'; '.join(found)}; a controller writes tau_cmd[0:{n}] and its own states dx[{2 * n}:{nx}] "
                f"only, for the state {layout}")
        tau_net = np.clip(tau, -p.tau_max, p.tau_max)
        dxp = np.full(nx, _SENTINEL)
        pp = p.pp.copy()
        found = _check_call(plant_f, (pp, xg, tau_net, dxp), {"dx": (dxp, 0, 2 * n)},
                            {"pp": pp, "x": xg, "tau_net": tau_net})
        if found:
            raise KernelContractError(
                f"plant kernel {_name(plant_k)} broke the kernel contract at t = {t:.6g} s: {'; '.join(found)}; "
                f"a plant writes dx[0:{2 * n}] = [qd, qdd] only, for the state {layout}")


def check_first_run(problem, compiled) -> None:
    """The contract check of a new engine: guarded kernel calls along a short uncompiled run, and
    that run against the compiled engine's.

    Raises
    ------
    KernelContractError
    """
    from neuroarm.references.kernels import reference_eval
    from neuroarm.sim import engine as eng_mod
    from neuroarm.sim.simulate import METHODS

    p = problem
    steps = min(N_STEPS, p.n_steps)
    python = eng_mod.python_engine(*p.kernels(), p.n, p.label, deep=True)
    logs = {}
    for name, eng in (("python", python), ("compiled", compiled)):
        m = steps + 2
        out = dict(t=np.zeros(m), x=np.zeros((m, p.nx)), ref=np.zeros((m, 3 * p.n)), tau_cmd=np.zeros((m, p.n)),
                   tau=np.zeros((m, p.n)), tau_d=np.zeros((m, p.n)))
        x_stop = np.empty(p.nx)
        work = np.empty(eng.work_size(p.pp.size, p.nx, p.n, 0))
        if name == "python":
            ref0 = np.empty(3 * p.n)
            eng_mod.uncompiled(reference_eval)(p.rp, 0.0, ref0)
            check_kernels(p, [p.x0], [0.0], [ref0])
        try:
            status, n_log, _ = eng.run_single(p.pp, p.schedule, p.rp, p.dp, p.cp, p.x0, p.tau_max, p.dt, steps, 1,
                                              p.control_every, METHODS.get(p.method, 0), p.bound,
                                              out["t"], out["x"], out["ref"], out["tau_cmd"], out["tau"],
                                              out["tau_d"], np.zeros((m, 0)), 1, np.zeros(0), np.zeros(0),
                                              x_stop, work)
        except Exception as err:
            raise KernelContractError(f"the uncompiled engine failed on the first {steps} steps of {p.label}: "
                                      f"{type(err).__name__}: {err}") from None
        logs[name] = {k: v[:n_log] for k, v in out.items()}
        if name == "python":
            check_kernels(p, logs[name]["x"], logs[name]["t"], logs[name]["ref"])
    a, b = logs["python"], logs["compiled"]
    for key in ("x", "tau_cmd"):
        if a[key].shape != b[key].shape:
            raise KernelContractError(f"the compiled engine of {p.label} logged {len(b[key])} samples of the first "
                                      f"{steps} steps, the uncompiled {len(a[key])}")
        scale = 1.0 + np.abs(a[key])
        diff = np.abs(a[key] - b[key]) / scale
        if not np.all(np.isfinite(diff)) or diff.max(initial=0.0) > 1e-9:
            k, i = np.unravel_index(int(np.nanargmax(np.where(np.isfinite(diff), diff, np.inf))), diff.shape)
            raise KernelContractError(
                f"the compiled engine of {p.label} disagrees with its uncompiled kernels at t = {a['t'][k]:.6g} s: "
                f"{key}[{i}] = {b[key][k, i]!r} compiled, {a[key][k, i]!r} uncompiled (a kernel reads or "
                f"writes past its arrays, or depends on something the compiled code does not see)")
