"""Speed of the Sanchez, Perez & Ricalde (2002) scenario S1 through the public ``simulate()``.

``run(quick=False) -> dict`` is what ``neuroarm bench`` calls; run this file directly to print
the figures as JSON.
"""

from __future__ import annotations

import json

from neuroarm.bench import cpu_median

SCENARIO = "sanchez-2002/s1"


def run(quick: bool = False) -> dict:
    """Median CPU seconds of the 15 s S1 run (RK4, 0.5 ms steps, pulses) after compilation.

    Returns
    -------
    dict
        ``sanchez_s1_cpu_s`` (median of >= 5 runs), ``sanchez_s1_steps``,
        ``sanchez_s1_us_per_step`` and ``sanchez_s1_repeats``.
    """
    from neuroarm.scenarios import load_scenario
    from neuroarm.sim import simulate

    sc = load_scenario(SCENARIO)
    s = sc.config.sim

    def once():
        return simulate(sc.plant, sc.controller, sc.reference, t_final=s.t_final, dt=s.dt, q0=s.q0, qd0=s.qd0,
                        method=s.method, control_period=s.control_period, save_every=s.save_every,
                        disturbance=sc.config.disturbance, bound=s.bound)

    repeats = 5 if quick else 11
    cpu = cpu_median(once, repeats)
    steps = int(round(s.t_final / s.dt))
    return {"sanchez_s1_cpu_s": cpu, "sanchez_s1_steps": steps, "sanchez_s1_us_per_step": 1e6 * cpu / steps,
            "sanchez_s1_repeats": repeats}


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(run()))
