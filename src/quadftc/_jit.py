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
borrowed: inlined or not, the loop still made 34 increfs and 35 decrefs a tick (counted with
gdb on NRT_incref / NRT_decref: 69,183 in a 1,000-tick flight), each an atomic operation on
the array's memory-info; numba's pruner cannot pair them across the loop's thousands of
branches. The loop works on borrowed views (no memory-info, so a reference count is a null
check): 69,183 -> 153 a flight, the 50 s flight 39 -> 21 ms, results bit-identical.
"""

from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

FASTMATH: set[str] = set()
jit = njit(cache=True, error_model="numpy", fastmath=FASTMATH)
# For small hot helpers called several times a tick: inlined in numba IR, so the
# caller does not pay the reference counting of each array argument per call.
jit_inline = njit(cache=True, error_model="numpy", inline="always", fastmath=FASTMATH)
jit_parallel = njit(cache=True, error_model="numpy", parallel=True, fastmath=FASTMATH)


@intrinsic
def borrowed(typingctx, arr):
    """The same array (data, shape, strides) without its memory-info: reference counting
    on it and on its slices costs nothing. It does not keep the memory alive: only for an
    argument of the function (its caller owns it for the whole call) or an array passed to
    keep_alive after the view's last use; never returned or stored."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, sig, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        out = context.make_array(arr)(context, builder)
        out.meminfo = cgutils.get_null_value(src.meminfo.type)
        out.parent = cgutils.get_null_value(src.parent.type)
        out.nitems = src.nitems
        out.itemsize = src.itemsize
        out.data = src.data
        out.shape = src.shape
        out.strides = src.strides
        return out._getvalue()

    return arr(arr), codegen



@intrinsic
def keep_alive(typingctx, owner):
    """A use of owner (any value) that generates no code: numba releases a variable after its
    last use, so the arrays behind borrowed views live at least to this point."""

    def codegen(context, builder, sig, args):
        return context.get_dummy_value()

    return types.none(owner), codegen
