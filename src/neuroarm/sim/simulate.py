"""The one entry point: ``simulate(plant, controller, reference, *, t_final, dt, ...)``."""

from __future__ import annotations

import sys
import time
from typing import Literal, Sequence

import numpy as np

from neuroarm._jit import STACK_SCRATCH_MAX
from neuroarm.disturbances import TERM_WIDTH, disturbance_parameters, schedule_parameters
from neuroarm.errors import ConfigError
from neuroarm.sim import engine, loop
from neuroarm.sim import metric_kernels as mk
from neuroarm.sim.result import SimResult

METHODS = {"rk4": 0, "euler": 1}
LOG_STATES = ("norms", "all")
STIFF_METHODS = ("lsoda", "radau", "bdf")  # scipy reference integrators, see neuroarm.sim.stiff


def _steps(value: float, dt: float, name: str) -> int:
    n = int(round(value / dt))
    if n < 1 or abs(n * dt - value) > 1e-9 * max(1.0, abs(value)):
        raise ConfigError(f"{name} = {value} s must be a positive whole multiple of dt = {dt} s")
    return n


def _number(value, name: str):
    """``value`` as a float; :class:`ConfigError` for text, booleans, None or sequences."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{name} must be a number; got {value!r}")
    return float(value)


def _joint_vector(value, name: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a sequence of numbers, one per joint; got {value!r}") from None


_PACKED: dict[str, tuple] = {}


def _frozen(obj) -> bool:
    config = getattr(obj, "model_config", None)
    return isinstance(config, dict) and bool(config.get("frozen"))


def _packed(kind: str, pack, *objs) -> np.ndarray:
    """``pack()``, or a copy of what it returned the last time for the same objects ``objs``.

    Packing the components' parameter vectors takes 0.1 ms in a loop of prepares (0.3 ms when
    the run before has evicted the interpreter from the caches), a tenth of the speed workload's
    whole run; runs of the same objects pack them once.  Frozen models only (every component of
    the package and its subclasses): their fields cannot change, and what they pack is taken as
    a function of their fields.  One entry per ``kind``: new objects (a sweep's) replace it.
    """
    if not all(_frozen(o) for o in objs):
        return pack()
    last = _PACKED.get(kind)
    if last is not None and len(last[0]) == len(objs) and all(a is b for a, b in zip(last[0], objs)):
        return last[1].copy()
    value = pack()
    _PACKED[kind] = (objs, value)
    return value.copy()


class Problem:
    """Everything ``simulate`` hands the compiled loop, validated and packed once.

    Built by :func:`prepare`; :func:`simulate` and :func:`simulate_batch` run it.
    """

    def __init__(self, plant, controller, reference, *, t_final, dt, q0, qd0, xc0, method, control_period,
                 save_every, disturbance, changes, bound, engine_kind, metric_windows=None, log_states=None,
                 keep_logs=True):
        t_final, dt, bound = _number(t_final, "sim.t_final"), _number(dt, "sim.dt"), _number(bound, "sim.bound")
        if control_period is not None:
            control_period = _number(control_period, "sim.control_period")
        _number(save_every, "sim.save_every")
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigError(f"sim.dt must be > 0 s; got {dt}")
        if not (np.isfinite(t_final) and t_final > 0):
            raise ConfigError(f"sim.t_final must be > 0 s; got {t_final}")
        if method not in METHODS and method not in STIFF_METHODS:
            raise ConfigError(f"sim.method must be one of {', '.join((*METHODS, *STIFF_METHODS))}; got {method!r}")
        if engine_kind not in ("compiled", "python"):
            raise ConfigError(f"engine must be 'compiled' or 'python'; got {engine_kind!r}")
        if int(save_every) != save_every or save_every < 1:
            raise ConfigError(f"sim.save_every must be a whole number >= 1; got {save_every}")
        if not (bound > 0):
            raise ConfigError(f"sim.bound must be > 0; got {bound}")
        if type(controller).kernel is None:
            raise ConfigError(f"controller {type(controller).__name__} has no compiled kernel")
        if getattr(type(plant), "kernel", None) is None:
            raise ConfigError(f"plant {type(plant).__name__} has no kernel (class attribute 'kernel', "
                              "its state_derivative(pp, x, tau_net, dx))")
        self.plant, self.controller, self.reference = plant, controller, reference
        self.n = n = plant.n_dof
        self.dt = float(dt)
        self.n_steps = _steps(t_final, dt, "sim.t_final")
        self.control_every = 0 if control_period is None else _steps(control_period, dt, "sim.control_period")
        self.control_period = None if control_period is None else float(control_period)
        self.method = method
        self.save_every = int(save_every)
        self.bound = float(bound)
        self.engine_kind = engine_kind

        self.pp = _packed("plant", plant.parameters, plant)
        self.rp = _packed("reference", lambda: reference.parameters(plant), reference, plant)
        try:
            self.cp = _packed("controller", lambda: np.ascontiguousarray(controller.parameters(plant),
                                                                         dtype=np.float64), controller, plant)
        except ConfigError:
            raise
        except (ValueError, TypeError, AttributeError, IndexError) as err:  # a law written for another arm
            raise ConfigError(f"controller {getattr(controller, 'type', type(controller).__name__)!r} cannot drive "
                              f"this {getattr(plant, 'type', type(plant).__name__)} arm ({plant.n_dof} joints): "
                              f"{type(err).__name__}: {err}") from None
        terms = tuple(disturbance)
        self.dp = (_packed("disturbance", lambda: disturbance_parameters(list(terms), n), plant, *terms) if terms
                   else np.zeros((0, TERM_WIDTH)))
        self.schedule = schedule_parameters(list(changes), plant) if changes else np.zeros((0, 3))
        self.tau_max = _packed("torque limit", plant.torque_limit, plant)

        q0 = (_packed("start", lambda: reference.evaluate(0.0, plant)[0][0], reference, plant) if q0 is None
              else _joint_vector(q0, "sim.q0"))
        qd0 = np.zeros(n) if qd0 is None else _joint_vector(qd0, "sim.qd0")
        for name, v in (("sim.q0", q0), ("sim.qd0", qd0)):
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ConfigError(f"{name} must be {n} finite numbers; got {v.tolist()}")
        n_xc = controller.n_states(plant)
        xc = controller.initial_state(plant, q0, qd0) if xc0 is None else np.asarray(xc0, dtype=float)
        if xc.shape != (n_xc,):
            raise ConfigError(f"controller initial state must have {n_xc} entries; got shape {xc.shape}")
        self.x0 = np.concatenate([q0, qd0, xc]).astype(np.float64)
        self.nx = self.x0.size
        self._metric_setup(metric_windows, log_states, keep_logs, float(t_final))

    def _metric_setup(self, metric_windows, log_states, keep_logs, horizon) -> None:
        """What the engine logs and the windows of the metrics it accumulates (cut at the horizon
        as :func:`neuroarm.metrics.summary` cuts them)."""
        from neuroarm.metrics import clip_window

        if log_states is None:
            log_states = self.controller.default_log_states()
        if log_states not in LOG_STATES:
            raise ConfigError(f"sim.log_states must be one of {', '.join(LOG_STATES)}; got {log_states!r}")
        self.log_states = log_states
        self.keep_logs = bool(keep_logs)
        # the figures accumulated in the loop when the caller named their windows or keeps no rows
        self.accumulate_online = metric_windows is not None or not self.keep_logs
        windows = dict(metric_windows or {})
        unknown = sorted(set(windows) - {"rms_window", "max_window"})
        if unknown:
            raise ConfigError(f"metric_windows: unknown window {unknown[0]!r}; the windows are rms_window and "
                              "max_window")
        self.metric_windows = {}
        for name in ("rms_window", "max_window"):
            w = windows.get(name)
            if w is not None:
                if not isinstance(w, (list, tuple, np.ndarray)) or len(w) != 2:
                    raise ConfigError(f"metrics.{name} must be [t0, t1] in s; got {w!r}")
                w = (_number(w[0], f"metrics.{name}"), _number(w[1], f"metrics.{name}"))
            self.metric_windows[name] = clip_window(w, horizon)[0]
        slices = self.controller.norm_slices(self.plant)
        n_xc = self.nx - 2 * self.n
        self.norm_names = tuple(slices)
        ranges = [sl.indices(n_xc)[:2] for sl in slices.values()]
        self.mp = mk.metric_parameters(self.n, ranges, torque_limit=self.tau_max,
                                       q_min=getattr(self.plant, "q_min", None),
                                       q_max=getattr(self.plant, "q_max", None), **self.metric_windows)

    @property
    def label(self) -> str:
        """The binding's name in messages: the controller type (and the plant type if not two_link)."""
        ctl = getattr(self.controller, "type", type(self.controller).__name__)
        arm = getattr(self.plant, "type", type(self.plant).__name__)
        return ctl if arm == "two_link" else f"{ctl} on a {arm} arm"

    def kernels(self):
        """The plant and controller kernels (class attributes: an instance access would bind a
        plain function as a method)."""
        return type(self.plant).kernel, type(self.controller).kernel

    def engine(self):
        if self.engine_kind == "compiled":
            inline = bool(getattr(type(self.controller), "inline_kernel", True))
            stack = loop.work_size.py_func(self.pp.size, self.nx, self.n, len(self.norm_names)) <= STACK_SCRATCH_MAX
            return engine.compiled_engine(*self.kernels(), self.n, self.label, inline, stack)
        return engine.python_engine(*self.kernels(), self.n, self.label)


def prepare(plant, controller, reference, *, t_final: float, dt: float, q0=None, qd0=None, xc0=None,
            method: Literal["rk4", "euler", "lsoda", "radau", "bdf"] = "rk4", control_period: float | None = None,
            save_every: int = 1, disturbance: Sequence = (), changes: Sequence = (), bound: float = 1e6,
            engine: Literal["compiled", "python"] = "compiled", metric_windows: dict | None = None,
            log_states: Literal["norms", "all"] | None = None, keep_logs: bool = True) -> Problem:
    """Validate and pack a simulation without running it (see :func:`simulate` for the arguments)."""
    return Problem(plant, controller, reference, t_final=t_final, dt=dt, q0=q0, qd0=qd0, xc0=xc0, method=method,
                   control_period=control_period, save_every=save_every, disturbance=disturbance,
                   changes=changes, bound=bound, engine_kind=engine, metric_windows=metric_windows,
                   log_states=log_states, keep_logs=keep_logs)


SPARE_LOG_BYTES = 64 * 2 ** 20
"""Log arrays kept for reuse by later runs (:func:`log_arrays`), in all at most this many bytes."""
_SPARE_LOGS: dict[tuple, dict[str, np.ndarray]] = {}


def _unreferenced(arrays: dict[str, np.ndarray]) -> bool:
    return all(sys.getrefcount(a) <= _FREE for a in arrays.values())


_probe = {"a": np.empty(1)}
_FREE = max(sys.getrefcount(a) for a in _probe.values())  # the count of an array only ``arrays`` holds
del _probe


def log_arrays(**shapes) -> dict[str, np.ndarray]:
    """Uninitialised float64 arrays of the given shapes (name -> int or tuple), by name.

    The set handed out last for the same names and shapes is handed out again when nothing
    refers to any of its arrays any longer (the result that viewed them, and every view taken
    from it, gone); otherwise the set is new.  New memory is mapped on first touch, a page
    fault per 4 KiB: 0.6 ms of the speed workload's 4 ms run (2.5 MB of logs), which a run
    repeated in a loop or a sweep no longer pays.  Sets of up to :data:`SPARE_LOG_BYTES` in all
    are kept, the most recently used first.
    """
    key = tuple((name, (shape,) if isinstance(shape, int) else tuple(shape)) for name, shape in shapes.items())
    logs = _SPARE_LOGS.pop(key, None)
    if logs is None or not _unreferenced(logs):
        logs = {name: np.empty(shape) for name, shape in key}
    mine = dict(logs)  # the caller's references, taken before another thread can see the set again
    size = sum(a.nbytes for a in logs.values())
    if size <= SPARE_LOG_BYTES:
        _SPARE_LOGS[key] = logs
        while sum(a.nbytes for arrays in _SPARE_LOGS.values() for a in arrays.values()) > SPARE_LOG_BYTES:
            _SPARE_LOGS.pop(next(iter(_SPARE_LOGS)))
    return mine


def run(problem: Problem, meta: dict | None = None) -> SimResult:
    """Run a prepared problem and wrap the logs in a :class:`SimResult`."""
    p = problem
    if p.method in STIFF_METHODS:
        from neuroarm.sim.stiff import run_stiff

        return run_stiff(p, p.method, meta=meta)
    n, nx = p.n, p.nx
    n_log = p.n_steps // p.save_every + 2 if p.keep_logs else 0
    n_norms = len(p.norm_names)
    logs = log_arrays(t=n_log, x=(n_log, nx if p.log_states == "all" else 2 * n), ref=(n_log, 3 * n),
                      tau_cmd=(n_log, n), tau=(n_log, n), tau_d=(n_log, n), norms=(n_log, n_norms))
    # a run that keeps its rows and was given no metric windows leaves the figures to one compiled
    # pass over the rows when they are asked for (the same function over the same samples)
    online = p.accumulate_online
    acc = mk.new_accumulator(p.mp) if online else np.empty(0)
    x_stop = np.empty(nx)
    eng = p.engine()
    _check_new_engine(p, eng)
    work = np.empty(eng.work_size(p.pp.size, nx, n, n_norms))
    start = time.perf_counter()
    status, n_saved, steps = eng.run_single(
        p.pp, p.schedule, p.rp, p.dp, p.cp, p.x0, p.tau_max, p.dt, p.n_steps, p.save_every, p.control_every,
        METHODS[p.method], p.bound, logs["t"], logs["x"], logs["ref"], logs["tau_cmd"], logs["tau"],
        logs["tau_d"], logs["norms"], int(p.keep_logs), p.mp, acc, x_stop, work)
    wall = time.perf_counter() - start
    t_stop = steps * p.dt
    if status == 0:
        state, message = "ok", ""
    else:
        state = "diverged"
        if int(status) == 1:
            bad = np.flatnonzero(~np.isfinite(x_stop)).tolist()
            what = f"state entries {bad} became NaN or infinite"
        else:
            worst = int(np.argmax(np.abs(x_stop)))
            what = f"state entry {worst} reached {x_stop[worst]:.3g}, beyond the bound {p.bound:g} (sim.bound)"
        message = f"diverged at t = {t_stop:.6g} s: {what}; the run logged the {int(n_saved)} samples before it"
    k = int(n_saved) if p.keep_logs else 0
    x = logs["x"][:k]
    info = {"engine": p.engine_kind, "method": p.method, "run_wall_time_s": wall, **(meta or {})}
    accumulated = mk.AccumulatedMetrics(mp=p.mp, acc=acc, names=p.norm_names, **p.metric_windows) if online else None
    return SimResult(t=logs["t"][:k], q=x[:, :n], qd=x[:, n:2 * n], q_ref=logs["ref"][:k, :n],
                     qd_ref=logs["ref"][:k, n:2 * n], qdd_ref=logs["ref"][:k, 2 * n:], tau_cmd=logs["tau_cmd"][:k],
                     tau=logs["tau"][:k], tau_d=logs["tau_d"][:k], xc=x[:, 2 * n:], status=state, message=message,
                     t_stop=t_stop, x_stop=x_stop, dt=p.dt, control_period=p.control_period, plant=p.plant,
                     controller=p.controller, reference=p.reference, meta=info,
                     state_norms={name: logs["norms"][:k, i] for i, name in enumerate(p.norm_names)},
                     states_logged=p.log_states == "all" or nx == 2 * n, rows_kept=p.keep_logs,
                     accumulated=accumulated)


_CHECKED: set = set()


def _check_new_engine(problem: Problem, eng) -> None:
    """On the first run of a compiled engine (per cache), check its kernels' contract
    (:mod:`neuroarm.sim.contract`); a marker next to the engine module records the pass."""
    path = getattr(eng, "ENGINE_PATH", None)
    if path is None or path in _CHECKED:
        return
    marker = path.with_suffix(".checked")
    if not marker.exists():
        from neuroarm.sim.contract import check_first_run

        check_first_run(problem, eng)
        marker.touch()
    _CHECKED.add(path)


def simulate(plant, controller, reference, *, t_final: float, dt: float, q0=None, qd0=None, xc0=None,
             method: Literal["rk4", "euler", "lsoda", "radau", "bdf"] = "rk4", control_period: float | None = None, save_every: int = 1,
             disturbance: Sequence = (), changes: Sequence = (), bound: float = 1e6,
             engine: Literal["compiled", "python"] = "compiled", meta: dict | None = None,
             metric_windows: dict | None = None, log_states: Literal["norms", "all"] | None = None,
             keep_logs: bool = True) -> SimResult:
    """Simulate the closed loop ``arm + controller`` tracking ``reference``.

    Parameters
    ----------
    plant : RigidArm
        The arm, with its friction and torque limit.
    controller : Controller
        The control law; its states are integrated together with the arm's.
    reference : Reference
        Desired trajectory.
    t_final, dt : float
        Horizon and fixed integration step, s; ``t_final`` must be a multiple of ``dt``.
    q0, qd0 : (n,) array_like, optional
        Initial joint state; default at rest on the reference start, ``q_d(0)``.
    xc0 : (n_xc,) array_like, optional
        Initial controller state; default :meth:`Controller.initial_state`.
    method : {"rk4", "euler", "lsoda", "radau", "bdf"}
        Fixed-step integrator, or a scipy stiff-capable reference solver (:mod:`neuroarm.sim.stiff`;
        continuous control only, ``dt`` is then the logging step).
    control_period : float, optional
        None: continuous control, the law evaluated at every integrator stage (as the Lyapunov
        proofs assume).  A multiple of ``dt``: sampled control; the torque is held over the
        period and the controller state advances by one Euler step per period.
    save_every : int
        Log every ``save_every``-th step (plus the final state).
    disturbance : sequence of SineTorque, PulseTrain, ConstantTorque
    changes : sequence of ParameterChange
        Plant parameter changes at given times (the controller is not told).
    bound : float
        A state entry beyond this magnitude stops the run with status ``diverged``.
    engine : {"compiled", "python"}
        The numba engine, or the same loop uncompiled (the reference for tests).
    metric_windows : dict, optional
        ``{"rms_window": (t0, t1), "max_window": (t0, t1)}`` s: the windows of the metrics the
        engine accumulates at every logged sample (:func:`neuroarm.metrics.summary` then reads
        them instead of the rows; a missing window is the whole run).  Without it, a run that
        keeps its rows accumulates nothing and ``summary`` makes one compiled pass over the rows
        when asked (the same function over the same samples: the same figures).
    log_states : {"norms", "all"}, optional
        Log the Euclidean norm of each part of the controller state
        (:meth:`Controller.norm_slices`, ``SimResult.state_norms``) and not the states, or every
        state (``SimResult.xc``).  Default the controller's choice: ``"norms"`` where its
        diagnostics need no more (the CMAC, the Lewis NN), ``"all"`` elsewhere.  The stiff
        methods log every state and accumulate nothing (the metrics come from their rows).
    keep_logs : bool
        False keeps no row (no log is allocated): the result holds the status, the stop time
        and state and the accumulated metrics, which equal those of a logged run bit for bit
        (fixed-step methods only: the stiff methods keep their rows).

    Returns
    -------
    SimResult
        Status ``ok``, or ``diverged`` with the time, the offending state and the samples before.
    """
    problem = prepare(plant, controller, reference, t_final=t_final, dt=dt, q0=q0, qd0=qd0, xc0=xc0,
                      method=method, control_period=control_period, save_every=save_every,
                      disturbance=disturbance, changes=changes, bound=bound, engine=engine,
                      metric_windows=metric_windows, log_states=log_states, keep_logs=keep_logs)
    return run(problem, meta)


def simulate_batch(problem: Problem, plant_parameters: np.ndarray):
    """Run ``problem`` once per row of ``plant_parameters`` (B, P) on all cores, keeping final states.

    Returns
    -------
    x_final : (B, nx) final states
    status : (B,) int status codes (0 ok)
    """
    p = problem
    if p.method not in METHODS:
        raise ConfigError(f"simulate_batch runs the fixed-step engine (rk4, euler); got method {p.method!r}")
    pps = np.ascontiguousarray(plant_parameters, dtype=np.float64)
    if pps.ndim != 2 or pps.shape[1] != p.pp.size:
        raise ConfigError(f"plant_parameters must have shape (B, {p.pp.size}); got {pps.shape}")
    b = pps.shape[0]
    x_final = np.empty((b, p.nx))
    status = np.empty(b, dtype=np.int64)
    steps = np.empty(b, dtype=np.int64)
    eng = p.engine()
    _check_new_engine(p, eng)
    eng.run_batch(pps, p.schedule, p.rp, p.dp, p.cp, p.x0, p.tau_max, p.dt, p.n_steps,
                         p.control_every, METHODS[p.method], p.bound, x_final, status, steps)
    return x_final, status
