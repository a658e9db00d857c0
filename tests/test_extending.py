"""Components from outside the package: the docs/extending.md example run as a user would, the
kernel contract check, plugins by type name and the tagged ``[plant]`` table."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from conftest import assert_identical

import neuroarm as na
from neuroarm.controllers.base import Controller
from neuroarm.errors import ConfigError
from neuroarm.plants import arm_from_preset
from neuroarm.plants.base import register_plant
from neuroarm.plants.two_link import TwoLinkArm
from neuroarm.scenarios import load_scenario
from neuroarm.sim import prepare
from neuroarm.sim.contract import KernelContractError, check_kernels

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "extending.md"


def _doc_files(folder: Path) -> dict[str, Path]:
    """Write every fenced block of extending.md marked ``file=NAME`` into ``folder``."""
    text = DOC.read_text()
    out = {}
    for name, body in re.findall(r"```\w+ file=(\S+)\n(.*?)```", text, flags=re.S):
        (folder / name).write_text(body)
        out[name] = folder / name
    return out


def test_extending_example_runs_from_the_command_line_and_equals_the_library_controller(tmp_path, monkeypatch,
                                                                                        registries):
    files = _doc_files(tmp_path)
    assert set(files) == {"my_slotine_li.py", "my-run.toml"}
    cache = tmp_path / "cache"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "NEUROARM_CACHE_DIR": str(cache)}
    proc = subprocess.run([sys.executable, "-m", "neuroarm", "run", "my-run.toml", "--import", "my_slotine_li.py",
                           "--out", "out", "--no-plots"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert "neuroarm: compiling the engine for my_slotine_li, first run only" in proc.stderr
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["status"] == "ok"
    assert max(metrics["rms_error_rad"]) < 0.1  # rad, over 15-20 s
    assert "type = \"my_slotine_li\"" in (tmp_path / "out" / "scenario.toml").read_text()
    # without --import the type is unknown, and the error says how to load it
    proc = subprocess.run([sys.executable, "-m", "neuroarm", "run", "my-run.toml", "--no-plots", "--out", "o2"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "--import" in proc.stderr and "Traceback" not in proc.stderr

    from neuroarm.controllers import SlotineLi
    from neuroarm.plugins import import_module

    monkeypatch.setenv("NEUROARM_CACHE_DIR", str(cache))  # the engine the command line compiled
    mod = import_module(str(files["my_slotine_li.py"]))
    arm = arm_from_preset("heavy-lewis")
    kw = dict(t_final=2.0, dt=1e-3, q0=(0.0, 0.0))
    ours = na.simulate(arm, mod.MySlotineLi(gamma=10.0), mod.JointCircle(), **kw)
    library = na.simulate(arm, SlotineLi(gamma=10.0), mod.JointCircle(), **kw)
    assert_identical(ours, library, norms=False)  # the example declares no state blocks


# ---------------------------------------------------------------------------- the kernel contract
@na.kernel
def writes_past_its_state(cp, t, x, ref, tau, dx):
    tau[0] = -10.0 * x[0]
    tau[1] = -10.0 * x[1]
    dx[4] = 0.0
    dx[5] = 1.0  # one state declared: dx[5] is past the end


@na.kernel
def writes_the_arm_slots(cp, t, x, ref, tau, dx):
    tau[0] = 0.0
    tau[1] = 0.0
    dx[4] = 0.0
    dx[2] = 1.0


@na.kernel
def leaves_tau_unwritten(cp, t, x, ref, tau, dx):
    tau[0] = 1.0
    dx[4] = 0.0


@na.kernel
def divides_by_zero_state(cp, t, x, ref, tau, dx):
    tau[0] = 1.0 / x[4]  # x[4] starts at 0: inf
    tau[1] = 0.0
    dx[4] = 1.0


@na.kernel
def changes_its_parameters(cp, t, x, ref, tau, dx):
    cp[0] += 1.0
    tau[0] = 0.0
    tau[1] = 0.0
    dx[4] = 0.0


@na.kernel
def divides_by_zero_later(cp, t, x, ref, tau, dx):
    tau[0] = -10.0 * x[0] + 1.0 / max(0.0305 - t, 0.0)  # 1/0 from t = 0.0305 s on
    tau[1] = -10.0 * x[1]
    dx[4] = 0.0


def _law(step):
    class Law(Controller):
        type: str = "test_law"
        kernel = step

        def n_states(self, arm):
            return 1

        def parameters(self, arm):
            return np.zeros(2)

    return Law()


@pytest.mark.filterwarnings("ignore:divide by zero")
@pytest.mark.parametrize("step, says", [
    (writes_past_its_state, r"IndexError: index 5 is out of bounds"),
    (writes_the_arm_slots, r"wrote dx\[2\] outside its slots dx\[4:5\]"),
    (leaves_tau_unwritten, r"left tau_cmd\[1\] unwritten"),
    (divides_by_zero_state, r"(NaN or infinity into tau_cmd\[0\]|ZeroDivisionError)"),
    (changes_its_parameters, r"changed its input cp\[0\]"),
])
def test_contract_check_names_what_a_kernel_broke(step, says):
    p = prepare(arm_from_preset("lewis-2link"), _law(step), na.JointSinusoid(amplitude=0.1), t_final=0.01, dt=1e-3)
    ref = np.empty(6)
    from neuroarm.references.kernels import reference_eval

    reference_eval.py_func(p.rp, 0.0, ref)
    with pytest.raises(KernelContractError, match=says):
        check_kernels(p, [p.x0], [0.0], [ref])


def test_compiled_run_of_a_kernel_writing_past_its_state_is_refused():
    """Compiled, the stray write would land in the engine's scratch space with status ok."""
    with pytest.raises(KernelContractError, match=r"writes_past_its_state .*IndexError"):
        na.simulate(arm_from_preset("lewis-2link"), _law(writes_past_its_state), na.JointSinusoid(amplitude=0.1),
                    t_final=0.1, dt=1e-3)


def test_a_division_by_zero_in_a_kernel_is_a_diverged_run():
    """IEEE arithmetic in compiled kernels (numba's error model 'numpy'): 1/0 is inf, the state
    becomes non-finite and the run stops with its status, time and the samples before.  The
    uncompiled engine runs Python floats, whose 1/0 raises."""
    args = (arm_from_preset("lewis-2link"), _law(divides_by_zero_later), na.JointSinusoid(amplitude=0.1))
    res = na.simulate(*args, t_final=0.1, dt=1e-3)
    assert res.status == "diverged" and "became NaN or infinite" in res.message
    assert res.t_stop == 0.031  # the stage at 0.0305 s divides by zero
    assert len(res.t) == 31 and res.t[-1] == 0.030 and np.all(np.isfinite(res.q))
    with pytest.raises(ZeroDivisionError):
        na.simulate(*args, t_final=0.1, dt=1e-3, engine="python")


def test_builtin_kernels_keep_the_contract():
    from neuroarm.controllers import (PD, ComputedTorque, FATAdaptive, LewisNN, OCTC, CMACController, SanchezHORNN,
                                      SlotineLi)

    arm = arm_from_preset("lewis-2link", fv=0.3, fc=0.2, tau_max=50.0)
    ref = na.JointSinusoid(offset=(0.2, 1.0), amplitude=0.3, omega=2.0)
    for ctl in (PD(), ComputedTorque(), OCTC(model_friction=True, model_disturbance=True), CMACController(),
                FATAdaptive(), LewisNN(), LewisNN(variant="a"), SanchezHORNN(), SlotineLi()):
        p = prepare(arm, ctl, ref, t_final=0.01, dt=1e-3, q0=(0.1, 0.9), qd0=(0.2, -0.1))
        python = na.simulate(arm, ctl, ref, t_final=0.003, dt=1e-3, q0=(0.1, 0.9), qd0=(0.2, -0.1), engine="python")
        check_kernels(p, python.x_stop[None], [python.t[-1]],
                      [np.concatenate([python.q_ref[-1], python.qd_ref[-1], python.qdd_ref[-1]])])


# ---------------------------------------------------------------------------- [plant] type
class ShiftedArm(TwoLinkArm):
    """A plant type of its own (the two-link arm under another name), registered by the test."""

    type: Literal["test_shifted_arm"] = "test_shifted_arm"


SCENARIO = """
id = "t/plant"
[plant]
{plant}
[controller]
type = "pd"
[reference]
type = "joint_sine"
amplitude = 0.1
[sim]
t_final = 0.1
dt = 0.001
"""


def _load(tmp_path, plant: str, name="s.toml"):
    path = tmp_path / name
    path.write_text(SCENARIO.format(plant=plant))
    return load_scenario(path)


def test_plant_table_is_a_tagged_union(tmp_path, registries):
    register_plant(ShiftedArm)
    plain = _load(tmp_path, 'preset = "lewis-2link"\nm2 = 3.0')
    tagged = _load(tmp_path, 'type = "two_link"\npreset = "lewis-2link"\nm2 = 3.0')
    assert type(plain.plant) is TwoLinkArm and plain.plant == tagged.plant and plain.plant.m2 == 3.0
    other = _load(tmp_path, 'type = "test_shifted_arm"\npreset = "lewis-2link"\n'
                            '[[plant.changes]]\nt = 0.05\nparam = "m2"\nvalue = 4.0')
    assert type(other.plant) is ShiftedArm and other.plant.m2 == 2.3
    assert other.config.plant.changes[0].value == 4.0
    again = load_scenario(_write(tmp_path / "again.toml", other.to_toml()))
    assert type(again.plant) is ShiftedArm  # the written scenario keeps its type
    with pytest.raises(ConfigError, match=r"line 4: plant.type: unknown plant 'no_such_arm'; choose one of .*two_link"):
        _load(tmp_path, 'type = "no_such_arm"')
    with pytest.raises(ConfigError, match=r"line 6: plant.m2: Input should be greater than 0"):
        _load(tmp_path, 'type = "test_shifted_arm"\npreset = "lewis-2link"\nm2 = -1.0')


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_register_preset_validates_and_refuses_a_taken_name(registries):
    from neuroarm.plants.two_link import register_preset

    with pytest.raises(ConfigError, match="exists already"):
        register_preset("lewis-2link", m1=1.0, m2=1.0, l1=1.0, l2=1.0)
    with pytest.raises(ConfigError, match=r"m2: Input should be greater than 0"):
        register_preset("test-bad-arm", m1=1.0, m2=-1.0, l1=1.0, l2=1.0)
