"""The scenario file schema: one paper figure or baseline run as data."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator, model_validator

from neuroarm.config import StrictModel, Vector, validate_model
from neuroarm.disturbances import DisturbanceTerm, ParameterChange
from neuroarm.errors import ConfigError


# built-in plant types whose modules are imported on first use (heavy optional dependencies)
LAZY_PLANTS = {"urdf": "neuroarm.plants.serial"}


def plant_class(kind: str):
    """The registered plant class of ``[plant] type = kind`` (built-ins and plugins)."""
    import importlib

    import neuroarm.plants  # noqa: F401  (registers the built-in plants)
    from neuroarm.plants.base import PLANTS
    from neuroarm.plugins import load_plugins

    load_plugins()
    if kind not in PLANTS and kind in LAZY_PLANTS:
        try:
            importlib.import_module(LAZY_PLANTS[kind])
        except ImportError as err:
            raise ConfigError(f"plant.type = {kind!r} needs an optional dependency: {err} "
                              f"(pip install 'neuroarm[{kind}]')") from None
    if kind not in PLANTS:
        raise ConfigError(f"plant.type: unknown plant {kind!r}; choose one of {', '.join(sorted(PLANTS))} "
                          f"(or load a plugin with --import MODULE)")
    return PLANTS[kind]


class PlantChanges(StrictModel):
    """The key every ``[plant]`` table has whatever its ``type``.

    Parameters
    ----------
    changes : list of ParameterChange
        Plant parameters set to new values during the run (``[[plant.changes]]`` tables).
    """

    units: ClassVar[dict[str, str]] = {"changes": "-"}

    changes: tuple[ParameterChange, ...] = ()


class PlantSection(PlantChanges):
    """``[plant]``: a tagged union on ``type`` (default ``"two_link"``, the presets: ``preset =
    "..."`` plus overrides) over the registered plant classes, and its scheduled ``changes``.

    The keys other than ``type`` and ``changes`` belong to the plant class; they are validated
    by :meth:`arm`, with errors named ``plant.KEY``.

    Parameters
    ----------
    type : str
        The plant class: ``"two_link"`` (the presets) or ``"urdf"`` (a serial arm from its URDF).
    """

    model_config = {**StrictModel.model_config, "extra": "allow"}
    units: ClassVar[dict[str, str]] = {"type": "-"}

    type: str = "two_link"

    def table(self, base_dir=None) -> dict:
        """The plant class's keys, with its file keys (the class's ``path_fields``, e.g. a URDF
        ``path``) made absolute against ``base_dir`` (the scenario file's folder)."""
        data = {"type": self.type, **(self.model_extra or {})}
        return resolve_paths(plant_class(self.type), data, base_dir)

    def arm(self, base_dir=None):
        """The plant object (raises ConfigError naming ``plant.KEY`` on a bad value); relative
        file keys are read against ``base_dir`` (default the current folder)."""
        return validate_model(plant_class(self.type), self.table(base_dir), "plant")


def resolve_paths(cls, data: dict, base_dir) -> dict:
    """``data`` with the entries of ``cls.path_fields`` that are relative paths joined to ``base_dir``."""
    from pathlib import Path

    if base_dir is None:
        return data
    out = dict(data)
    for key in getattr(cls, "path_fields", ()):
        value = out.get(key)
        if isinstance(value, str) and not Path(value).expanduser().is_absolute():
            out[key] = str(Path(base_dir) / value)
    return out


class SimSection(StrictModel):
    """``[sim]``: horizon, step, integrator and initial state.

    Parameters
    ----------
    t_final : float
        Horizon, s (a whole number of steps ``dt``).
    dt : float
        Integration step, s (the largest internal step of the stiff methods).
    method : {"rk4", "euler", "lsoda", "radau", "bdf"}
        Fixed-step RK4 or Euler (compiled), or a stiff solver of scipy.
    control_period : float, optional
        Sampled control: the control law is evaluated every ``control_period`` s (a whole
        number of steps) and its torque held; none evaluates it at every stage.
    save_every : int
        Log every ``save_every``-th step.
    q0, qd0 : (n,) floats, optional
        Initial joint angles (rad) and velocities (rad/s); default the reference at t = 0.
    bound : float
        A run whose state leaves ``|x| <= bound`` stops with status diverged.
    log_states : {"norms", "all"}, optional
        Log the norm of each part of the controller state, or every state; default the
        controller's choice (norms where its diagnostics need no more: the CMAC, the Lewis NN).
    """

    units: ClassVar[dict[str, str]] = {"t_final": "s", "dt": "s", "method": "-", "control_period": "s",
        "save_every": "-", "q0": "rad", "qd0": "rad/s", "bound": "state units", "log_states": "-"}

    t_final: float = Field(gt=0, description="s")
    dt: float = Field(gt=0, description="s")
    method: Literal["rk4", "euler", "lsoda", "radau", "bdf"] = "rk4"
    control_period: float | None = Field(default=None, gt=0)
    save_every: int = Field(default=1, ge=1)
    q0: Vector | None = None
    qd0: Vector | None = None
    bound: float = Field(default=1e6, gt=0)
    log_states: Literal["norms", "all"] | None = None


class MetricsSection(StrictModel):
    """``[metrics]``: the evaluation windows of ``rms_error_rad`` and ``max_error_rad``.

    Parameters
    ----------
    rms_window, max_window : [t0, t1], optional
        Time window of the RMS and of the largest tracking error, s; default the whole run.
    """

    units: ClassVar[dict[str, str]] = {"rms_window": "s", "max_window": "s"}

    rms_window: Vector | None = None
    max_window: Vector | None = None

    @field_validator("rms_window", "max_window")
    @classmethod
    def _window(cls, v):
        if v is not None and (len(v) != 2 or v[0] > v[1] or v[0] < 0):
            raise ValueError(f"a window is [t0, t1] with 0 <= t0 <= t1 (s); got {list(v)}")
        return v


class Scenario(StrictModel):
    """A whole scenario file.

    Parameters
    ----------
    id : str
        Stable scenario id, ``study/name``.
    description : str
        One line shown by ``neuroarm list``.
    source : table of strings
        Where the set-up comes from (paper, figure, specification section).
    plant : table
        The arm (``[plant]``, chosen by ``type``, default ``"two_link"``).
    controller : table
        The control law (``[controller]``, chosen by ``type``).
    reference : table
        The desired trajectory (``[reference]``, chosen by ``type``).
    disturbance : list of tables
        External torque terms (``[[disturbance]]``, chosen by ``type``).
    sim : table
        Integration settings (``[sim]``).
    metrics : table
        Metric windows (``[metrics]``).
    expected : table
        Bands the metrics must fall in: ``metric = [lo, hi]`` (per joint or one for all), or a
        value a string or boolean metric must equal.

    ``controller`` and ``reference`` stay tables here; :func:`neuroarm.scenarios.build` turns
    them into objects through the registries, so new controller types need no schema change.
    """

    units: ClassVar[dict[str, str]] = {"id": "-", "description": "-", "source": "-", "plant": "-", "controller": "-",
        "reference": "-", "disturbance": "-", "sim": "-", "metrics": "-", "expected": "-", "overrides": "-"}

    id: str
    description: str = ""
    source: dict[str, str] = {}
    plant: PlantSection
    controller: dict[str, Any]
    reference: dict[str, Any]
    disturbance: tuple[DisturbanceTerm, ...] = ()
    sim: SimSection
    metrics: MetricsSection = MetricsSection()
    expected: dict[str, Any] = {}
    overrides: dict[str, Any] = Field(default={}, description="the --set values this file was written with "
                                      "(already applied above; informative)")

    @model_validator(mode="after")
    def _types(self):
        from neuroarm.plugins import load_plugins

        load_plugins()  # outside components are selected by their type names
        for name in ("controller", "reference"):
            if "type" not in getattr(self, name):
                raise ValueError(f"[{name}] needs a 'type' key")
        return self
