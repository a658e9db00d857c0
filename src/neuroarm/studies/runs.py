"""One run of a study: the scenario as shipped text, its overrides, and its row of figures.

A study carries its scenario's TOML text rather than a path, so that workers on other machines
run exactly what the client read, and a study folder can be repeated after the file has changed.
The row of a run is every scalar of ``metrics.json`` (lists per joint as ``key.1``, ``key.2``,
nested tables as ``table.key``), so a figure added to the metrics appears in studies unasked.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from neuroarm.errors import ConfigError, NeuroarmError

_FILES: dict[tuple[str, str], Path] = {}
_TEMPLATES: dict[tuple[str, str], object] = {}
"""This process's copies of the scenario files its studies run, and their templates, by
(file name, text)."""


@dataclass(frozen=True)
class Source:
    """A scenario as given on the command line (``label``), its file name and its text."""

    label: str
    name: str
    text: str

    @classmethod
    def of(cls, scenario: str | Path) -> "Source":
        from neuroarm.scenarios import scenario_path

        path = Path(scenario)
        if path.suffix != ".toml" and not path.exists():
            path = scenario_path(str(scenario))
        elif not path.is_file():
            raise ConfigError(f"scenario file {str(path)!r} does not exist")
        return cls(str(scenario), path.name, path.read_text())

    def path(self) -> Path:
        """This process's copy of the scenario file (written once per process)."""
        key = (self.name, self.text)
        path = _FILES.get(key)
        if path is None or not path.is_file():
            folder = Path(tempfile.mkdtemp(prefix="neuroarm-study-"))
            path = folder / self.name
            path.write_text(self.text)
            _FILES[key] = path
        return path

    def template(self):
        """This process's :class:`~neuroarm.scenarios.loader.ScenarioTemplate` of the scenario
        file: its text parsed once, and its sections kept as validated and built for the next
        loads."""
        from neuroarm.scenarios.loader import ScenarioTemplate

        path = self.path()
        template = _TEMPLATES.get((self.name, self.text))
        if template is None or template.path != path:
            template = _TEMPLATES[(self.name, self.text)] = ScenarioTemplate(path, self.text)
        return template

    def load(self, overrides=()):
        """The scenario with ``--set`` overrides applied: what
        :func:`neuroarm.scenarios.load_scenario` gives for its file, reusing what the overrides
        leave as in an earlier load of this process."""
        return self.template().load(list(overrides))

    def check(self, overrides, assignments: list[str], given_as: str) -> None:
        """Load with a study's own ``assignments`` (one axis's keys) on top of ``overrides``.

        A refusal is a ConfigError naming ``given_as`` (the option the value came from) and the
        scenario file the value does not fit, not the ``--set`` the study made of it."""
        try:
            self.load([*overrides, *assignments])
        except ConfigError as err:
            msg = str(err)
            for own in (f"--set {a}: " for a in assignments):
                if msg.startswith(own):
                    msg = f"{self.name}: {msg[len(own):]}"
                    break
            raise ConfigError(f"{given_as}: {msg}") from None


def _skipped(key: str) -> bool:
    # the scenario id is the study's, wall times differ from run to run
    return key == "scenario" or key.endswith("wall_time_s")


def flatten(metrics: dict, prefix: str = "") -> dict:
    """Every scalar of a metrics dict under a dotted name: lists per joint (``rms_error_rad.1``),
    tables by key (``state_norm_max.W``), lists of strings joined by ``"; "``."""
    out = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if not prefix and _skipped(key):
            continue
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        elif isinstance(value, (list, tuple)):
            if all(isinstance(v, str) for v in value):
                out[name] = "; ".join(value)
            else:
                out.update(flatten({str(i): v for i, v in enumerate(value, 1)}, name + "."))
        else:
            out[name] = value
    return out


_LOOP = {"s": 0.0, "runs": 0}


def loop_time(reset: bool = False) -> tuple[float, int]:
    """Wall time this process's study runs spent inside the compiled loop (the sum of their
    ``run_wall_time_s``), s, and how many runs, since the process started or the last reset."""
    out = (_LOOP["s"], _LOOP["runs"])
    if reset:
        _LOOP.update(s=0.0, runs=0)
    return out


def simulate_run(loaded):
    """Simulate one run of a study: ``(result, metrics)`` of
    :func:`neuroarm.scenarios.run_scenario` with no rows stored: a study keeps the figures,
    accumulated in the compiled loop, which equal those of a logged run bit for bit."""
    from neuroarm.scenarios import run_scenario

    return run_scenario(loaded, keep_logs=False)


def run_metrics(source: Source, overrides) -> tuple[dict, dict | None]:
    """Run the scenario with ``overrides``; the flat row and the nested metrics (None if invalid).

    A configuration the loader refuses (a drawn mass below zero, a gain the design rejects) is
    the run's outcome, status ``invalid`` with the message, not the study's failure.
    """
    from neuroarm.scenarios import check_expected

    try:
        loaded = source.load(overrides)
        result, metrics = simulate_run(loaded)
    except NeuroarmError as err:
        return {"status": "invalid", "message": str(err)}, None
    _LOOP["s"] += result.meta.get("run_wall_time_s", 0.0)
    _LOOP["runs"] += 1
    row = flatten(metrics)
    expected = loaded.config.expected
    row["within_bands"] = bool(expected) and not check_expected(metrics, expected)
    return row, metrics


def metric_value(row: dict, key: str) -> float:
    """A figure of a flat row: ``key`` itself, or the sum over joints of ``key.1``, ``key.2``, ...

    NaN when the run has no such figure (an invalid run) or its value is missing."""
    if key in row:
        value = row[key]
    else:
        parts = [row[k] for k in sorted(row) if k.startswith(key + ".") and k[len(key) + 1:].isdigit()]
        if not parts:
            return math.nan
        value = math.fsum(float("nan") if v is None else v for v in parts)
    try:
        return float("nan") if value is None else float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"metric {key!r} is not a number (it is {value!r})") from None


def metric_keys(row: dict) -> list[str]:
    """The names :func:`metric_value` accepts for a row: every numeric column and every
    per-joint group (``rms_error_rad`` for ``rms_error_rad.1``, ``rms_error_rad.2``)."""
    keys = set()
    for k, v in row.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            keys.add(k)
            head, _, tail = k.rpartition(".")
            if head and tail.isdigit():
                keys.add(head)
    return sorted(keys)
