"""Sweep axes and uncertain parameters: parsing the command-line forms and drawing values.

``--grid KEY=START:STOP:N``, ``--values KEY=V1,V2,...`` and ``--random KEY=DIST(A,B)`` (with
``DIST`` one of ``uniform``, ``normal``, ``loguniform``) each name a key that ``--set`` reaches.
A random value depends only on (seed, draw index, key) through :class:`numpy.random.SeedSequence`,
so a study gives the same numbers whatever the number of workers, the chunking or the order
in which the draws are made, and adding an axis leaves the other axes' draws unchanged.

One axis may move several keys together: ``KEY1,KEY2=...`` gives every key the same value
(one disturbance amplitude on both joints), and ``KEY*F`` gives that key F times the value
(``plant.m1*0.1,plant.m2*0.05=uniform(0.7,1.3)``: both masses scaled by one drawn factor).
The axis's column in a table is the whole key text.
"""

from __future__ import annotations

import math
import re
import zlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from neuroarm.errors import ConfigError
from neuroarm.scenarios.loader import parse_value

DISTRIBUTIONS = ("uniform", "normal", "loguniform")
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*$")
_TARGET = re.compile(r"^([^*]+?)\s*(?:\*\s*(\S+))?$")
_DIST = re.compile(r"^\s*([A-Za-z_]+)\s*\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)\s*$")


def value_text(value) -> str:
    """The ``--set`` text of a value: floats by their shortest exact ``repr``, so that
    ``--set KEY=<text>`` gives back the same float bit for bit."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


def _split_assignment(option: str, text: str) -> tuple[str, str]:
    if "=" not in text:
        raise ConfigError(f"{option} expects KEY=...; got {text!r}")
    key, spec = (s.strip() for s in text.split("=", 1))
    split_targets(option, text, key)
    return key, spec


def split_targets(option: str, text: str, key: str) -> tuple[tuple[str, float | None], ...]:
    """The keys an axis sets, each with its factor (None: the value itself), from
    ``KEY`` or ``KEY1[*F1],KEY2[*F2],...``."""
    targets = []
    for part in key.split(","):
        m = _TARGET.match(part.strip())
        name = m.group(1).strip() if m else part.strip()
        if not _KEY.match(name):
            raise ConfigError(f"{option} {text!r}: {name!r} is not a dotted key such as plant.m2")
        factor = None if m.group(2) is None else _number(option, text, f"the factor of {name}", m.group(2))
        targets.append((name, factor))
    names = [n for n, _ in targets]
    if len(set(names)) != len(names):
        raise ConfigError(f"{option} {text!r}: a key is named twice in {key!r}")
    return tuple(targets)


def _number(option: str, text: str, what: str, raw: str) -> float:
    try:
        value = float(raw)
    except ValueError:
        raise ConfigError(f"{option} {text!r}: {what} must be a number; got {raw!r}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{option} {text!r}: {what} must be finite; got {raw!r}")
    return value


def _split_list(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i].strip())
            start = i + 1
    parts.append(text[start:].strip())
    return parts


@dataclass(frozen=True)
class Distribution:
    """A one-dimensional distribution ``uniform(a, b)``, ``normal(mean, std)`` or ``loguniform(a, b)``."""

    name: str
    a: float
    b: float

    @classmethod
    def parse(cls, option: str, text: str, spec: str) -> "Distribution":
        m = _DIST.match(spec)
        if not m:
            raise ConfigError(f"{option} {text!r}: expected uniform(A,B), normal(M,S) or loguniform(A,B); "
                              f"got {spec!r}")
        name = m.group(1)
        if name not in DISTRIBUTIONS:
            raise ConfigError(f"{option} {text!r}: unknown distribution {name!r}; use one of "
                              f"{', '.join(DISTRIBUTIONS)}")
        a = _number(option, text, "the first parameter", m.group(2))
        b = _number(option, text, "the second parameter", m.group(3))
        if name == "normal" and b < 0:
            raise ConfigError(f"{option} {text!r}: the standard deviation must be >= 0; got {b:g}")
        if name != "normal" and a > b:
            raise ConfigError(f"{option} {text!r}: the lower bound {a:g} is above the upper bound {b:g}; "
                              f"write {name}({b:g},{a:g})")
        if name == "loguniform" and a <= 0:
            raise ConfigError(f"{option} {text!r}: loguniform needs bounds > 0; got {a:g}")
        return cls(name, a, b)

    def draw(self, rng: np.random.Generator) -> float:
        if self.name == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.name == "normal":
            return float(rng.normal(self.a, self.b))
        return float(np.exp(rng.uniform(np.log(self.a), np.log(self.b))))

    def __str__(self) -> str:
        return f"{self.name}({value_text(self.a)},{value_text(self.b)})"


@dataclass(frozen=True)
class Axis:
    """One swept key: a list of values (``grid``, ``values``) or a distribution (``random``).

    ``texts`` are the ``--set`` texts of the values, ``values`` what the result table holds.
    """

    kind: str
    key: str
    spec: str
    values: tuple = ()
    texts: tuple = ()
    distribution: Distribution | None = None

    @property
    def option(self) -> str:
        return f"--{self.kind}"

    @property
    def text(self) -> str:
        """The command-line form, ``KEY=SPEC``."""
        return f"{self.key}={self.spec}"

    def __len__(self) -> int:
        return len(self.values)

    @cached_property
    def targets(self) -> tuple[tuple[str, float | None], ...]:
        """``(key, factor)`` of every key this axis sets (factor None: the value itself)."""
        return split_targets(self.option, self.text, self.key)

    def sets(self, value, text: str) -> list[str]:
        """The ``--set`` texts giving this axis ``value`` (``text`` its exact ``--set`` form)."""
        out = []
        for name, factor in self.targets:
            if factor is None:
                out.append(f"{name}={text}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{self.option} {self.text!r}: {name}*{factor:g} needs numbers; got {value!r}")
            else:
                out.append(f"{name}={value_text(factor * float(value))}")
        return out


def grid_axis(text: str) -> Axis:
    """``KEY=START:STOP:N``: N evenly spaced values from START to STOP inclusive (numpy.linspace)."""
    key, spec = _split_assignment("--grid", text)
    parts = spec.split(":")
    if len(parts) != 3:
        raise ConfigError(f"--grid {text!r}: expected KEY=START:STOP:N, e.g. controller.kz=0:16:5")
    start = _number("--grid", text, "START", parts[0])
    stop = _number("--grid", text, "STOP", parts[1])
    try:
        n = int(parts[2])
    except ValueError:
        raise ConfigError(f"--grid {text!r}: N must be a whole number >= 1; got {parts[2]!r}") from None
    if n < 1:
        raise ConfigError(f"--grid {text!r}: N must be a whole number >= 1; got {n}")
    values = tuple(float(v) for v in np.linspace(start, stop, n))
    return Axis("grid", key, spec, values, tuple(value_text(v) for v in values))


def values_axis(text: str) -> Axis:
    """``KEY=V1,V2,...``: the listed values (any ``--set`` value: numbers, booleans, strings)."""
    key, spec = _split_assignment("--values", text)
    texts = tuple(_split_list(spec))
    if not spec or any(t == "" for t in texts):
        raise ConfigError(f"--values {text!r}: expected KEY=V1,V2,... with at least one value")
    parsed = [parse_value(t) for t in texts]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in parsed):
        values = tuple(float(v) for v in parsed)
    elif all(isinstance(v, bool) for v in parsed):
        values = tuple(parsed)
    else:
        values = texts
    return Axis("values", key, spec, values, texts)


def random_axis(text: str, option: str = "--random") -> Axis:
    """``KEY=uniform(A,B)``, ``KEY=normal(M,S)`` or ``KEY=loguniform(A,B)``."""
    key, spec = _split_assignment(option, text)
    return Axis("random", key, spec, distribution=Distribution.parse(option, text, spec))


def draw(axis: Axis, seed: int, index: int) -> float:
    """The value of a random axis in draw ``index`` of a study seeded ``seed``.

    One generator per (seed, index, key): ``SeedSequence(seed, spawn_key=(index, crc32(key)))``.
    """
    ss = np.random.SeedSequence(seed, spawn_key=(index, zlib.crc32(axis.key.encode())))
    return axis.distribution.draw(np.random.default_rng(ss))


@dataclass(frozen=True)
class Assignment:
    """The values one run takes: ``{key: value}`` and the matching ``--set`` texts."""

    values: dict = field(default_factory=dict)
    sets: tuple = ()

    def overrides(self) -> list[str]:
        return list(self.sets) or [f"{k}={t}" for k, (_, t) in self.values.items()]

    def row(self) -> dict:
        return {k: v for k, (v, _) in self.values.items()}


def check_distinct(axes) -> None:
    """Each key may be swept by one axis only."""
    seen = {}
    for axis in axes:
        names = [n for n, _ in axis.targets] if axis.kind in ("grid", "values", "random") else [axis.key]
        for name in names:
            if name in seen:
                raise ConfigError(f"{axis.option} {axis.text!r}: {name} is already swept by "
                                  f"{seen[name].option} {seen[name].text!r}")
            seen[name] = axis
