"""What each figure of ``neuroarm bench`` measures, and its unit (the text output; ``--json``
prints the bare numbers under the same keys)."""

from __future__ import annotations

# key -> (unit, description); CPU times are medians after a warm-up (compilation excluded)
FIGURES: dict[str, tuple[str, str]] = {
    "single_run_cpu_s": ("s", "CPU time of one 20 s run of baseline/ct-lewis-bench (computed torque, RK4, 1 kHz)"),
    "batch_steps_per_s": ("steps/s", "throughput of 1,000 runs with m2 ~ U[2.3, 4.0] kg on every core"),
    "first_run_s": ("s", "wall time of a fresh process with an empty engine cache (compilation included)"),
    "kim_lewis_fig6b_cmac_cpu_s": ("s", "CPU time of Kim & Lewis Fig. 6(b): CMAC controller, 20 s at 1 ms"),
    "kim_lewis_fig4b_octc_cpu_s": ("s", "CPU time of Kim & Lewis Fig. 4(b): OCTC, 20 s at 1 ms"),
    "sanchez_s1_cpu_s": ("s", "CPU time of Sanchez et al. S1: recurrent identifier and control, 15 s at 0.5 ms"),
    "sanchez_s1_steps": ("steps", "integration steps of that run"),
    "sanchez_s1_us_per_step": ("us", "CPU time per step of that run"),
    "sanchez_s1_repeats": ("runs", "repetitions behind the Sanchez median"),
    "painter_nnb_t_e2_10s_rk4_cpu_s": ("s", "CPU time of the painter arm, NN(b) gains T, E2, 10 s, RK4 at 0.2 ms"),
    "painter_fat_t_e2_10s_rk4_cpu_s": ("s", "CPU time of the painter arm, FAT gains T, E2, 10 s, RK4 at 0.2 ms"),
    "painter_nnb_t_e2_10s_1khz_cpu_s": ("s", "the NN(b) run with 1 kHz sampled control"),
    "paint_reference_process_wall_s": ("s", "wall time of 'neuroarm paint' on the reference drawing, new process"),
    "paint_reference_in_process_wall_s": ("s", "the same drawing painted in this process (warm imports)"),
    "paint_reference_engine_run_s": ("s", "its closed-loop simulation alone"),
    "paint_reference_controller": ("", "controller/gains the painting figures used"),
    "study_workers": ("processes", "workers of the local Dask cluster of the study figures"),
    "sweep_wall_s": ("s", "neuroarm sweep of 1,000 runs of baseline/ct-lewis-bench, m2 ~ U[2.3, 4.0] kg, warm cluster"),
    "batch_wall_s": ("s", "simulate_batch of the same 1,000 runs (final states only), every core"),
    "sweep_overhead_ratio": ("", "sweep wall / simulate_batch wall (Dask, scenario loading, figures in the loop, Parquet)"),
    "sweep_runs": ("runs", "runs behind the sweep figures"),
    "monte_carlo_fig6b_runs": ("runs", "runs of the kim-lewis-2000/fig6b Monte Carlo (m2, fc, disturbance)"),
    "monte_carlo_fig6b_runs_per_s": ("runs/s", "its throughput on the local cluster"),
    "monte_carlo_fig6b_10000_projected_s": ("s", "projected wall time of 10,000 such runs"),
    "batch_threads": ("threads", "threads of that simulate_batch (as many as the cluster has workers)"),
    "batch_run_ms_per_core": ("ms", "simulate_batch wall per run and thread"),
    "sweep_run_ms": ("ms", "one run of the sweep as it makes it (load, prepare, the loop with its figures), in-process"),
    "sweep_engine_only_run_ms": ("ms", "that run's compiled loop alone (no figures, no rows)"),
    "sweep_cpu_ratio": ("", "CPU time of the sweep (client, scheduler, workers) / that of simulate_batch"),
    "sweep_loop_share": ("", "share of the workers' wall time the sweep's runs spent inside the compiled loop"),
    "monte_carlo_fig6b_loop_share": ("", "the same share in the Monte Carlo"),
    "monte_carlo_fig6b_run_ms": ("ms", "one run of the Monte Carlo as the sweep makes it, in-process"),
    "monte_carlo_fig6b_engine_only_run_ms": ("ms", "that run's compiled loop alone (no figures, no rows)"),
    "paint_picture_1200x800_process_wall_s": ("s", "wall time of 'neuroarm paint' on a 1200 x 800 px line drawing, "
                                                   "new process"),
    "paint_picture_1200x800_peak_rss_mb": ("MB", "peak resident memory of that process"),
    "paint_picture_1200x800_drawing_time_s": ("s", "simulated time the arm takes to draw that picture"),
    "versions": ("", "package versions of the measurement"),
}


def _value(value, unit: str) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k} {v}" for k, v in value.items())
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    text = f"{value:.4g}" if isinstance(value, float) else f"{value:,}"
    return f"{text} {unit}".rstrip()


def describe(figures: dict) -> str:
    """One line per figure: description, value and unit (keys without a description show
    the key itself)."""
    lines = []
    for key, value in figures.items():
        unit, text = FIGURES.get(key, ("", key))
        lines.append(f"{text + ':':88s} {_value(value, unit)}")
    return "\n".join(lines)
