"""The S1 speed requirement: a 15 s run through simulate() in under 0.1 s of CPU after compilation."""

import importlib.util
from pathlib import Path

import pytest


@pytest.mark.slow
def test_s1_runs_under_a_tenth_of_a_second():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_sanchez.py"
    spec = importlib.util.spec_from_file_location("bench_sanchez", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    figures = mod.run(quick=True)
    assert figures["sanchez_s1_steps"] == 30000
    assert figures["sanchez_s1_cpu_s"] < 0.1
