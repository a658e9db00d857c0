"""Shared fixtures and helpers of the core tests."""

from __future__ import annotations

import numpy as np
import pytest

from neuroarm.plants import arm_from_preset

PRESET_NAMES = ("lewis-2link", "cicese-2link", "painter-2dof")

LOGGED = ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tau_d", "xc", "x_stop")


@pytest.fixture
def rng():
    """A seeded generator: every test draws the same numbers on every run."""
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def lewis():
    return arm_from_preset("lewis-2link")


@pytest.fixture(scope="session")
def cicese():
    return arm_from_preset("cicese-2link")


@pytest.fixture(scope="session")
def painter():
    return arm_from_preset("painter-2dof")


@pytest.fixture
def registries():
    """Components a test registers (controllers, plants, presets, references) are gone after it:
    the scenario reference and the schema describe the built-in ones."""
    from neuroarm.controllers.base import CONTROLLERS
    from neuroarm.plants.base import PLANTS
    from neuroarm.plants.two_link import PRESETS
    from neuroarm.references.models import REFERENCES

    tables = (CONTROLLERS, PLANTS, PRESETS, REFERENCES)
    saved = [dict(t) for t in tables]
    yield
    for table, before in zip(tables, saved):
        table.clear()
        table.update(before)


def _logged(result) -> dict[str, np.ndarray]:
    """Every logged array of a result by name, the logged state norms (``norm_<name>``) included."""
    out = {name: getattr(result, name) for name in LOGGED}
    out.update({f"norm_{k}": v for k, v in (result.state_norms or {}).items()})
    return out


def max_abs_diff(a, b) -> float:
    """Largest absolute difference over every logged array of two results, the state norms
    included (inf if shapes or names differ)."""
    worst = 0.0
    la, lb = _logged(a), _logged(b)
    if la.keys() != lb.keys():
        return np.inf
    for name, x in la.items():
        y = lb[name]
        if x.shape != y.shape:
            return np.inf
        if x.size:
            worst = max(worst, float(np.max(np.abs(x - y))))
    return worst


def assert_identical(a, b, *, norms: bool = True) -> None:
    """Every logged array (with ``norms``, the state norms too) and the accumulated metrics bit
    for bit equal, and the same status.  ``norms=False`` for controllers that declare different
    state blocks (the metrics then differ in their state norms)."""
    assert a.status == b.status
    assert a.t_stop == b.t_stop
    la, lb = (_logged(a), _logged(b)) if norms else ({k: getattr(r, k) for k in LOGGED} for r in (a, b))
    assert la.keys() == lb.keys()
    for name, x in la.items():
        assert np.array_equal(x, lb[name]), name
    assert (a.accumulated is None) == (b.accumulated is None)
    if a.accumulated is not None and norms:
        assert np.array_equal(a.accumulated.acc, b.accumulated.acc, equal_nan=True), "accumulated metrics"


def windows(t0: float, t1: float) -> list[str]:
    """``--set`` values narrowing both metric windows to [t0, t1] s.

    The shipped scenarios measure over windows such as [10, 20] s; a run cut to a short horizon
    must measure within it (a window left with fewer than 2 samples is refused)."""
    return [f"metrics.rms_window=[{t0!r}, {t1!r}]", f"metrics.max_window=[{t0!r}, {t1!r}]"]


def short_run(t_final: float, t0: float = 0.0) -> list[str]:
    """``--set`` values of a run cut to ``t_final`` s, measured over [t0, t_final] s."""
    return [f"sim.t_final={t_final!r}", *windows(t0, t_final)]


def set_args(overrides) -> list[str]:
    """The command-line form of ``--set`` values: ``["--set", a, "--set", b, ...]``."""
    return [arg for a in overrides for arg in ("--set", a)]
