"""The two decorators for compiled code, and why there are two.

``@kernel`` (``numba.njit(cache=True, inline="always")``) marks the small pieces kernels are
built from: the arm's M, C, g, friction, kinematics, polynomial evaluation.  They are inlined in
numba's own IR into whatever calls them.

``@step_kernel`` (plain ``numba.njit``) marks the functions the engine loop calls directly:
the plant's state derivative, the reference, the disturbance and every controller's control law.
They are compiled in the same process as the engine that calls them, so LLVM inlines them and
removes the reference counting of their array arguments; the engine module is then cached on
disk with them inside.  They must not be cached themselves: a kernel loaded from numba's cache
arrives as object code that LLVM cannot inline.

Measured on the speed workload (Lewis arm, computed torque, 20,000 RK4 steps): step kernels
inlined by numba's IR instead of LLVM cost 8.3 ms against 6.0 ms per run; a cached arm
kernel called on its own costs 78 ns against 35 ns inlined.  ``fastmath`` is never used: runs
are bit-for-bit reproducible and equal the uncompiled reference.
"""

from numba import njit

kernel = njit(cache=True, inline="always")
step_kernel = njit(_nrt=False)
