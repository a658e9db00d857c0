"""Strict loading of scenario files, dotted overrides, and the registry of shipped scenarios."""

from __future__ import annotations

import math
import re
import tomllib
from collections import OrderedDict
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w
from neuroarm.config import validate_model
from neuroarm.controllers.base import controller_from_dict
from neuroarm.errors import ConfigError, NeuroarmError
from neuroarm.references import reference_from_dict
from neuroarm.scenarios.model import Scenario

DATA = resources.files("neuroarm.scenarios") / "data"


@dataclass(frozen=True)
class LoadedScenario:
    """A validated scenario with its objects built."""

    config: Scenario
    plant: Any
    controller: Any
    reference: Any
    path: str | None = None
    overrides: tuple[str, ...] = ()
    """The ``KEY=VALUE`` assignments applied on top of the file."""

    @property
    def id(self) -> str:
        return self.config.id

    @property
    def bands(self) -> dict:
        """The ``[expected]`` bands that apply: none once values were overridden (the bands
        belong to the set-up of the file)."""
        return {} if self.overrides else dict(self.config.expected)

    def locate(self, err: NeuroarmError) -> ConfigError:
        """``err`` (found while preparing the run) as a ConfigError naming the file and line of
        the key it is about, or the ``--set`` that gave the key its value."""
        msg = str(err)
        if self.path is None:
            return ConfigError(msg)
        text = Path(self.path).read_text()
        return ConfigError(_where(Path(self.path), text, msg, self.overrides))

    def to_toml(self) -> str:
        """The resolved configuration, loadable again with :func:`load_scenario`.

        After overrides the file records them in ``[overrides]``, says in its description that
        it was modified and carries no ``[expected]`` bands.
        """
        data = self.config.model_dump(mode="json", by_alias=True, exclude_none=True)
        if self.overrides:
            new = {k.strip(): parse_value(v.strip()) for k, v in (a.split("=", 1) for a in self.overrides)}
            data["overrides"] = {**data.get("overrides", {}), **new}
            note = "modified with --set " + ", ".join(f"{k}={_toml_value(v)}" for k, v in new.items())
            data["description"] = f"{data['description']} ({note})" if data.get("description") else note
            data.pop("expected", None)
        elif not data.get("overrides"):
            data.pop("overrides", None)
        data["plant"] = {**self.plant.model_dump(mode="json", by_alias=True, exclude_none=True),
                         "changes": data["plant"].get("changes", [])}
        if not data["plant"]["changes"]:
            del data["plant"]["changes"]
        if data["plant"].get("type") == "two_link":
            data["plant"].pop("type")
        data["controller"] = _drop_none(self.controller.model_dump(mode="json", by_alias=True))
        data["reference"] = _drop_none(self.reference.model_dump(mode="json"))
        return tomli_w.dumps(data)


def _toml_value(value) -> str:
    return tomli_w.dumps({"v": value})[4:].strip()


def _drop_none(obj):
    if isinstance(obj, dict):
        return {k: _drop_none(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_drop_none(v) for v in obj]
    return obj


def _controller_table(config: Scenario, base_dir: Path, plant_table: dict | None = None) -> dict:
    """The ``[controller]`` table with its ``model`` resolved (see :func:`_controller`);
    ``plant_table`` is ``config.plant.table(base_dir)`` if already at hand."""
    from neuroarm.scenarios.model import plant_class, resolve_paths

    table = dict(config.controller)
    model = table.get("model")
    if isinstance(model, dict):
        if "path" not in model and "model" not in model:
            model = {**(config.plant.table(base_dir) if plant_table is None else plant_table), **model}
        kind = model.get("type", config.plant.type)
        table["model"] = resolve_paths(plant_class(kind), model, base_dir)
    return table


def _needs_plant(controller) -> bool:
    """A model-based controller without a model of its own takes the arm as built (``bind``)."""
    return getattr(controller, "model", False) is None and callable(getattr(controller, "bind", None))


def _controller(config: Scenario, plant, base_dir: Path):
    """The controller of ``[controller]``; a model-based one (a ``model`` field and ``bind``) gets
    its model of the arm from ``[plant]``.

    ``[controller.model]`` absent: the plant as built (an exact model until a scheduled change).
    A table without ``path`` or ``model`` of its own: the ``[plant]`` table with its keys over
    it (the same arm, say, with another payload).  Relative paths are read against the
    scenario file's folder, as in ``[plant]``.
    """
    controller = controller_from_dict(_controller_table(config, base_dir))
    return controller.bind(plant) if _needs_plant(controller) else controller


def scenario_ids() -> list[str]:
    """Every shipped scenario id (``paper/name``), sorted."""
    root = Path(str(DATA))
    return sorted(str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.toml"))


def scenario_path(scenario_id: str) -> Path:
    """Path of a shipped scenario; :class:`ConfigError` with close matches if unknown."""
    path = Path(str(DATA)) / f"{scenario_id}.toml"
    if not path.is_file():
        ids = scenario_ids()
        near = [i for i in ids if scenario_id.split("/")[-1] in i] or [i for i in ids if i.split("/")[0] == scenario_id]
        hint = f"; did you mean {', '.join(near[:5])}" if near else "; run 'neuroarm list' for the ids"
        raise ConfigError(f"unknown scenario {scenario_id!r}{hint}")
    return path


def _line_of(text: str, dotted: str) -> int | None:
    """Best-effort line number of a dotted key in TOML text (for error messages)."""
    parts = [p for p in dotted.split(".") if not p.isdigit()]
    if not parts:
        return None
    key = parts[-1]
    section = ".".join(parts[:-1])
    in_section = section == ""
    for i, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        m = re.match(r"^\[\[?\s*([^\]]+?)\s*\]\]?$", s)
        if m:
            in_section = m.group(1) == section or (section and m.group(1).startswith(section))
            if not section and m.group(1) == key:
                return i
            continue
        if in_section and re.match(rf"^{re.escape(key)}\s*=", s):
            return i
    return None


_KEY = re.compile(r"\b((?:[A-Za-z_]\w*|\d+)(?:\.(?:[A-Za-z_]\w*|\d+))+)\b")


def _where(path: Path, text: str, msg: str, overrides=()) -> str:
    """``msg`` prefixed with where its first dotted key was given: ``--set key=value`` when an
    override set it (or a table above it), else the file and (where found) the line."""
    head = msg.split(";")[0]
    keys = [k for k in _KEY.findall(head) if not k.replace(".", "").isdigit()]
    if not keys and re.match(r"^\w+:", head):
        keys = [head.split(":", 1)[0]]
    for assignment in reversed(overrides):
        set_key = assignment.split("=", 1)[0].strip()
        named = re.search(rf"\b{re.escape(set_key.split('.')[-1])} =", head)
        if named or any(k == set_key or k.startswith(set_key + ".") or set_key.startswith(k + ".") for k in keys):
            return f"--set {assignment.strip()}: {msg}"
    line = _line_of(text, keys[0]) if keys else None
    return f"{path.name}{f' line {line}' if line else ''}: {msg}"


def _find_bad_floats(obj, path=""):
    if isinstance(obj, float) and not math.isfinite(obj):
        return path
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = _find_bad_floats(v, f"{path}.{k}" if path else k)
            if bad:
                return bad
    if isinstance(obj, list):
        for i, v in enumerate(obj):
            bad = _find_bad_floats(v, f"{path}.{i}")
            if bad:
                return bad
    return None


# a decimal TOML number without underscores: Python reads it as tomllib does (``float``, ``int``)
_PLAIN_NUMBER = re.compile(r"[+-]?(?:0|[1-9][0-9]*)(?P<float>(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?)")


def parse_value(text: str):
    """A ``--set`` value: any TOML value (number, array, boolean, quoted string), else a bare string."""
    number = _PLAIN_NUMBER.fullmatch(text)
    if number:
        return float(text) if number.group("float") else int(text)
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(data: dict, assignment: str) -> None:
    """Apply ``key.sub=value`` to nested tables in place (the key must exist unless its table does)."""
    if "=" not in assignment:
        raise ConfigError(f"--set expects KEY=VALUE (e.g. controller.kp=25); got {assignment!r}")
    key, text = assignment.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    node = data
    for i, p in enumerate(parts[:-1]):
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise ConfigError(f"--set {key}: {'.'.join(parts[:i + 1])} is not an index of a list of {len(node)}")
            node = node[int(p)]
            continue
        if p not in node:
            node[p] = {}
        node = node[p]
        if not isinstance(node, (dict, list)):
            raise ConfigError(f"--set {key}: {'.'.join(parts[:i + 1])} is a value, not a table")
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ConfigError(f"--set {key}: bad list index {last!r}")
        node[int(last)] = parse_value(text.strip())
    else:
        node[last] = parse_value(text.strip())


def load_scenario(source: str | Path, overrides=None) -> LoadedScenario:
    """Load a scenario by id or file path, apply ``--set`` overrides, validate everything.

    Raises
    ------
    ConfigError
        Naming the key, the value, the file and (where it can be found) the line.
    """
    path = Path(source)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ConfigError(f"scenario file {str(path)!r} does not exist")
    else:
        path = scenario_path(str(source))
    return ScenarioTemplate(path, path.read_text()).load(overrides)


def _own_path(data: dict, key: str, owned: set) -> None:
    """Replace the tables and lists on the way to ``key`` in ``data`` by copies of their own
    (``owned``: the ids of the copies made so far), so that setting ``key`` leaves the
    document they were shared with as it was.  Stops where the way ends (a missing key, a
    value, a bad index); :func:`apply_override` then reports it as it would have."""
    node = data
    for p in key.strip().split(".")[:-1]:
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                return
            p = int(p)
        elif p not in node:
            return
        child = node[p]
        if not isinstance(child, (dict, list)):
            return
        if id(child) not in owned:
            child = node[p] = child.copy()
            owned.add(id(child))
        node = child


class _Memo:
    """A bounded ``key -> object`` store; the oldest entry goes first when full."""

    def __init__(self, size: int = 256):
        self._items: OrderedDict = OrderedDict()
        self._size = size

    def get(self, key):
        return self._items.get(key)

    def put(self, key, value) -> None:
        if len(self._items) >= self._size:
            self._items.popitem(last=False)
        self._items[key] = value


def _model_as_arm(table: dict, plant, plant_key: str) -> dict:
    """``table`` with the arm ``plant`` in place of a ``model`` table that is the arm's own
    (``plant_key``: the repr of the table ``plant`` was validated from) when the controller's
    ``model`` field validates a table into the arm's class and nothing else: the model would
    be validated from the same table by the same class into an equal object."""
    from neuroarm.config import _alternatives
    from neuroarm.controllers.base import CONTROLLERS

    model = table.get("model")
    if not isinstance(model, dict) or repr(model) != plant_key:
        return table
    field = getattr(CONTROLLERS.get(table.get("type")), "model_fields", {}).get("model")
    if field is None or [a for a in _alternatives(field.annotation) if a is not type(None)] != [type(plant)]:
        return table
    return {**table, "model": plant}


# the sections of a scenario that are models of their own, validated once per distinct table
_MODEL_SECTIONS = ("plant", "disturbance", "sim", "metrics")


class ScenarioTemplate:
    """A scenario file parsed once, loaded with many sets of ``--set`` overrides.

    :meth:`load` gives what :func:`load_scenario` gives for the same text and overrides, to
    the bit, with the same errors.  What a load does not change is reused from earlier loads
    of the same template: the parsed document, and each section validated and built, keyed by
    that section's table as given (``repr`` of the TOML data: exact floats, ints apart from
    floats).  The controller is keyed by its table with its model resolved and, when it takes
    its model from the arm (``bind``), by the arm's table too.  Every run is still validated:
    only a table identical to one that validated before is taken from the store.  The built
    objects are frozen, so loads share them; a file a table names (a URDF) is read when that
    table is first built.

    Parameters
    ----------
    path : Path
        The scenario file (its name and folder name the file in messages and anchor relative
        paths); ``text`` is what is parsed, not read again.
    text : str
        The file's TOML text.
    """

    def __init__(self, path: Path, text: str):
        self.path, self.text = Path(path), text
        self._base_dir = self.path.parent
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{self.path.name}: not valid TOML: {err}") from None
        bad = _find_bad_floats(data)
        if bad:
            line = _line_of(text, bad)
            raise ConfigError(f"{self.path.name}{f' line {line}' if line else ''}: {bad} must be a finite number; "
                              f"NaN and infinity are not allowed")
        self._data = data
        self._sections = {name: _Memo() for name in _MODEL_SECTIONS}
        self._plants, self._controllers, self._bound, self._references = _Memo(), _Memo(), _Memo(), _Memo()
        self._base_keys: dict[str, str] = {}

    def document(self, overrides=()) -> dict:
        """The parsed file with ``overrides`` applied; the template's own document stays as it was."""
        data = dict(self._data)
        owned: set = set()
        for assignment in overrides:
            if "=" in assignment:
                _own_path(data, assignment.split("=", 1)[0], owned)
            apply_override(data, assignment)
        data.setdefault("id", self.path.stem)
        return data

    def load(self, overrides=None) -> LoadedScenario:
        """The scenario with ``overrides`` (``KEY=VALUE`` texts) applied, validated and built."""
        overrides = tuple(overrides or ())
        data = self.document(overrides)
        try:
            config = self._validate(data)
            plant_table = config.plant.table(self._base_dir)
            plant_key = repr(plant_table)
            plant = self._plant(config, plant_key)
            controller = self._controller(config, plant, plant_table, plant_key)
            reference = self._reference(config, data)
        except NeuroarmError as err:
            raise ConfigError(_where(self.path, self.text, str(err), overrides)) from None
        return LoadedScenario(config=config, plant=plant, controller=controller, reference=reference,
                              path=str(self.path), overrides=overrides)

    def _key(self, data: dict, name: str) -> str:
        """The store key of section ``name`` of ``data``: the repr of its table (computed once
        for a section no override reached: it is still the template's own)."""
        value = data[name]
        if value is self._data.get(name):
            key = self._base_keys.get(name)
            if key is None:
                key = self._base_keys[name] = repr(value)
            return key
        return repr(value)

    def _validate(self, data: dict) -> Scenario:
        # a section that validated before enters as its model (pydantic takes a model instance
        # as it is); the others are validated in place, with their errors named as always
        keys, given = {}, dict(data)
        for name in _MODEL_SECTIONS:
            if name in data:
                keys[name] = self._key(data, name)
                known = self._sections[name].get(keys[name])
                if known is not None:
                    given[name] = known
        config = validate_model(Scenario, given)
        for name, key in keys.items():
            if given[name] is data[name]:
                self._sections[name].put(key, getattr(config, name))
        return config

    def _plant(self, config: Scenario, key: str):
        plant = self._plants.get(key)
        if plant is None:
            plant = config.plant.arm(self._base_dir)
            self._plants.put(key, plant)
        return plant

    def _controller(self, config: Scenario, plant, plant_table: dict, plant_key: str):
        table = _controller_table(config, self._base_dir, plant_table)
        key = repr(table)
        controller = self._controllers.get(key)
        if controller is None:
            controller = controller_from_dict(_model_as_arm(table, plant, plant_key))
            self._controllers.put(key, controller)
        if not _needs_plant(controller):
            return controller
        bound = self._bound.get((key, plant_key))
        if bound is None:
            bound = controller.bind(plant)
            self._bound.put((key, plant_key), bound)
        return bound

    def _reference(self, config: Scenario, data: dict):
        # the validated table is the given one (``[reference]`` is a table of any values)
        key = self._key(data, "reference")
        reference = self._references.get(key)
        if reference is None:
            reference = reference_from_dict(config.reference)
            self._references.put(key, reference)
        return reference
