"""Compilation settings of the numeric core (measured on the 50 s AFTC run).

error_model="numpy": division follows IEEE (inf/NaN) instead of a zero
check per division; the plant derivative got 4x faster. Non-finite values
are caught by the loop's crash check, never silently written out.
No fastmath: it would let the compiler drop those NaN checks.
jit_inline: the per-tick components are inlined into the loop in numba IR;
a separate compiled call increfs and decrefs every array argument
(atomic operations), which was a third of the loop's time (30 -> 20 ms).
"""

from numba import njit

jit = njit(cache=True, error_model="numpy")
# For small hot helpers called several times a tick: inlined in numba IR, so the
# caller does not pay the reference counting of each array argument per call.
jit_inline = njit(cache=True, error_model="numpy", inline="always")
jit_parallel = njit(cache=True, error_model="numpy", parallel=True)
