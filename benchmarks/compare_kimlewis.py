"""Measure the Kim & Lewis Fig. 6(b) CMAC run side by side with a plain C implementation.

Usage::

    python benchmarks/compare_kimlewis.py PATH/TO/kimlewis_reference.c [--rounds 9] [--runs 5]

The C program is built with ``gcc -O3`` and must accept ``fig6b --reps N`` and print one JSON
line with ``cpu_s_per_run`` (its median CPU seconds per run), ``final_state`` and its metrics,
as the Kim & Lewis speed reference does.

Rounds alternate the two: the C program's ``fig6b --reps RUNS``, then ``RUNS`` runs of the
scenario ``kim-lewis-2000/fig6b`` through ``neuroarm.simulate`` (20 s at 1 ms, RK4, every step
logged, the controller's default ``log_states``, the metrics accumulated over the scenario's
windows), each timed by the thread's CPU clock; then ``RUNS`` runs of
``run_scenario(loaded, keep_logs=False)`` (a sweep's run: no rows kept, ``metrics.json``
figures).  The ratio to C is taken round by round, so it holds when a shared machine's speed
drifts; medians are quoted in one JSON line, with the largest difference of the final state and
of the RMS errors on [10, 20] s from the C program's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

SCENARIO = "kim-lewis-2000/fig6b"


def _thread_cpu(fn) -> float:
    a = time.thread_time()
    fn()
    return time.thread_time() - a


def main() -> None:
    from neuroarm.scenarios import load_scenario, run_scenario
    from neuroarm.sim import simulate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", type=Path)
    ap.add_argument("--rounds", type=int, default=9, help="rounds of (C, neuroarm), default 9")
    ap.add_argument("--runs", type=int, default=5, help="runs of each per round, default 5")
    args = ap.parse_args()

    sc = load_scenario(SCENARIO)
    s, w = sc.config.sim, sc.config.metrics
    windows = {"rms_window": w.rms_window, "max_window": w.max_window}

    def run_simulate():
        return simulate(sc.plant, sc.controller, sc.reference, t_final=s.t_final, dt=s.dt, q0=s.q0, qd0=s.qd0,
                        disturbance=sc.config.disturbance, changes=sc.config.plant.changes, metric_windows=windows)

    def run_sweep_run():
        return run_scenario(sc, keep_logs=False)

    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "kimlewis"
        subprocess.run(["gcc", "-O3", "-o", str(exe), str(args.source), "-lm"], check=True)

        def run_c() -> dict:
            out = subprocess.run([str(exe), "fig6b", "--reps", str(args.runs)], capture_output=True, text=True,
                                 check=True).stdout
            return json.loads(out)

        first = time.perf_counter()
        result = run_simulate()  # compiles the engine on a cold cache
        first = time.perf_counter() - first
        _, metrics = run_sweep_run()
        c_out = run_c()
        c_s, na_s, sweep_s, ratios, sweep_ratios = [], [], [], [], []
        for _ in range(args.rounds):
            c_s.append(run_c()["cpu_s_per_run"])
            na_s.append(statistics.median(_thread_cpu(run_simulate) for _ in range(args.runs)))
            sweep_s.append(statistics.median(_thread_cpu(run_sweep_run) for _ in range(args.runs)))
            ratios.append(na_s[-1] / c_s[-1])
            sweep_ratios.append(sweep_s[-1] / c_s[-1])
    fs = c_out["final_state"]
    x_c = np.array([*fs["q"], *fs["dq"]])
    med = statistics.median
    print(json.dumps({
        "scenario": SCENARIO, "rounds": args.rounds, "runs_per_round": args.runs,
        "log_states": "all" if result.states_logged and result.xc.shape[1] else "norms",
        "c_cpu_s_per_run": med(c_s), "neuroarm_simulate_cpu_s": med(na_s),
        "ratio_simulate_over_c": med(ratios),
        "neuroarm_run_scenario_keep_logs_false_cpu_s": med(sweep_s),
        "ratio_run_scenario_keep_logs_false_over_c": med(sweep_ratios),
        "first_simulate_wall_s": first,
        "final_state_max_abs_difference": float(np.max(np.abs(x_c - result.x_stop[:4]))),
        "rms_error_10_20_max_abs_difference": float(np.max(np.abs(np.array(c_out["rms_e_10_20"])
                                                                  - np.array(metrics["rms_error_rad"])))),
        "state_norm_max_W_difference": abs(c_out["max_W_fro"] - metrics["state_norm_max"]["W"]),
    }))


if __name__ == "__main__":
    main()
