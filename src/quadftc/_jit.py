"""The one compilation setting of the numeric core.

error_model="numpy": division follows IEEE (inf/NaN) instead of a
zero check per division; it made the plant derivative 4x faster here.
Non-finite values are caught by the loop's crash check, never silently
written out. No fastmath: it would let the compiler drop those NaN checks.
"""

from numba import njit

jit = njit(cache=True, error_model="numpy")
jit_parallel = njit(cache=True, error_model="numpy", parallel=True)
