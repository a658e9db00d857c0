"""Speed of the painter-2dof controllers through the public ``simulate()``.

``bench_painter()`` returns median CPU seconds (``time.process_time``) of repeated runs after a
warm-up run that compiles (or loads) the engine.  The headline figure is the 10 s E2 run of the
134-state Lewis NN(b) controller, gain set T, RK4 at 0.2 ms (50,000 steps).
"""

from __future__ import annotations

import numpy as np

from neuroarm.bench import cpu_median

from neuroarm.controllers.painter_gains import painter_controller
from neuroarm.plants.two_link import arm_from_preset
from neuroarm.references.models import JointSinusoid
from neuroarm.sim import simulate


def bench_painter(quick: bool = False) -> dict[str, float]:
    """Median CPU seconds of the painter runs (>= 5 repetitions each, 3 with ``quick``)."""
    repeats = 3 if quick else 5
    arm = arm_from_preset("painter-2dof")
    e2 = JointSinusoid(offset=(0.0, np.pi / 2), amplitude=0.5, omega=(0.1, 8.0))
    out = {}
    for kind, label in (("nn-b", "nnb"), ("fat", "fat")):
        ctrl = painter_controller(kind, "t")
        out[f"painter_{label}_t_e2_10s_rk4_cpu_s"] = cpu_median(
            lambda c=ctrl: simulate(arm, c, e2, t_final=10.0, dt=2e-4, save_every=5), repeats)
    ctrl = painter_controller("nn-b", "t")
    out["painter_nnb_t_e2_10s_1khz_cpu_s"] = cpu_median(
        lambda: simulate(arm, ctrl, e2, t_final=10.0, dt=2e-4, control_period=1e-3, save_every=5), repeats)
    return out


def run(quick: bool = False) -> dict[str, float]:
    """Figures for ``neuroarm bench``."""
    return bench_painter(quick=quick)
