"""The one decorator for compiled kernels.

``@kernel`` is ``numba.njit(cache=True, inline="always")``: inlined in numba's own IR into the
engine loop that calls it (which numba caches on disk, kernels inside); the kernel's own
compiled version, for the rare call from Python, is cached too.

Measured on the arm dynamics, per call: 35 ns inlined this way; 78 ns as a separately cached
function (object code LLVM cannot inline); 97 ns as plain ``njit``; and about 100 ns more
whenever an intermediate helper that passes arrays on sits between the loop and a kernel
(reference counts of the array arguments).  So the engine loop calls kernels directly, and
kernels call only scalar helpers or other ``@kernel`` functions.  ``fastmath`` is never used:
runs are bit-for-bit reproducible and equal the uncompiled reference.
"""

from numba import njit

kernel = njit(cache=True, inline="always")
