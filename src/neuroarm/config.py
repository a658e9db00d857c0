"""Strict configuration models shared by arms, controllers, references and scenarios.

All configuration objects are frozen pydantic models that forbid unknown keys and reject
NaN and infinity.  :func:`format_validation_error` turns pydantic's report into the one-line
messages neuroarm prints ("plant.m2 must be > 0; got -1.0").
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationError

from neuroarm.errors import ConfigError


class StrictModel(BaseModel):
    """Frozen model: unknown keys, NaN and infinity are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)


def _finite_vector(v: tuple[float, ...]) -> tuple[float, ...]:
    for x in v:
        if not math.isfinite(x):
            raise ValueError(f"every entry must be finite; got {x}")
    return v


Vector = Annotated[tuple[float, ...], AfterValidator(_finite_vector)]
"""A tuple of finite floats (TOML array or Python sequence)."""


def per_joint(value: float | tuple[float, ...], n_dof: int, name: str) -> np.ndarray:
    """Broadcast a scalar or a per-joint sequence to a float64 array of shape (n_dof,).

    Raises
    ------
    ConfigError
        If a sequence has the wrong length.
    """
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if arr.size == 1:
        return np.full(n_dof, float(arr[0]))
    if arr.shape != (n_dof,):
        raise ConfigError(f"{name} must have one value per joint ({n_dof}); got {list(arr)}")
    return arr.copy()


def format_validation_error(err: ValidationError, prefix: str = "") -> str:
    """One line per problem: ``prefix.key: message; got value``."""
    lines = []
    for item in err.errors():
        loc = ".".join(str(p) for p in item["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        key = f"{prefix}.{loc}" if prefix and loc else (prefix or loc)
        msg = item["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if item["type"] == "extra_forbidden":
            msg = "unknown key (check the spelling; see the documentation for the allowed keys)"
            lines.append(f"{key}: {msg}")
            continue
        got = item.get("input")
        if isinstance(got, dict):
            lines.append(f"{key}: {msg}")
        else:
            lines.append(f"{key}: {msg}; got {got!r}")
    return "; ".join(lines)


def validate_model(cls: type[BaseModel], data: Any, prefix: str = "") -> Any:
    """Validate ``data`` into ``cls``, raising :class:`ConfigError` with a one-line message."""
    try:
        return cls.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, prefix)) from None
