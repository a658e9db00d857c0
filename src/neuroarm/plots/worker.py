"""Drawing the figures of ``neuroarm run`` in a second process, on the second core.

``neuroarm run`` starts the worker (``python -m neuroarm.plots.worker``) before it loads its
scenario.  The worker imports matplotlib while the run imports the engine and simulates, then
reads one JSON line from stdin, ``{"signals": "<file.npz>", "out": "<folder>", "title": "..."}``,
draws :func:`neuroarm.plots.figures.run_figures` from the :class:`RunSignals` file and exits 0;
on failure it exits 1 with a one-line reason on stderr.  Meanwhile the run writes
trajectory.csv and metrics.json.  The two halves take about as long, so the figures cost little
wall time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


class FigureProcess:
    """A started worker; use as a context manager (the worker is stopped on exit).

    Nothing here imports matplotlib: the worker does.
    """

    def __init__(self):
        self._submitted = False
        self._failure = ""
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "neuroarm.plots.worker"], stdin=subprocess.PIPE,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        except OSError as err:  # no second process here: the run draws its figures itself
            self._proc = None
            self._failure = f"figure process not started: {err}"

    def submit(self, signals_file: Path, out_dir: Path, title: str) -> None:
        """Hand the worker its one job: draw the figures of ``signals_file`` into ``out_dir``."""
        job = {"signals": str(signals_file), "out": str(out_dir), "title": title}
        if self._proc is None:
            return
        try:
            self._proc.stdin.write(json.dumps(job) + "\n")
            self._proc.stdin.close()
            self._submitted = True
        except OSError:  # the worker is gone; wait() reports it
            pass

    def wait(self) -> str:
        """Block until the worker ends; ``""`` when it drew the figures, else why it did not."""
        if self._proc is None:
            return self._failure
        err = self._proc.stderr.read()
        self._proc.wait()
        if self._submitted and self._proc.returncode == 0:
            return ""
        lines = (err or "").strip().splitlines()
        return lines[-1] if lines else f"figure process exited with status {self._proc.returncode}"

    def __enter__(self) -> "FigureProcess":
        return self

    def __exit__(self, *exc) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()


def main() -> int:
    from neuroarm.plots.figures import RunSignals, run_figures  # matplotlib: loaded while the run simulates

    line = sys.stdin.readline()
    if not line:  # the run ended without figures to draw
        return 0
    job = json.loads(line)
    run_figures(RunSignals.load(job["signals"]), job["out"], title=job["title"])
    return 0


if __name__ == "__main__":
    try:
        status = main()
    except Exception as err:  # one line for the parent, which then draws the figures itself
        print(f"{type(err).__name__}: {err}", file=sys.stderr)
        status = 1
    sys.stderr.flush()
    os._exit(status)  # the figures are closed files by now; skip the interpreter's slow teardown
