"""What a study process keeps between its runs (the scenario template: the parsed file and the
sections as validated and built) changes no row: a run after runs with other values, or after a
run the loader refused, equals the same run in a fresh process, to the bit; and each load is
validated as ``--set`` would validate it."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
import tomllib

import pytest
from conftest import short_run

from neuroarm.errors import ConfigError
from neuroarm.scenarios import load_scenario, scenario_path
from neuroarm.scenarios.loader import ScenarioTemplate, parse_value
from neuroarm.studies.runs import Source, run_metrics

CT = "baseline/ct-lewis-bench"
SHORT = short_run(0.3)


def _same_scenario(a, b) -> None:
    assert a.config == b.config and a.overrides == b.overrides
    for name in ("plant", "controller", "reference"):
        x, y = getattr(a, name), getattr(b, name)
        assert type(x) is type(y) and x == y, name
    assert a.to_toml() == b.to_toml()
    assert (a.controller.parameters(a.plant) == b.controller.parameters(b.plant)).all()
    assert (a.plant.parameters() == b.plant.parameters()).all()


def _fresh(path, overrides):
    """``load_scenario``'s scenario or its error message."""
    try:
        return load_scenario(path, overrides)
    except ConfigError as err:
        return str(err)


# each entry touches another part of the file: the arm (and with it the controller's model of
# it), a gain, the model alone, a disturbance term in a list, the integration, a refused value,
# a key that does not exist, an index past a list's end, no override at all
OVERRIDES = [["plant.m2=3.1"], ["controller.kp=150.5"], ["controller.model.m2=2.9", "plant.m2=3.1"],
             ["disturbance.1.amplitude=2.5"], ["sim.dt=0.002", "sim.control_period=0.002"], ["plant.m2=-1"],
             ["controller.kd=abc"], ["plant.mass2=3"], ["disturbance.2.amplitude=1"], [], ["plant.m2=3.1"],
             ["plant.fc=-0.5"], ["plant.m2=2.7", "disturbance.0.amplitude=0"]]


@pytest.mark.parametrize("scenario", [CT, "kim-lewis-2000/fig6b", "baseline/pd-lewis-circle"])
def test_template_loads_equal_fresh_loads_in_any_order(scenario):
    path = scenario_path(scenario)
    text = path.read_text()
    template = ScenarioTemplate(path, text)
    order = OVERRIDES + OVERRIDES[::-1]
    refused = 0
    for overrides in order:
        if scenario != CT:  # keep the keys these files have
            overrides = [o for o in overrides if not o.startswith(("controller.model", "controller.kp"))]
        fresh = _fresh(path, overrides)
        if isinstance(fresh, str):
            with pytest.raises(ConfigError) as err:
                template.load(overrides)
            assert str(err.value) == fresh
            refused += 1
        else:
            _same_scenario(template.load(overrides), fresh)
    assert refused >= 8
    # the overrides reached copies: the template's document is still the file's
    assert template.document() == {"id": path.stem, **tomllib.loads(text)}


def test_a_model_taken_from_the_arm_is_built_as_its_own_table_would_be():
    path = scenario_path(CT)
    template = ScenarioTemplate(path, path.read_text())
    for m2 in (2.5, 3.25, 2.5):
        loaded = template.load([f"plant.m2={m2!r}"])
        assert loaded.controller.model.m2 == m2 == loaded.plant.m2  # the model follows the arm's table
        _same_scenario(loaded, load_scenario(path, [f"plant.m2={m2!r}"]))
        held = template.load([f"plant.m2={m2!r}", "controller.model.m2=2.3"])
        assert held.controller.model.m2 == 2.3 and held.plant.m2 == m2
        _same_scenario(held, load_scenario(path, [f"plant.m2={m2!r}", "controller.model.m2=2.3"]))


def test_parse_value_reads_numbers_as_toml_does():
    rng = random.Random(3)
    texts = ["0", "-0", "+0", "0.0", "-0.0", "1e5", "1E-5", "1e+16", "012", "1.", "1.e5", ".5", "5e", "1_0",
             "+3.1", "inf", "-nan", "1e400", "4.9e-324", "00", "0e0", "123456789012345678901234567890", " 3",
             "3 ", "0x1F", "true", "[1, 2.5]", "'a'", "lewis-2link", "1979-05-27"]
    texts += [repr(rng.uniform(-1, 1) * 10.0 ** rng.randint(-320, 300)) for _ in range(3000)]
    texts += [str(rng.randint(-10**20, 10**20)) for _ in range(300)]
    for text in texts:
        try:
            want = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            want = text
        got = parse_value(text)
        assert type(got) is type(want) and repr(got) == repr(want), text


_FRESH_ROWS = """
import json, sys
from neuroarm.studies.runs import Source, run_metrics
source = Source.of(sys.argv[1])
print(json.dumps([run_metrics(source, json.loads(a))[0] for a in sys.argv[2:]]))
"""


def _rows_equal(a: dict, b: dict) -> bool:
    def same(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


def test_run_after_other_runs_equals_a_fresh_process():
    a, b = [*SHORT, "plant.m2=2.4"], [*SHORT, "plant.m2=3.7", "disturbance.0.amplitude=3.0"]
    bad = [*SHORT, "plant.m2=-2.0"]
    source = Source.of(CT)
    here = [run_metrics(source, o)[0] for o in (b, a, bad, b, a)]
    out = subprocess.run([sys.executable, "-c", _FRESH_ROWS, CT, *(json.dumps(o) for o in (a, bad, b))],
                         capture_output=True, text=True, check=True)
    fresh_a, fresh_bad, fresh_b = json.loads(out.stdout)
    assert here[0]["status"] == here[1]["status"] == "ok" and here[0]["rms_error_rad.1"] != here[1]["rms_error_rad.1"]
    assert _rows_equal(here[1], fresh_a) and _rows_equal(here[4], fresh_a)
    assert _rows_equal(here[0], fresh_b) and _rows_equal(here[3], fresh_b)
    assert here[2] == fresh_bad and here[2]["status"] == "invalid"
    assert here[2]["message"] == "--set plant.m2=-2.0: plant.m2: Input should be greater than 0; got -2.0"
