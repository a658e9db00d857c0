"""The decorators for compiled code, and why there are three.

``@kernel`` (``numba.njit(cache=True, inline="always")``) marks the small pieces kernels are
built from: the arm's M, C, g, friction, kinematics, polynomial evaluation.  They are inlined in
numba's own IR into whatever calls them (so that one may also return an array it was given, or
be used on arrays from Python).

``@step_kernel`` (``numba.njit(cache=True, forceinline=True, _nrt=False)``) marks what the
engine loop calls at every integrator stage: the plant's state derivative and every
controller's control law.  Each is compiled once, as a function of its own (its ``@kernel``
pieces inlined into it), and LLVM inlines it (``alwaysinline``) into the loop
``neuroarm.sim.loop.run_single`` at every call site.  Inlined in numba's IR instead, the plant
and the law are typed and lowered again at each of their sites (the plant's five, the law's
four): the computed-torque engine compiled in 7.1 s instead of 2.4 s, to the same code.  A
large law (a controller class with ``inline_kernel = False``: the CMAC, the Lewis NN, Sanchez's)
is inlined once into a function of the engine module that the loop calls at its four call
sites.

For code outside the package, ``neuroarm.kernel`` (this module's ``kernel``) is the decorator
of control laws, plant derivatives and everything they call (docs/extending.md).

``@time_kernel`` marks the functions of time alone, the reference and the disturbance: compiled
once and cached, then called by every engine (LLVM inlines the small ones).

The loop, the step kernels and the time kernels have no reference counting (``_nrt=False``), so
a step or time kernel that allocates is a compile error rather than a slow loop.  Measured on
the speed workload (Lewis arm, computed torque, 20,000 RK4 steps, in one process, interleaved):
reference counting around the kernels' array arguments, atomic increments and decrements, took
11 % of the run.  ``fastmath`` is never used: runs are bit-for-bit reproducible and equal the
uncompiled reference.
"""

from llvmlite import ir as _ir
from numba import njit
from numba.core import types as _types
from numba.extending import intrinsic as _intrinsic
from numba.np.arrayobj import make_array as _make_array, populate_array as _populate_array

ERROR_MODEL = "numpy"
"""numba's arithmetic errors in every kernel and in the engine loop: IEEE results (x/0 is inf or
nan, which the loop reports as a diverged run, status 1) rather than a ZeroDivisionError check
before every division (measured: the speed workload 0 to 1 % slower with the checks)."""

kernel = njit(cache=True, inline="always", error_model=ERROR_MODEL)
step_kernel = njit(cache=True, forceinline=True, _nrt=False, error_model=ERROR_MODEL)
time_kernel = njit(cache=True, _nrt=False, error_model=ERROR_MODEL)


# ---------------------------------------------------------------------------- the loop's scratch vectors
STACK_SCRATCH_MAX = 8192
"""Largest scratch space (float64 entries, 64 KiB) the engine loop keeps on its stack."""


@_intrinsic
def stack_scratch(typingctx, work, offset, size):
    """An uninitialised (size,) float64 array on the calling function's stack (``work`` and
    ``offset`` unused: the signature of :func:`heap_scratch`).

    Every call is a separate stack allocation, so LLVM knows that two of them never overlap,
    nor overlap any array passed in: it keeps their values in registers across stores to the
    others.  Slices of one ``work`` array may overlap for all it can prove, so every store to a
    stage slope reloads the state (measured: the speed workload 15 % slower).  Called once,
    before the loop: each call grows the frame by ``size`` entries.
    """
    if not isinstance(size, _types.Integer):
        return None
    arrty = _types.Array(_types.float64, 1, "C")

    def codegen(context, builder, sig, args):
        n = context.cast(builder, args[2], sig.args[2], _types.intp)
        data = builder.alloca(_ir.DoubleType(), size=n)
        ary = _make_array(arrty)(context, builder)
        itemsize = context.get_constant(_types.intp, 8)
        _populate_array(ary, data=data, shape=[n], strides=[itemsize], itemsize=itemsize, meminfo=None)
        return ary._getvalue()

    return arrty(work, offset, size), codegen


@njit(cache=True, inline="always", _nrt=False)  # inlined in numba's IR: a function of its own could not return a view
def heap_scratch(work, offset, size):
    """``work[offset:offset + size]``: the scratch vectors of a loop whose scratch space is too
    large for its stack (more than :data:`STACK_SCRATCH_MAX` entries)."""
    return work[offset:offset + size]
