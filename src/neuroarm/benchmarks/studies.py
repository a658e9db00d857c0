"""Speed of the study machinery: a sweep against ``simulate_batch``, and the Monte Carlo rate.

- ``sweep_overhead_ratio``: wall time of a sweep (:func:`neuroarm.studies.sweep.run_sweep` as
  ``neuroarm sweep`` runs it: a Dask LocalCluster of one worker per core, started and warm;
  every run through :func:`neuroarm.studies.runs.simulate_run` and its ``metrics.json``
  figures; one Parquet file per chunk) over that of ``simulate_batch`` (final states only, on
  as many threads as the cluster has workers) for the same runs: ``baseline/ct-lewis-bench``
  with the arm's m2 ~ U[2.3, 4.0] kg and the controller's model of it held at its nominal
  value (``simulate_batch`` changes the plant parameters only).  The two are timed
  alternately, so a loaded machine hurts both alike.
- ``monte_carlo_fig6b_runs_per_s``: runs per second of wall time of a sweep of
  ``kim-lewis-2000/fig6b`` over m2 (from 5 s to 12 s) ~ U[2.3, 6.0] kg, fc ~ U[0, 2] N m and the
  disturbance amplitude ~ U[0, 16] N m, and the projected wall time of 10,000 such runs.
- ``sweep_cpu_ratio``: the CPU time of the sweep (this process with the scheduler, and the
  workers) over that of ``simulate_batch``: less sensitive than the walls to what else the
  machine runs.
- ``*_loop_share``: the time the sweep's runs spent inside the compiled loop (their
  ``run_wall_time_s``, summed over the workers) over the workers' wall time; the rest is the
  sweep's overhead (scenario loading, packing, Dask, Parquet; the runs keep no rows, their
  figures are accumulated inside the loop).
- ``*_run_ms``: one run as the sweep makes it (``simulate_run``: packing, the loop with its
  figures) and its compiled loop alone (no figures, no log), in this process.

Needs the ``scale`` extra; without it ``run()`` returns nothing.
"""

from __future__ import annotations

import importlib.util
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from neuroarm.studies.axes import value_text

SWEEP_WORKLOAD = "baseline/ct-lewis-bench"
SWEEP_AXIS = "plant.m2=uniform(2.3,4.0)"
MONTE_CARLO = "kim-lewis-2000/fig6b"
MONTE_CARLO_AXES = ("plant.changes.0.value=uniform(2.3,6.0)", "plant.fc=uniform(0,2)",
                    "disturbance.0.amplitude,disturbance.1.amplitude=uniform(0,16)")
SAMPLE = 20
"""Runs of a sweep timed in this process for the engine-only projection."""


def _loop_time():
    from neuroarm.studies.runs import loop_time

    return loop_time(reset=True)[0], time.process_time()


def _timed_sweep(plan, client, record: dict | None = None) -> float:
    """Wall time of ``plan`` swept on ``client``; appends to ``record["loop"]`` the time its runs
    spent inside the compiled loop and to ``record["cpu"]`` the CPU time it took, this process
    (client, scheduler) and the workers together."""
    from neuroarm.studies.sweep import run_sweep

    before = client.run(_loop_time)
    with tempfile.TemporaryDirectory() as folder:
        cpu, w = time.process_time(), time.perf_counter()
        run_sweep(plan, Path(folder) / "s", client=client)
        wall, cpu = time.perf_counter() - w, time.process_time() - cpu
    after = client.run(_loop_time)
    if record is not None:
        record.setdefault("loop", []).append(sum(loop for loop, _ in after.values()))
        record.setdefault("cpu", []).append(cpu + sum(after[k][1] - before[k][1] for k in after))
    return wall


def _warm_worker(plan) -> None:
    from neuroarm.studies.sweep import run_chunk

    run_chunk(plan, 0)


def warm(client, plan) -> None:
    """Load the plan's engine and scenario in every worker (one run of ``plan`` each)."""
    client.run(_warm_worker, replace(plan, runs=1, chunk=1))


def _problem(loaded, save_every: int | None = None):
    from neuroarm.sim import prepare

    s, cfg = loaded.config.sim, loaded.config
    return prepare(loaded.plant, loaded.controller, loaded.reference, t_final=s.t_final, dt=s.dt, q0=s.q0,
                   qd0=s.qd0, method=s.method, control_period=s.control_period,
                   save_every=s.save_every if save_every is None else save_every, disturbance=cfg.disturbance,
                   changes=cfg.plant.changes, bound=s.bound)


def engine_only_s(problem) -> float:
    """Wall time of ``problem``'s compiled loop alone: no rows, no figures, the final state."""
    from neuroarm.sim.simulate import METHODS

    p = problem
    eng = p.engine()
    logs = [np.empty(0), np.empty((0, p.nx)), np.empty((0, 3 * p.n)), np.empty((0, p.n)),
            np.empty((0, p.n)), np.empty((0, p.n)), np.empty((0, 0))]
    x_stop, work = np.empty(p.nx), np.empty(eng.work_size(p.pp.size, p.nx, p.n, 0))
    no_metrics = np.empty(0)
    w = time.perf_counter()
    eng.run_single(p.pp, p.schedule, p.rp, p.dp, p.cp, p.x0, p.tau_max, p.dt, p.n_steps, p.save_every,
                   p.control_every, METHODS[p.method], p.bound, *logs, 0, no_metrics, no_metrics, x_stop, work)
    return time.perf_counter() - w


def per_run_split(plan, sample: int = SAMPLE) -> dict:
    """Median walls per run, in this process, over the first ``sample`` runs of ``plan``: a run
    as a sweep makes it (``simulate_run``) and its compiled loop alone without a log (timed
    alternately)."""
    from neuroarm.studies.runs import simulate_run

    loads = [plan.source.load([*plan.sets, *plan.assignment(i).overrides()]) for i in range(min(sample, plan.n_runs))]
    simulate_run(loads[0])
    runs, engines = [], []
    for sc in loads:
        w = time.perf_counter()
        simulate_run(sc)
        runs.append(time.perf_counter() - w)
        engines.append(engine_only_s(_problem(sc, save_every=_problem(sc).n_steps + 1)))
    return {"run_s": statistics.median(runs), "engine_only_s": statistics.median(engines)}


def _batch(problem, pps: np.ndarray, threads: int) -> tuple[float, float]:
    """Wall and CPU time of ``simulate_batch(problem, pps)`` on ``threads`` threads."""
    import numba

    from neuroarm.sim import simulate_batch

    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        cpu, w = time.process_time(), time.perf_counter()
        simulate_batch(problem, pps)
        return time.perf_counter() - w, time.process_time() - cpu
    finally:
        numba.set_num_threads(before)


def sweep_against_batch(client, n_runs: int, repeats: int) -> dict:
    """Median walls of the sweep and of ``simulate_batch`` on the same ``n_runs`` draws of m2."""
    from neuroarm.plants import kernels as pk
    from neuroarm.scenarios import load_scenario
    from neuroarm.studies.cluster import worker_count
    from neuroarm.studies.sweep import make_plan

    sc = load_scenario(SWEEP_WORKLOAD)
    hold = (f"controller.model.m2={value_text(sc.controller.model.m2)}",)  # the batch varies the arm only
    plan = make_plan(SWEEP_WORKLOAD, random=[SWEEP_AXIS], sets=hold, runs=n_runs, seed=7)
    problem = _problem(sc)
    pps = np.tile(problem.pp, (n_runs, 1))
    pps[:, pk.M2] = [plan.assignment(i).row()["plant.m2"] for i in range(n_runs)]
    workers = worker_count(client)
    _batch(problem, pps[:2], workers)
    warm(client, plan)
    sweeps, batches, record = [], [], {}
    for _ in range(repeats):
        batches.append(_batch(problem, pps, workers))
        sweeps.append(_timed_sweep(plan, client, record))
    split = per_run_split(plan)
    sweep, batch = statistics.median(sweeps), statistics.median(wall for wall, _ in batches)
    return {"sweep_wall_s": sweep, "batch_wall_s": batch, "sweep_overhead_ratio": sweep / batch,
            "sweep_cpu_ratio": statistics.median(c / b for c, (_, b) in zip(record["cpu"], batches)),
            "sweep_runs": n_runs, "batch_threads": workers, "batch_run_ms_per_core": 1e3 * batch * workers / n_runs,
            "sweep_loop_share": statistics.median(loop / (workers * w) for loop, w in zip(record["loop"], sweeps)),
            "sweep_run_ms": 1e3 * split["run_s"], "sweep_engine_only_run_ms": 1e3 * split["engine_only_s"]}


def monte_carlo(client, n_runs: int) -> dict:
    from neuroarm.studies.cluster import worker_count
    from neuroarm.studies.sweep import make_plan

    plan = make_plan(MONTE_CARLO, random=MONTE_CARLO_AXES, runs=n_runs, seed=0)
    workers = worker_count(client)
    warm(client, plan)
    record = {}
    wall = _timed_sweep(plan, client, record)
    split = per_run_split(plan, sample=min(SAMPLE, 8))
    return {"monte_carlo_fig6b_runs": n_runs, "monte_carlo_fig6b_runs_per_s": n_runs / wall,
            "monte_carlo_fig6b_10000_projected_s": 10000 * wall / n_runs,
            "monte_carlo_fig6b_loop_share": record["loop"][0] / (workers * wall),
            "monte_carlo_fig6b_run_ms": 1e3 * split["run_s"],
            "monte_carlo_fig6b_engine_only_run_ms": 1e3 * split["engine_only_s"]}


def run(quick: bool = False, *, sweep_runs: int | None = None, monte_carlo_runs: int | None = None) -> dict:
    """The study figures (see the module docstring); empty without dask, distributed and pyarrow."""
    if any(importlib.util.find_spec(m) is None for m in ("dask", "distributed", "pyarrow", "pandas")):
        return {}
    from neuroarm.studies.cluster import cpu_count, open_client

    with open_client() as client:
        figures = {"study_workers": cpu_count()}
        figures.update(sweep_against_batch(client, sweep_runs or (100 if quick else 1000), 1 if quick else 3))
        figures.update(monte_carlo(client, monte_carlo_runs or (50 if quick else 1000)))
    return figures


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv,
                         monte_carlo_runs=int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else None)))
