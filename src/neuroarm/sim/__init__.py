"""The closed-loop engine: ``simulate`` and its read-only ``SimResult``."""

from neuroarm.sim.result import SimResult
from neuroarm.sim.simulate import Problem, prepare, run, simulate, simulate_batch

__all__ = ["simulate", "simulate_batch", "prepare", "run", "Problem", "SimResult"]
