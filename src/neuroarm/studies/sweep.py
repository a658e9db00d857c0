"""Sweeps: a scenario run over a product of grids and value lists times random draws.

Run ``i`` of a sweep with ``R`` draws per grid point is grid point ``i // R`` (row-major over
the grid axes in the order given) and draw ``i % R``; every grid point sees the same draws
(common random numbers, so grid points are compared on the same uncertainty).  Runs are cut
into chunks of ``chunk`` consecutive indices; a chunk is one Dask task, run by one worker
process, and comes back as one Arrow table.  The record of a sweep folder is

- ``sweep.toml``: the scenario text, fixed overrides, axes, draws, seed and chunking
  (:meth:`SweepPlan.to_toml`), written before any run;
- ``chunks/chunk-NNNNNN.parquet``: one file per finished chunk, written to a temporary name
  and renamed, so a file that exists is whole.  Resuming reruns the chunks without a file.

Each row holds ``run``, the value of every axis, ``status``, ``message``, every scalar of
``metrics.json`` (``t_final_s`` is the time the run stopped) and ``within_bands`` (the run met
every ``[expected]`` band of its scenario).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Callable

import numpy as np
import tomli_w

from neuroarm.errors import ConfigError
from neuroarm.studies.axes import Assignment, Axis, check_distinct, draw, grid_axis, random_axis, values_axis
from neuroarm.studies.runs import Source, run_metrics

FORMAT = 1
PARSERS = {"grid": grid_axis, "values": values_axis, "random": random_axis}
DEFAULT_DRAWS = 100


def default_chunk(n_runs: int) -> int:
    """About 32 tasks or more, at most 100 runs each: small enough to spread over the workers and
    lose little when killed, large enough that a task's overhead stays a few per cent."""
    return max(1, min(100, math.ceil(n_runs / 32)))


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep runs; depends on nothing but its fields (not on workers or timing)."""

    source: Source
    sets: tuple[str, ...]
    axes: tuple[Axis, ...]
    runs: int
    seed: int
    chunk: int

    @cached_property
    def grid_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if a.kind != "random")

    @cached_property
    def random_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if a.kind == "random")

    @cached_property
    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.grid_axes)

    @property
    def n_runs(self) -> int:
        return int(np.prod(self.grid_shape, dtype=np.int64)) * self.runs

    @property
    def n_chunks(self) -> int:
        return -(-self.n_runs // self.chunk)

    def chunk_runs(self, c: int) -> range:
        return range(c * self.chunk, min((c + 1) * self.chunk, self.n_runs))

    def assignment(self, i: int) -> Assignment:
        """The values of run ``i``."""
        g, j = divmod(i, self.runs)
        index = np.unravel_index(g, self.grid_shape) if self.grid_shape else ()
        values, sets = {}, []
        for axis, k in zip(self.grid_axes, index):
            values[axis.key] = (axis.values[int(k)], axis.texts[int(k)])
            sets += axis.sets(*values[axis.key])
        for axis in self.random_axes:
            v = draw(axis, self.seed, j)
            values[axis.key] = (v, repr(v))
            sets += axis.sets(v, repr(v))
        return Assignment(values, tuple(sets))

    def to_toml(self) -> str:
        return tomli_w.dumps({
            "format": FORMAT, "scenario": self.source.label, "scenario_file": self.source.name,
            "set": list(self.sets), "axes": [{"kind": a.kind, "key": a.key, "spec": a.spec} for a in self.axes],
            "runs": self.runs, "seed": self.seed, "chunk": self.chunk, "n_runs": self.n_runs,
            "scenario_text": self.source.text})

    @classmethod
    def from_toml(cls, text: str) -> "SweepPlan":
        data = tomllib.loads(text)
        if data.get("format") != FORMAT:
            raise ConfigError(f"sweep.toml: format {data.get('format')!r} is not {FORMAT}")
        axes = tuple(PARSERS[a["kind"]](f"{a['key']}={a['spec']}") for a in data["axes"])
        return cls(Source(data["scenario"], data["scenario_file"], data["scenario_text"]), tuple(data["set"]),
                   axes, int(data["runs"]), int(data["seed"]), int(data["chunk"]))


def make_plan(scenario, *, grid=(), values=(), random=(), sets=(), runs=None, seed=0, chunk=None) -> SweepPlan:
    """Parse and check a sweep: every axis value the scenario's loader accepts, or one
    :class:`ConfigError` naming the axis (nothing is run or written)."""
    # the product runs over the grids, then the value lists, each in the order given
    axes = [*(grid_axis(t) for t in grid), *(values_axis(t) for t in values), *(random_axis(t) for t in random)]
    check_distinct(axes)
    if runs is not None and runs < 1:
        raise ConfigError(f"--runs must be >= 1; got {runs}")
    has_random = any(a.kind == "random" for a in axes)
    if runs is not None and runs > 1 and not has_random:
        raise ConfigError(f"--runs {runs} repeats the random draws, but there is no --random axis; "
                          f"add one or leave --runs out")
    if not axes:
        raise ConfigError("a sweep needs at least one --grid, --values or --random axis")
    if chunk is not None and chunk < 1:
        raise ConfigError(f"--chunk must be >= 1; got {chunk}")
    runs = runs or (DEFAULT_DRAWS if has_random else 1)
    n_runs = runs * math.prod(len(a) for a in axes if a.kind != "random")
    plan = SweepPlan(Source.of(scenario), tuple(sets), tuple(axes), runs, int(seed), chunk or default_chunk(n_runs))
    check_plan(plan)
    return plan


def _typical(axis: Axis) -> float:
    d = axis.distribution
    return {"uniform": 0.5 * (d.a + d.b), "normal": d.a, "loguniform": math.sqrt(d.a * d.b)}[d.name]


def check_plan(plan: SweepPlan) -> None:
    """Load the scenario with each grid value and with each distribution's centre."""
    plan.source.load(plan.sets)
    for axis in plan.axes:
        pairs = zip(axis.values, axis.texts) if axis.kind != "random" else [(_typical(axis), repr(_typical(axis)))]
        for value, text in pairs:
            plan.source.check(plan.sets, axis.sets(value, text), f"{axis.option} {axis.text}")


def run_chunk(plan: SweepPlan, c: int):
    """Run chunk ``c`` in this process: one row per run, as a pyarrow Table."""
    rows = []
    for i in plan.chunk_runs(c):
        assignment = plan.assignment(i)
        row, _ = run_metrics(plan.source, [*plan.sets, *assignment.overrides()])
        rows.append({"run": i, **assignment.row(), **row})
    return rows_table(rows)


def rows_table(rows: list[dict]):
    """A pyarrow Table of rows with different key sets (the union of columns, first seen first)."""
    import pyarrow as pa

    columns = {}
    for row in rows:
        for k in row:
            columns.setdefault(k, None)
    return pa.table({k: pa.array([row.get(k) for row in rows]) for k in columns})


# --- the sweep folder -------------------------------------------------------------------------

def chunk_path(out: Path, c: int) -> Path:
    return Path(out) / "chunks" / f"chunk-{c:06d}.parquet"


def finished_chunks(out: Path) -> set[int]:
    folder = Path(out) / "chunks"
    if not folder.is_dir():
        return set()
    return {int(p.stem.split("-")[1]) for p in folder.glob("chunk-*.parquet")}


def write_chunk(out: Path, c: int, table) -> None:
    """Write a chunk's table under a temporary name and rename it: the file appears whole or not."""
    import pyarrow.parquet as pq

    path = chunk_path(out, c)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def prepare_folder(out: Path, plan: SweepPlan, *, resume: bool) -> SweepPlan:
    """Create ``out`` with its ``sweep.toml``, or, resuming, check it and return its plan."""
    out = Path(out)
    manifest = out / "sweep.toml"
    if manifest.is_file():
        if not resume:
            raise ConfigError(f"{out} already holds a sweep; add --resume to finish it, or choose another --out")
        stored = SweepPlan.from_toml(manifest.read_text())
        if plan is not None:
            diff = plan_differences(stored, plan)
            if diff:
                raise ConfigError(f"--resume: {out}/sweep.toml has {diff}; resume with the same arguments "
                                  f"(or with the scenario alone) or choose another --out")
        plan = stored
    else:
        if plan is None:
            raise ConfigError(f"--resume: {out} holds no sweep.toml; there is nothing to resume")
        if out.exists() and any(out.iterdir()):
            raise ConfigError(f"{out} exists and is not a sweep folder; choose another --out")
        out.mkdir(parents=True, exist_ok=True)
        tmp = manifest.with_name(".sweep.toml.tmp")
        tmp.write_text(plan.to_toml())
        os.replace(tmp, manifest)
    (out / "chunks").mkdir(exist_ok=True)
    for stale in (out / "chunks").glob(".chunk-*.tmp"):
        stale.unlink()
    return plan


def plan_differences(stored: SweepPlan, plan: SweepPlan) -> str:
    for name in ("sets", "runs", "seed", "chunk"):
        if getattr(stored, name) != getattr(plan, name):
            return f"{name} = {getattr(stored, name)!r}, not {getattr(plan, name)!r}"
    if [(a.kind, a.key, a.spec) for a in stored.axes] != [(a.kind, a.key, a.spec) for a in plan.axes]:
        return f"the axes {[a.text for a in stored.axes]}, not {[a.text for a in plan.axes]}"
    if stored.source.text != plan.source.text:
        return f"another text of the scenario {stored.source.label!r} (the file changed since)"
    return ""


def run_sweep(plan: SweepPlan, out, *, client=None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None) -> SweepPlan:
    """Run the missing chunks of a sweep into ``out``; return the plan that ran.

    Parameters
    ----------
    plan : SweepPlan or None
        None to resume the plan stored in ``out/sweep.toml``.
    client : distributed.Client, optional
        Where the chunks run; without one they run in this process, one after the other.
    progress : callable, optional
        ``progress(runs_done, runs_total)``, called at the start and after each chunk.
    """
    out = Path(out)
    plan = prepare_folder(out, plan, resume=resume)
    done = finished_chunks(out)
    todo = [c for c in range(plan.n_chunks) if c not in done]
    count = sum(len(plan.chunk_runs(c)) for c in done)
    if progress:
        progress(count, plan.n_runs)
    if client is None:
        for c in todo:
            write_chunk(out, c, run_chunk(plan, c))
            count += len(plan.chunk_runs(c))
            if progress:
                progress(count, plan.n_runs)
        return plan
    from distributed import as_completed

    plan_future = client.scatter(plan, broadcast=True) if todo else None
    futures = {client.submit(run_chunk, plan_future, c, pure=False, key=f"neuroarm-sweep-chunk-{c}-{os.urandom(4).hex()}"): c
               for c in todo}
    try:
        # the tables come with the completions (no round trip per chunk to fetch each one)
        for future, table in as_completed(futures, with_results=True):
            c = futures[future]
            write_chunk(out, c, table)
            future.release()
            count += len(plan.chunk_runs(c))
            if progress:
                progress(count, plan.n_runs)
    finally:
        client.cancel(list(futures))
    return plan


def read_sweep(out):
    """The table of a sweep folder as a pandas DataFrame, one row per finished run, by ``run``.

    Parameters
    ----------
    out : str or Path
        A folder written by ``neuroarm sweep`` (or :func:`run_sweep`).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    if not (out / "sweep.toml").is_file():
        raise ConfigError(f"{out} is not a sweep folder (no sweep.toml)")
    files = sorted((out / "chunks").glob("chunk-*.parquet"))
    if not files:
        import pandas as pd

        return pd.DataFrame({"run": pd.Series([], dtype="int64")})
    table = pa.concat_tables([pq.read_table(f) for f in files], promote_options="permissive")
    frame = table.to_pandas()
    return frame.sort_values("run", kind="stable").reset_index(drop=True)
