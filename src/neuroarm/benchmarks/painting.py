"""Benchmark: the reference drawing (spec section 8.7, about 18 s of drawing) from its input
file to canvas.png and metrics.json, without the animation, on a warm engine cache."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path


def bench_painting(controller: str | None = None, gains: str | None = None, warm: bool = True) -> dict:
    """Time one ``paint`` of the reference drawing.

    Parameters
    ----------
    controller, gains : str, optional
        Default: the painting default (nn-b with gains t when available, else computed torque).
    warm : bool
        Run once first so the compiled engine is in the on-disk cache (the timed run still
        starts from a fresh import of nothing but what the first run left loaded).

    Returns
    -------
    dict
        process_wall_s (a new process running the command: imports, engine loaded from the
        cache, files written), wall_s (the same inside a warm process), stage times, simulated drawing time, and the
        headline metrics.
    """
    from neuroarm.painting import paint, reference_drawing_path

    with tempfile.TemporaryDirectory() as tmp:
        if warm:
            paint(reference_drawing_path(), Path(tmp) / "warm", controller=controller, gains=gains,
                  animation=False, write=False)
        stages: dict[str, float] = {}
        mark = [time.perf_counter(), None]

        def progress(stage):
            now = time.perf_counter()
            if mark[1] is not None:
                stages[mark[1]] = now - mark[0]
            mark[:] = [now, stage]

        t0 = time.perf_counter()
        res = paint(reference_drawing_path(), Path(tmp) / "out", controller=controller, gains=gains,
                    animation=False, progress=progress)
        wall = time.perf_counter() - t0
        stages[mark[1]] = time.perf_counter() - mark[0]
        m = res.metrics
        # the user's view: a new process on the warm on-disk cache, input file to files written
        import subprocess
        import sys

        cmd = [sys.executable, "-c", "from neuroarm.painting.cli import app; app()", "paint",
               str(reference_drawing_path()), "--out", str(Path(tmp) / "cli"), "--no-animation", "-q"]
        if controller:
            cmd += ["--controller", controller]
        if gains:
            cmd += ["--gains", gains]
        t1 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        process_wall = time.perf_counter() - t1
        if proc.returncode != 0:
            raise RuntimeError(f"paint command failed: {proc.stderr.strip()}")
    return {"process_wall_s": process_wall, "wall_s": wall, **{f"{k}_s": v for k, v in stages.items()},
            "engine_run_s": res.sim.meta.get("run_wall_time_s"), "drawing_time_s": m["drawing_time_s"],
            "controller": m["controller"], "gains": m["gains"], "hausdorff_mm": m["hausdorff_mm"],
            "mean_error_mm": m["mean_error_mm"], "status": m["status"]}


def run(quick: bool = False) -> dict:
    """Figures for ``neuroarm bench``: the reference drawing with the painting defaults."""
    figures = bench_painting()
    return {"paint_reference_process_wall_s": figures["process_wall_s"],
            "paint_reference_in_process_wall_s": figures["wall_s"],
            "paint_reference_engine_run_s": figures["engine_run_s"],
            "paint_reference_controller": f"{figures['controller']}/{figures['gains']}"}
