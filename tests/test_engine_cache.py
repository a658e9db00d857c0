"""Engines are keyed by the sources of the kernels bound in: an edited kernel (in a user module
or a script's ``__main__``) recompiles, two scripts' ``my_step`` get two engines, and an edit
elsewhere recompiles nothing.  Each case runs in fresh processes on a temporary cache.

The plant of these tests is a user plant too (a unit point mass per joint, one joint), so the
engines compile quickly and the plant binding is exercised along the way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")

PLANT = '''
import numpy as np
import neuroarm as na
from neuroarm.layout import Layout
from neuroarm.plants.base import RigidArm

@na.kernel
def point_mass_derivative(pp, x, tau, dx):
    dx[0] = x[1]
    dx[1] = (tau[0] - pp[1] * x[1]) / pp[0]

class PointMass(RigidArm):
    """One prismatic joint moving a mass m (kg) against viscous friction c (N s/m)."""
    kernel = point_mass_derivative
    parameter_layout = Layout(m=(), c=())
    @property
    def n_dof(self):
        return 1
    def parameters(self):
        return self.parameter_layout.pack(m=2.0, c=0.5)
    def torque_limit(self):
        return np.full(1, np.inf)
    def mass_matrix(self, q):
        return np.array([[2.0]])
    def coriolis_matrix(self, q, qd):
        return np.zeros((1, 1))
    def mass_matrix_dot(self, q, qd):
        return np.zeros((1, 1))
    def gravity(self, q):
        return np.zeros(1)
    def friction(self, qd):
        return 0.5 * np.asarray(qd, dtype=float)
    def potential_energy(self, q):
        return 0.0
'''

LAW = '''
import neuroarm as na
from neuroarm.controllers.base import Controller

@na.kernel
def my_step(cp, t, x, ref, tau, dx):
    tau[0] = GAIN * (ref[0] - x[0]) - 3.0 * x[1]

class MyLaw(Controller):
    type: str = "my_law"
    kernel = my_step
    def parameters(self, arm):
        import numpy as np
        return np.zeros(1)
'''

RUN = '''
import json, logging, sys
import numpy as np
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
import neuroarm as na
def report(plant, law):
    ref = na.JointSinusoid(amplitude=0.5, omega=2.0)
    kw = dict(t_final=0.5, dt=1e-3, q0=[0.1], qd0=[0.0])
    fast = na.simulate(plant, law, ref, **kw)
    slow = na.simulate(plant, law, ref, engine="python", **kw)
    print(json.dumps({"fast": fast.x_stop.tolist(), "slow": slow.x_stop.tolist()}))
'''


def _run(folder: Path, script: str, cache: Path) -> tuple[dict, str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, str(folder)]), "NEUROARM_CACHE_DIR": str(cache)}
    proc = subprocess.run([sys.executable, script], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


def _engines(cache: Path) -> set[str]:
    return {p.name for p in (cache / "engines").glob("loop_*.py")}


def _write(path: Path, text: str) -> None:
    path.write_text(textwrap.dedent(text))


def test_main_kernels_are_their_own_engines_and_edits_recompile_only_them(tmp_path):
    """(b) two scripts each defining ``my_step`` in ``__main__`` run their own laws; (a) an edited
    ``my_step`` runs its new law in the next process; an unrelated edit recompiles nothing."""
    cache = tmp_path / "cache"
    _write(tmp_path / "userplant.py", PLANT)

    def script(gain, extra=""):
        return RUN + f"GAIN = {gain}\n" + LAW + f"from userplant import PointMass\n{extra}report(PointMass(), MyLaw())\n"

    _write(tmp_path / "a.py", script(40.0))
    _write(tmp_path / "b.py", script(90.0))
    a, err_a = _run(tmp_path, "a.py", cache)
    b, err_b = _run(tmp_path, "b.py", cache)
    assert "compiling the engine for my_law" in err_a and "compiling the engine for my_law" in err_b
    for r in (a, b):
        assert r["fast"] == pytest.approx(r["slow"], rel=0, abs=1e-12)
    assert abs(a["fast"][0] - b["fast"][0]) > 1e-3  # two laws, visibly
    assert len(_engines(cache)) == 2

    # a.py's law edited: the next process runs the new law, not the cached one
    _write(tmp_path / "a.py", script(70.0))
    edited, err = _run(tmp_path, "a.py", cache)
    assert "compiling the engine" in err
    assert edited["fast"] == pytest.approx(edited["slow"], rel=0, abs=1e-12)
    assert abs(edited["fast"][0] - a["fast"][0]) > 1e-3
    assert len(_engines(cache)) == 3

    # only code the kernels do not reach changes (a new module imported by b.py): nothing compiles
    _write(tmp_path / "otherlaw.py", LAW.replace("my_step", "other_step").replace("GAIN", "7.0"))
    _write(tmp_path / "b.py", script(90.0, "import otherlaw\n"))
    again, err = _run(tmp_path, "b.py", cache)
    assert "compiling" not in err
    assert again == b
    assert len(_engines(cache)) == 3


def test_user_module_kernel_edit_changes_its_engine_and_nothing_else(tmp_path, monkeypatch):
    """A kernel in a user module: editing that module (its code or a constant the kernel reads)
    names a new engine; editing another module keeps every engine's name."""
    import importlib

    from neuroarm.controllers.baselines import pd_step
    from neuroarm.plants.kernels import state_derivative
    from neuroarm.sim.engine import engine_path

    monkeypatch.syspath_prepend(str(tmp_path))
    _write(tmp_path / "userplant2.py", PLANT)
    _write(tmp_path / "userlaw2.py", "GAIN = 40.0\n" + LAW)
    _write(tmp_path / "unrelated2.py", "X = 1\n")

    def paths():
        for name in ("userplant2", "userlaw2", "unrelated2"):
            sys.modules.pop(name, None)
        importlib.invalidate_caches()
        plant, law = importlib.import_module("userplant2"), importlib.import_module("userlaw2")
        importlib.import_module("unrelated2")
        return (engine_path(plant.point_mass_derivative, law.my_step, 1),
                engine_path(state_derivative, pd_step, 2))

    first = paths()
    _write(tmp_path / "unrelated2.py", "X = 2\n")
    assert paths() == first
    _write(tmp_path / "userlaw2.py", "GAIN = 40.0\n" + LAW.replace("3.0 * x[1]", "4.0 * x[1]"))
    edited = paths()
    assert edited[0] != first[0] and edited[1] == first[1]
    _write(tmp_path / "userlaw2.py", "GAIN = 41.0\n" + LAW)  # a constant the kernel reads
    assert paths()[0] not in (first[0], edited[0])


def test_package_kernel_hashes_cover_only_what_they_reach():
    """The hash of a shipped binding follows its kernels and what they call, not the package."""
    from neuroarm.controllers.baselines import pd_step
    from neuroarm.controllers.kim_lewis import cmac_step
    from neuroarm.plants.kernels import state_derivative
    from neuroarm.sim.engine import kernel_closure

    sources, constants = kernel_closure(cmac_step, state_derivative)
    assert set(sources) == {
        "neuroarm.controllers.kim_lewis.cmac_step", "neuroarm.controllers.kim_lewis._cmac_4x3",
        "neuroarm.controllers.kim_lewis._factors_4x3",
        "neuroarm.approximators.cmac.features_into", "neuroarm.approximators.cmac.field_value",
        "neuroarm.approximators.cmac.input_value", "neuroarm.plants.kernels.state_derivative",
        "neuroarm.plants.kernels.accelerations", "neuroarm.plants.kernels.mass_matrix",
        "neuroarm.plants.kernels.coriolis_vector", "neuroarm.plants.kernels.gravity",
        "neuroarm.plants.kernels.friction", "neuroarm.plants.kernels._coulomb"}
    assert "def cmac_step(cp, t, x, ref, tau, dx):" in sources["neuroarm.controllers.kim_lewis.cmac_step"]
    assert "neuroarm.controllers.kim_lewis._C_TABLE = 16" in constants
    assert "neuroarm.plants.kernels.M2 = 1" in constants
    sources, _ = kernel_closure(pd_step)
    assert set(sources) == {"neuroarm.controllers.baselines.pd_step", "neuroarm.plants.kernels.gravity"}


def test_uncompiled_copy_reaches_no_compiled_code():
    """The contract check's plain-Python kernels: same numbers, no numba dispatcher left inside."""
    from neuroarm.controllers.kim_lewis import CMACController, cmac_step
    from neuroarm.plants import arm_from_preset
    from neuroarm.sim.engine import uncompiled

    arm = arm_from_preset("lewis-2link")
    ctl = CMACController()
    cp = ctl.parameters(arm)
    x = np.concatenate([[0.1, 1.2, -0.3, 0.4], np.linspace(-1, 1, ctl.n_states(arm))])
    ref = np.array([0.0, 1.5, 0.2, 0.1, -0.5, 0.3])
    outs = []
    for f in (cmac_step.py_func, uncompiled(cmac_step)):
        tau, dx = np.zeros(2), np.zeros(x.size)
        f(cp, 0.1, x, ref, tau, dx)
        outs.append((tau, dx))
    np.testing.assert_allclose(outs[0][0], outs[1][0], rtol=1e-13)
    np.testing.assert_allclose(outs[0][1], outs[1][1], rtol=1e-13, atol=1e-15)
    fn = uncompiled(cmac_step)
    assert not hasattr(fn.__globals__["_cmac_4x3"], "py_func")
