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

import re
from pathlib import Path

from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from ._build import files_digest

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


# ---------------------------------------------------------------------- the on-disk cache
# numba stamps a cached function with its own source file only: a cached loop does not notice
# an edited callee in another module (inlined, or a constant of a packed layout), and runs the
# old code against the new layout. The package's locators stamp every cache with a digest of
# all the modules the compiled core is built from instead.
_ROOT = Path(__file__).resolve().parent
_IMPORT = re.compile(r"^\s*from\s+(\.+)([\w.]*)\s+import", re.MULTILINE)


def _module_file(base: Path, dots: str, name: str) -> Path | None:
    """The package file a relative import names (from its importing file's folder)."""
    folder = base
    for _ in range(len(dots) - 1):
        folder = folder.parent
    target = folder.joinpath(*name.split(".")) if name else folder
    for cand in (target.with_suffix(".py"), target / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def core_sources(root: Path = _ROOT) -> list[Path]:
    """The modules of the package at root the compiled core is built from: those that import
    this one (they define compiled functions) and, transitively, the package modules they
    import."""
    text = {p: p.read_text(encoding="utf-8") for p in root.rglob("*.py")}
    todo = [p for p, t in text.items() if "_jit import" in t]
    seen: set[Path] = set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        for dots, name in _IMPORT.findall(text[p]):
            f = _module_file(p.parent, dots, name)
            if f is not None and f not in seen:
                todo.append(f)
    return sorted(seen)


def core_stamp(root: Path = _ROOT) -> str:
    """A digest of the contents of core_sources(root) and of root's _jit.py."""
    return files_digest(root, [*core_sources(root), root / "_jit.py"])


_STAMP = core_stamp()


def _package_locator(base: type) -> type:
    class PackageStamped(base):  # type: ignore[valid-type, misc]
        def get_source_stamp(self):
            return _STAMP

        @classmethod
        def from_function(cls, py_func, py_file):
            if not Path(py_file).resolve().is_relative_to(_ROOT):
                return None
            return super().from_function(py_func, py_file)

    PackageStamped.__name__ = f"QuadftcStamped{base.__name__.lstrip('_')}"
    return PackageStamped


def _install_locators() -> bool:
    """Put the package's locators first in numba's list (the user's NUMBA_CACHE_DIR, then the
    source tree's __pycache__); returns False (numba's own stamps stay) if this numba's
    caching module is not laid out as expected."""
    try:
        from numba.core import caching
    except ImportError:
        return False
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    bases = [getattr(caching, n, None) or getattr(caching, "_" + n, None)
             for n in ("UserProvidedCacheLocator", "InTreeCacheLocator")]
    if impl is None or not isinstance(getattr(impl, "_locator_classes", None), list) or \
            any(b is None for b in bases):
        return False
    if not any(c.__name__.startswith("QuadftcStamped") for c in impl._locator_classes):
        impl._locator_classes[:0] = [_package_locator(b) for b in bases]
    return True


STAMPED = _install_locators()
