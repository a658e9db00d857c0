"""Binding the loop template to a plant kernel, a controller kernel and a joint count:
compiled (numba, cached on disk) or plain Python.

numba keeps compiled code on disk only for functions whose callees are module globals, so the
engine writes one small module per binding into a cache directory.  Its name carries a hash of
the sources of everything compiled into it (:func:`kernel_hash`): each bound kernel's own source
and that of every compiled function it calls, the constants they read, the loop template and the
numba version.  An edited kernel, wherever it is defined (a user's module, a script's
``__main__``), gets a new engine; an edit anywhere else recompiles nothing.
The cache directory is ``$NEUROARM_CACHE_DIR`` or ``~/.cache/neuroarm``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import logging
import marshal
import math
import os
import sys
import tempfile
import types
from functools import lru_cache
from pathlib import Path
from types import ModuleType, SimpleNamespace

import numba
import numpy as np

from neuroarm._jit import ERROR_MODEL, heap_scratch
from neuroarm.disturbances import disturbance_eval
from neuroarm.errors import ConfigError
from neuroarm.references.kernels import reference_eval
from neuroarm.sim.metric_kernels import block_norms, metrics_sample

log = logging.getLogger("neuroarm.engine")

_LOOP = Path(__file__).with_name("loop.py")
_JIT = Path(__file__).parent.parent / "_jit.py"
_MARKER = "# ---- engine body ----"


def cache_dir() -> Path:
    """Where generated engine modules and numba's compiled code are kept."""
    env = os.environ.get("NEUROARM_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "neuroarm"


# ---------------------------------------------------------------------------- what a kernel reaches
def _py(func):
    return getattr(func, "py_func", func)


def _is_kernel(obj) -> bool:
    return isinstance(obj, numba.core.dispatcher.Dispatcher)


def _names(code: types.CodeType):
    """Every global or attribute name a function's code (and its nested code) refers to."""
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _names(const)


def _constant(value) -> bool:
    if isinstance(value, (bool, int, float, complex, str, bytes)) or value is None:
        return True
    return isinstance(value, tuple) and all(_constant(v) for v in value)


def _frozen(value) -> str | None:
    """What numba compiles in of a global it reads: numbers, tuples of them and arrays."""
    if _constant(value):
        return repr(value)
    if isinstance(value, np.ndarray):
        return f"array {value.dtype} {value.shape} {hashlib.sha256(value.tobytes()).hexdigest()}"
    return None


def kernel_closure(*kernels) -> tuple[dict[str, str], list[str]]:
    """Sources and constants of everything the compiled ``kernels`` reach.

    Follows every compiled function a kernel names, directly or as a module attribute
    (``pk.gravity``), down to the leaves.  Returns each function's source by qualified name
    (its compiled bytecode where there is no source, for a function typed at a prompt) and the
    globals it reads that numba compiles in as constants (``module.name = value``, wherever they
    are defined).  Nothing else in their modules matters to the compiled code.
    """
    sources: dict[str, str] = {}
    constants: set[str] = set()
    seen: set = set()

    def visit(func):
        func = _py(func)
        if func in seen:
            return
        seen.add(func)
        key = f"{func.__module__}.{func.__qualname__}"
        try:
            sources[key] = inspect.getsource(func)
        except (OSError, TypeError):
            sources[key] = marshal.dumps(func.__code__).hex()
        glb = getattr(func, "__globals__", {})
        names = set(_names(func.__code__))
        for name in sorted(names):
            if name not in glb:
                continue
            obj = glb[name]
            if _is_kernel(obj):
                visit(obj)
            elif isinstance(obj, ModuleType):
                for attr in sorted(names):
                    if attr.startswith("__") or not hasattr(obj, attr):
                        continue
                    sub = getattr(obj, attr)
                    if _is_kernel(sub):
                        visit(sub)
                    elif (frozen := _frozen(sub)) is not None:
                        constants.add(f"{obj.__name__}.{attr} = {frozen}")
            elif (frozen := _frozen(obj)) is not None:
                constants.add(f"{func.__module__}.{name} = {frozen}")

    for k in kernels:
        visit(k)
    return dict(sorted(sources.items())), sorted(constants)


def uncompiled(kernel, _memo=None):
    """``kernel`` as plain Python all the way down: a copy of its function whose globals name the
    uncompiled copies of the compiled functions it calls (for checks that must not wait for numba)."""
    memo = {} if _memo is None else _memo
    func = _py(kernel)
    if func in memo:
        return memo[func]
    glb = dict(func.__globals__)
    new = types.FunctionType(func.__code__, glb, func.__name__, func.__defaults__, func.__closure__)
    new.__qualname__, new.__module__ = func.__qualname__, func.__module__
    memo[func] = new
    names = set(_names(func.__code__))
    for name in names:
        obj = glb.get(name)
        if _is_kernel(obj):
            glb[name] = uncompiled(obj, memo)
        elif isinstance(obj, ModuleType) and any(_is_kernel(getattr(obj, a, None)) for a in names):
            attrs = {a: getattr(obj, a) for a in names if hasattr(obj, a)}
            glb[name] = SimpleNamespace(**{a: uncompiled(v, memo) if _is_kernel(v) else v for a, v in attrs.items()})
    return new


def kernel_hash(*kernels) -> str:
    """Hash of the sources of every compiled function ``kernels`` reach and the constants they
    read (see :func:`kernel_closure`), the loop template, the decorators and the numba version:
    part of each engine module's name."""
    sources, constants = kernel_closure(*kernels)
    h = hashlib.sha256(f"numba {numba.__version__} python {sys.version_info[:2]}".encode())
    for path in (_LOOP, _JIT):
        h.update(b"\0file\0" + path.read_bytes())
    for name, text in sources.items():
        h.update(f"\0function {name}\0{text}".encode())
    for line in constants:
        h.update(b"\0const\0" + line.encode())
    return h.hexdigest()[:16]


def _body() -> str:
    text = _LOOP.read_text()
    return text[text.index(_MARKER) + len(_MARKER):]


def _import_name(kernel, role: str) -> tuple[str, str]:
    """Module and name under which ``kernel`` can be imported by the generated engine module."""
    func = _py(kernel)
    module, name = func.__module__, func.__name__
    if "<locals>" in getattr(func, "__qualname__", name) or getattr(sys.modules.get(module), name, None) is not kernel:
        raise ConfigError(f"the {role} kernel {module}.{func.__qualname__} must be a module-level function "
                          f"decorated with @neuroarm.kernel (the compiled engine imports it by name)")
    return module, name


def _slug(module: str, name: str) -> str:
    return f"{module.replace('.', '_')}__{name}"


def engine_path(plant_kernel, controller_kernel, n_dof: int, inline: bool = True, stack: bool = True) -> Path:
    """The generated module of this binding in the cache directory."""
    pm, pn = _import_name(plant_kernel, "plant")
    cm, cn = _import_name(controller_kernel, "controller")
    called = (reference_eval, disturbance_eval, block_norms, metrics_sample)
    tag = (f"{_slug(cm, cn)}_{_slug(pm, pn)}_n{int(n_dof)}{'' if inline else '_called'}{'' if stack else '_heap'}_"
           f"{kernel_hash(plant_kernel, controller_kernel, *called)}")
    return cache_dir() / "engines" / f"loop_{tag}.py"


def is_compiled(module: ModuleType) -> bool:
    """Whether numba's on-disk cache already holds the single-run loop of an engine module."""
    try:
        return os.path.exists(module.run_single._cache._cache_file._index_path)
    except AttributeError:  # numba's internals moved: say nothing rather than something wrong
        return True


@lru_cache(maxsize=None)
def compiled_engine(plant_kernel, controller_kernel, n_dof: int = 2, label: str | None = None,
                    inline: bool = True, stack: bool = True) -> ModuleType:
    """The compiled loop bound to ``plant_kernel`` and ``controller_kernel`` for an arm of
    ``n_dof`` joints (imported from the on-disk cache when present).

    ``label`` names the binding in the log message of a first compilation.  ``inline`` (the
    controller class's ``inline_kernel``): the control law is inlined at each of the loop's four
    call sites, which suits small laws; False compiles it once, as a function of its own that
    the loop calls (a large law, such as a CMAC's, then compiles in a quarter of the time, and a
    call costs nothing next to its work).  Either way the arithmetic, and so every result, is
    the same.  ``stack``: the loop keeps its scratch vectors on its stack (see
    :func:`neuroarm._jit.stack_scratch`); False, in the caller's ``work`` array, for scratch
    spaces larger than :data:`neuroarm._jit.STACK_SCRATCH_MAX` entries (a controller of
    thousands of states).
    """
    path = engine_path(plant_kernel, controller_kernel, n_dof, inline, stack)
    pm, pn = _import_name(plant_kernel, "plant")
    cm, cn = _import_name(controller_kernel, "controller")
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():
        header = (
            "# Generated by neuroarm.sim.engine from neuroarm/sim/loop.py; safe to delete.\n"
            "import math\nimport numpy as np\nfrom numba import njit, prange\n"
            "from neuroarm.references.kernels import reference_eval\n"
            "from neuroarm.disturbances import disturbance_eval\n"
            "from neuroarm.sim.metric_kernels import block_norms, metrics_sample\n"
            f"from {pm} import {pn} as plant_state_derivative\n"
            f"from neuroarm._jit import {'stack_scratch' if stack else 'heap_scratch'} as scratch\n"
            f"N_DOF = {int(n_dof)}\n"
            f"LAW_INLINED = {bool(inline)}\n"
            f"_jit_nrt_free = njit(cache=True, _nrt=False, error_model={ERROR_MODEL!r})\n"
            f"_jit_parallel = njit(cache=True, parallel=True, error_model={ERROR_MODEL!r})\n")
        if inline:
            header += f"from {cm} import {cn} as controller_step\n"
        else:
            header += (f"from {cm} import {cn} as _control_law\n\n\n"
                       "@_jit_nrt_free\n"
                       "def controller_step(cp, t, x, ref, tau_cmd, dx):\n"
                       "    _control_law(cp, t, x, ref, tau_cmd, dx)  # inlined once, here\n")
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(header + _body())
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(f"neuroarm_engine_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    mod.ENGINE_PATH = path
    if not is_compiled(mod):
        log.info("compiling the engine for %s, first run only", label or f"{cm}.{cn}")
    return mod


@lru_cache(maxsize=None)
def python_engine(plant_kernel, controller_kernel, n_dof: int = 2, label: str | None = None,
                  deep: bool = False) -> SimpleNamespace:
    """The same loop run by the Python interpreter, with the top-level kernels uncompiled (and,
    with ``deep``, every compiled function they call: no numba compilation at all)."""
    top = uncompiled if deep else _py
    ns = {
        "math": math, "np": np, "prange": range, "_jit_nrt_free": lambda f: f, "_jit_parallel": lambda f: f,
        "plant_state_derivative": top(plant_kernel), "reference_eval": top(reference_eval),
        "disturbance_eval": top(disturbance_eval), "controller_step": top(controller_kernel),
        "block_norms": top(block_norms), "metrics_sample": top(metrics_sample),
        "scratch": top(heap_scratch),
        "N_DOF": int(n_dof), "LAW_INLINED": True,
    }
    exec(compile(_body(), str(_LOOP), "exec"), ns)
    return SimpleNamespace(**{k: v for k, v in ns.items()
                              if k.startswith(("run_", "STATUS")) or k == "work_size"})
