"""Compilation settings of the numeric core (measured on the 50 s AFTC run).

error_model="numpy": division follows IEEE (inf/NaN) instead of a zero check per
division; the plant derivative got 4x faster. Non-finite values are caught by the
loop's crash check, never silently written out.
No fastmath: {"contract"} (fused multiply-add) was 6 % faster, but LLVM fuses differently
where the loop is inlined into the batch's parallel loop, so a batch and a single run
differed in the last digit; without it they are bit-identical (a tested contract).
"nnan"/"ninf" would also let the compiler drop the crash checks.
jit_inline: the per-tick components are inlined into the loop in numba IR; a separate
compiled call increfs and decrefs every array argument (atomic operations), which was a
third of the loop's time (30 -> 20 ms).
"""

from numba import njit

FASTMATH: set[str] = set()
jit = njit(cache=True, error_model="numpy", fastmath=FASTMATH)
# For small hot helpers called several times a tick: inlined in numba IR, so the
# caller does not pay the reference counting of each array argument per call.
jit_inline = njit(cache=True, error_model="numpy", inline="always", fastmath=FASTMATH)
jit_parallel = njit(cache=True, error_model="numpy", parallel=True, fastmath=FASTMATH)
