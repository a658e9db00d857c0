"""Measure neuroarm's engine side by side with a C implementation of the same workload.

Usage::

    python benchmarks/compare_c.py PATH/TO/program.c [--rounds 5]

The C program must accept ``single REPS`` and ``batch M2FILE REPS`` and print one JSON line with
``cpu_s`` (per-run CPU seconds) and ``run_s`` (per-batch wall seconds), as the speed reference
of the Lewis-arm computed-torque workload does.  Rounds alternate C and neuroarm so that the
ratios hold when the machine's speed drifts; medians are quoted.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from neuroarm.bench import batch_steps_per_s, single_run_cpu_s

STEPS = 20_000
N_BATCH = 1000


def _build(source: Path, out: Path, openmp: bool) -> Path:
    exe = out / ("c_mp" if openmp else "c_single")
    cmd = ["gcc", "-O3", *(["-fopenmp"] if openmp else []), "-o", str(exe), str(source), "-lm"]
    subprocess.run(cmd, check=True)
    return exe


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", type=Path)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        single, multi = _build(args.source, tmp, False), _build(args.source, tmp, True)
        m2file = tmp / "m2.txt"
        np.savetxt(m2file, np.random.default_rng(12345).uniform(2.3, 4.0, N_BATCH))
        ratios_cpu, ratios_batch, c_cpu, na_cpu, c_batch, na_batch = [], [], [], [], [], []
        single_run_cpu_s(3)  # warm the compiled engine
        for _ in range(args.rounds):
            c = json.loads(subprocess.run([str(single), "single", "10"], capture_output=True, text=True,
                                          check=True).stdout)
            c_cpu.append(statistics.median(c["cpu_s"]))
            na_cpu.append(single_run_cpu_s(7))
            ratios_cpu.append(na_cpu[-1] / c_cpu[-1])
            cb = json.loads(subprocess.run([str(multi), "batch", str(m2file), "2"], capture_output=True, text=True,
                                           check=True).stdout)
            c_batch.append(N_BATCH * STEPS / statistics.median(cb["run_s"]))
            na_batch.append(batch_steps_per_s(N_BATCH, 2))
            ratios_batch.append(na_batch[-1] / c_batch[-1])
    med = statistics.median
    print(json.dumps({
        "c_single_run_cpu_s": med(c_cpu), "neuroarm_single_run_cpu_s": med(na_cpu),
        "single_run_cpu_ratio_neuroarm_over_c": med(ratios_cpu),
        "c_batch_steps_per_s": med(c_batch), "neuroarm_batch_steps_per_s": med(na_batch),
        "batch_throughput_ratio_neuroarm_over_c": med(ratios_batch), "rounds": args.rounds}, indent=2))


if __name__ == "__main__":
    main()
