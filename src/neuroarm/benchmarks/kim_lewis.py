"""Speed of the Kim & Lewis (2000) loops through neuroarm's public ``simulate()``.

The costly one is Fig. 6(b): the CMAC controller with 81 Gaussian cells x 2 outputs, its 162
weights integrated in the RK4 state with the arm, the features evaluated at every stage, for
20 s at 1 ms (80 000 controller evaluations).  The target is within 2x of a plain C
implementation of the same run, which took 16 ms of CPU time on a quiet machine of this kind.

``run()`` returns median CPU seconds over repeated runs after a warm-up (compilation excluded).
"""

from __future__ import annotations

import numpy as np

from neuroarm.bench import cpu_median

def run(quick: bool = False) -> dict[str, float]:
    """Benchmark figures, median CPU seconds over at least 5 runs after a warm-up.

    Keys: ``kim_lewis_fig6b_cmac_cpu_s`` (the 20-s CMAC run) and ``kim_lewis_fig4b_octc_cpu_s``
    (the 20-s OCTC run).  Compare them only with a C run measured in the same session.
    """
    from neuroarm import ParameterChange, SineTorque, TaskCircle, arm_from_preset, simulate
    from neuroarm.controllers.kim_lewis import CMACController, OCTC

    repeats = 5 if quick else 9
    plant = arm_from_preset("lewis-2link", fv=0.2, fc=1.0)
    dist = [SineTorque(joint=1, amplitude=8.0, omega=2.0), SineTorque(joint=2, amplitude=8.0, omega=2.0, phase=np.pi / 2)]
    changes = [ParameterChange(t=5.0, param="m2", value=4.0), ParameterChange(t=12.0, param="m2", value=2.3)]
    q0 = (0.0, np.pi / 2)
    cmac, octc, fast, slow = CMACController(), OCTC(), TaskCircle(omega=4 * np.pi), TaskCircle(omega=np.pi)

    def fig6b():
        simulate(plant, cmac, fast, t_final=20.0, dt=1e-3, q0=q0, disturbance=dist, changes=changes)

    def fig4b():
        simulate(plant, octc, slow, t_final=20.0, dt=1e-3, q0=q0, disturbance=dist)

    t_cmac = cpu_median(fig6b, repeats)
    t_octc = cpu_median(fig4b, repeats)
    return {"kim_lewis_fig6b_cmac_cpu_s": t_cmac, "kim_lewis_fig4b_octc_cpu_s": t_octc}
