"""``neuroarm sweep`` and ``neuroarm tune``: the study commands, as typer functions.

The core's command line registers them; they import Dask, Optuna and pandas only when run.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from neuroarm.errors import ConfigError

_SCENARIO = typer.Argument(..., help="scenario id (see 'neuroarm list') or a .toml file")
_SET = typer.Option(None, "--set", help="fixed override KEY=VALUE applied to every run, repeatable")
_WORKERS = typer.Option(None, "--workers", help="worker processes of the local cluster (default: one per core)")
_SCHEDULER = typer.Option(None, "--scheduler", help="address of a running Dask scheduler, e.g. tcp://HOST:8786")


def _require_scale() -> None:
    missing = []
    for name in ("dask", "distributed", "pyarrow", "pandas", "optuna"):
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise ConfigError(f"studies need {', '.join(missing)}: pip install 'neuroarm[scale]'")


REFRESH_PER_S = 2
"""Redraws of the progress bar per second (rich's default of 10 takes 2 % of a core from the runs)."""


def _progress_bar(label: str):
    """A rich progress bar on stderr: runs done, runs per second and time left."""
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)
    from rich.text import Text

    class Rate(ProgressColumn):
        def render(self, task):
            speed = task.finished_speed or task.speed
            return Text(f"{speed:.3g} {label}/s" if speed else f"- {label}/s")

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), Rate(),
                    TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                    console=Console(stderr=True), disable=not sys.stderr.isatty(), refresh_per_second=REFRESH_PER_S)


class _Tracker:
    """``progress(done, total)`` for the library, drawn as a rich task."""

    def __init__(self, progress, label: str):
        self._p, self._label, self._task = progress, label, None

    def __call__(self, done: int, total: int) -> None:
        if self._task is None:
            self._task = self._p.add_task(self._label, total=total, completed=done)
        else:
            self._p.update(self._task, completed=done)


def sweep_command(
        scenario: str = _SCENARIO,
        grid: Optional[List[str]] = typer.Option(None, "--grid", help="KEY=START:STOP:N, N evenly spaced values"),
        values: Optional[List[str]] = typer.Option(None, "--values", help="KEY=V1,V2,... listed values"),
        random: Optional[List[str]] = typer.Option(None, "--random",
                                                   help="KEY=uniform(A,B), normal(M,S) or loguniform(A,B)"),
        runs: Optional[int] = typer.Option(None, "--runs", help="random draws per grid point (default 100)"),
        seed: int = typer.Option(0, "--seed", help="seed of the random draws"),
        set_: Optional[List[str]] = _SET,
        out: Path = typer.Option(Path("results/sweep"), "--out", help="sweep folder"),
        workers: Optional[int] = _WORKERS,
        scheduler: Optional[str] = _SCHEDULER,
        resume: bool = typer.Option(False, "--resume", help="finish the chunks missing in --out"),
        chunk: Optional[int] = typer.Option(None, "--chunk", help="runs per task (default: about 32 tasks, "
                                                                  "at most 100 runs each)")) -> None:
    """Run a scenario over grids, value lists and random draws on Dask; Parquet table and report.md in --out."""
    from neuroarm.studies.cluster import check_choice

    _require_scale()
    check_choice(workers, scheduler)
    from neuroarm.studies.sweep import SweepPlan, make_plan, run_sweep

    if resume and not (grid or values or random):
        manifest = out / "sweep.toml"
        if not manifest.is_file():
            raise ConfigError(f"--resume: {out} holds no sweep.toml; there is nothing to resume")
        plan = SweepPlan.from_toml(manifest.read_text())
        if plan.source.label != scenario:
            raise ConfigError(f"--resume: {out} is a sweep of {plan.source.label!r}, not {scenario!r}")
    else:
        plan = make_plan(scenario, grid=grid or (), values=values or (), random=random or (), sets=set_ or (),
                         runs=runs, seed=seed, chunk=chunk)
    from neuroarm.studies.cluster import open_client
    from neuroarm.studies.sweep_report import write_report

    with open_client(workers, scheduler) as client, _progress_bar("runs") as bar:
        plan = run_sweep(plan, out, client=client, resume=resume, progress=_Tracker(bar, "sweep"))
    report, counts = write_report(out)
    summary = ", ".join(f"{n} {status}" for status, n in counts.items())
    typer.echo(f"{plan.source.label}: {plan.n_runs} runs ({summary}) -> {report}")


def tune_command(
        scenario: str = _SCENARIO,
        param: Optional[List[str]] = typer.Option(None, "--param", help="KEY=LOW:HIGH or KEY=LOW:HIGH:log, repeatable"),
        objective: str = typer.Option("rms_error_rad", "--objective",
                                      help="metrics.json figure to minimise (rms_error_rad: sum over joints; "
                                           "rms_error_rad.1: joint 1)"),
        constraint: Optional[List[str]] = typer.Option(None, "--constraint", help="METRIC<=VALUE or METRIC>=VALUE"),
        trials: int = typer.Option(50, "--trials", help="complete trials the study ends with"),
        storage: Optional[str] = typer.Option(None, "--storage", help="Optuna storage URL "
                                              "(default sqlite:///OUT/study.db)"),
        sampler: str = typer.Option("tpe", "--sampler", help="tpe or cmaes"),
        seed: int = typer.Option(0, "--seed", help="seed of the sampler and of the robust draws"),
        robust: Optional[List[str]] = typer.Option(None, "--robust", help="uncertain KEY=uniform(A,B), "
                                                   "normal(M,S) or loguniform(A,B), repeatable"),
        robust_runs: Optional[int] = typer.Option(None, "--robust-runs", help="draws per trial (default 10)"),
        robust_quantile: float = typer.Option(1.0, "--robust-quantile",
                                              help="score = this quantile over the draws (1: the worst)"),
        set_: Optional[List[str]] = _SET,
        out: Path = typer.Option(Path("results/tune"), "--out", help="output folder"),
        workers: Optional[int] = _WORKERS,
        scheduler: Optional[str] = _SCHEDULER) -> None:
    """Tune scenario values with Optuna on Dask; best.toml, plots and report.md in --out."""
    from neuroarm.studies.cluster import check_choice

    _require_scale()
    check_choice(workers, scheduler)
    from neuroarm.studies.tune import make_tune_plan

    plan = make_tune_plan(scenario, params=param or (), objective=objective, constraints=constraint or (),
                          robust=robust or (), robust_runs=robust_runs, robust_quantile=robust_quantile,
                          trials=trials, sampler=sampler, seed=seed, sets=set_ or ())
    from neuroarm.studies.cluster import open_client
    from neuroarm.studies.tune import run_tune, write_best
    from neuroarm.studies.tune_report import write_tune_report

    out.mkdir(parents=True, exist_ok=True)
    url = storage or f"sqlite:///{out / 'study.db'}"
    with open_client(workers, scheduler) as client, _progress_bar("trials") as bar:
        study = run_tune(plan, url, client=client, progress=_Tracker(bar, "tune"))
    best = write_best(out, plan, study)
    report = write_tune_report(out, plan, study, best)
    if best is None:
        typer.echo(f"{plan.source.label}: no trial finished ok within the constraints -> {report}")
        return
    from neuroarm.studies.tune import best_trial

    t = best_trial(study)
    values = ", ".join(f"{k} = {v:.6g}" for k, v in t.params.items())
    typer.echo(f"{plan.source.label}: best {plan.objective} = {t.value:.6g} at {values} (trial {t.number}) "
               f"-> {best}, {report}")
