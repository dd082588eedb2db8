"""The build's fingerprint: what a stored flight's numbers depend on besides its inputs.

A campaign's chunks are kept on disk so that an interrupted campaign resumes. A flight's
numbers come from its spec and from the code that flew it: the package's source (and its
preset files) and the numeric libraries that compile and run it. Chunks flown by another
build must not be mixed with this one's, even when the version string is the same (a
development tree, an edited preset), so each chunk and campaign.json carry this digest.
"""

from __future__ import annotations

import hashlib
import platform
import sys
from functools import lru_cache
from pathlib import Path

SOURCE_SUFFIXES = (".py", ".toml")


def files_digest(root: Path, files, extra: tuple[str, ...] = ()) -> str:
    """SHA-256 (hex) over files (each its path relative to root and its bytes, in path
    order, every field length-prefixed) and the strings in extra. Also the compiled core's
    cache stamp (`quadftc._jit.core_stamp`)."""
    h = hashlib.sha256()

    def put(b: bytes) -> None:
        h.update(len(b).to_bytes(8, "little") + b)

    for p in sorted(set(files)):
        put(p.relative_to(root).as_posix().encode())
        put(p.read_bytes())
    for s in extra:
        put(s.encode())
    return h.hexdigest()


def source_digest(root: Path, extra: tuple[str, ...] = ()) -> str:
    """16 hex digits of `files_digest` over every source file under root (__pycache__
    skipped) and the strings in extra."""
    files = [p for p in root.rglob("*")
             if p.suffix in SOURCE_SUFFIXES and p.is_file()
             and "__pycache__" not in p.relative_to(root).parts]
    return files_digest(root, files, extra)[:16]


@lru_cache(maxsize=1)
def build_digest() -> str:
    """This process's build: the quadftc package's source, numpy's, numba's and scipy's
    versions (scipy solves the gain tables), the Python version and the machine's
    architecture."""
    import numba
    import numpy as np
    import scipy

    return source_digest(Path(__file__).resolve().parent,
                         (f"numpy {np.__version__}", f"numba {numba.__version__}",
                          f"scipy {scipy.__version__}",
                          f"python {sys.version_info[:3]}", f"machine {platform.machine()}"))
