"""Measure neuroarm's engine side by side with a C implementation of the same workload.

Usage::

    python benchmarks/compare_c.py PATH/TO/program.c [--rounds 5] [--pairs 60]

The C program must define ``simulate(double m2_plant, double m2_model, int zohdist, double *x)``
(it may be ``static``) and a ``main`` accepting ``batch M2FILE REPS`` that prints one JSON line
with ``run_s`` (per-batch wall seconds), as the speed reference of the Lewis-arm computed-torque
workload does.

Single run: the C file is also built, unchanged, into a shared library by a two-line wrapper
that includes it and exports ``simulate`` under another name, and the two are called in turn,
one C run then one ``neuroarm.simulate`` run, ``--pairs`` times, each timed by the calling
thread's CPU clock; the ratio is taken pair by pair, so it holds when a shared machine's speed
drifts within seconds.  Batch: rounds alternate the C program's OpenMP batch mode and
``simulate_batch`` on all cores.  Medians are quoted.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from neuroarm.bench import _workload, batch_steps_per_s

STEPS = 20_000
N_BATCH = 1000
M2_NOMINAL = 2.3


_WRAPPER = ('#include "{source}"\n'
            "void exported_simulate(double m2p, double m2c, int zohdist, double *x) "
            "{{ simulate(m2p, m2c, zohdist, x); }}\n")


def _build(source: Path, out: Path, kind: str) -> Path:
    if kind == "shared":
        wrapper = out / "exported.c"
        wrapper.write_text(_WRAPPER.format(source=source.resolve()))
        exe = out / "c_lib.so"
        subprocess.run(["gcc", "-O3", "-shared", "-fPIC", "-o", str(exe), str(wrapper), "-lm"], check=True)
        return exe
    exe = out / "c_mp"
    subprocess.run(["gcc", "-O3", "-fopenmp", "-o", str(exe), str(source), "-lm"], check=True)
    return exe


def single_pairs(lib: Path, pairs: int) -> dict:
    """C and neuroarm single runs in turn; thread CPU seconds of each and their ratio, pair by pair."""
    from neuroarm.sim import simulate

    c_simulate = ctypes.CDLL(str(lib)).exported_simulate
    c_simulate.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
    c_simulate.restype = None
    x_c = (ctypes.c_double * 4)()
    sc = _workload()
    s = sc.config.sim

    def run_c():
        c_simulate(M2_NOMINAL, M2_NOMINAL, 0, x_c)

    def run_neuroarm():
        return simulate(sc.plant, sc.controller, sc.reference, t_final=s.t_final, dt=s.dt, q0=s.q0, qd0=s.qd0,
                        control_period=s.control_period, disturbance=sc.config.disturbance)

    for _ in range(3):  # warm both: compiled engine loaded, caches filled
        run_c()
        res = run_neuroarm()
    t_c, t_n = [], []
    for _ in range(pairs):
        a = time.thread_time()
        run_c()
        b = time.thread_time()
        run_neuroarm()
        t_c.append(b - a)
        t_n.append(time.thread_time() - b)
    return {"c_single_run_cpu_s": statistics.median(t_c), "neuroarm_single_run_cpu_s": statistics.median(t_n),
            "single_run_cpu_ratio_neuroarm_over_c": statistics.median(n / c for n, c in zip(t_n, t_c)),
            "final_state_max_abs_difference": float(np.max(np.abs(np.array(x_c) - res.x_stop))), "pairs": pairs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", type=Path)
    ap.add_argument("--rounds", type=int, default=5, help="batch rounds (C, then neuroarm)")
    ap.add_argument("--pairs", type=int, default=60, help="single-run pairs (C, then neuroarm)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        multi, lib = _build(args.source, tmp, "openmp"), _build(args.source, tmp, "shared")
        figures = single_pairs(lib, args.pairs)
        m2file = tmp / "m2.txt"
        np.savetxt(m2file, np.random.default_rng(12345).uniform(2.3, 4.0, N_BATCH))
        ratios, c_batch, na_batch = [], [], []
        batch_steps_per_s(20, 1)  # compile / load the batch engine
        for _ in range(args.rounds):
            cb = json.loads(subprocess.run([str(multi), "batch", str(m2file), "2"], capture_output=True, text=True,
                                           check=True).stdout)
            c_batch.append(N_BATCH * STEPS / statistics.median(cb["run_s"]))
            na_batch.append(batch_steps_per_s(N_BATCH, 2))
            ratios.append(na_batch[-1] / c_batch[-1])
    med = statistics.median
    figures.update({"c_batch_steps_per_s": med(c_batch), "neuroarm_batch_steps_per_s": med(na_batch),
                    "batch_throughput_ratio_neuroarm_over_c": med(ratios), "rounds": args.rounds})
    print(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
