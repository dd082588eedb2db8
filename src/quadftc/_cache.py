"""An on-disk cache of designed tables, so that a vehicle is designed once per build.

The spinning controller's gain tables take seconds to design (2-3 s for `physical` on a free
machine, 16 s for the Crazyflie on a loaded one: frozen LQR designs, relaxed hovers by
SLSQP), and every process used to design them again: each `quadftc run`, each campaign on
each worker. They
are a pure function of the vehicle, the configuration and the code (with the scipy that
solved them), so they are kept as .npy files named by a SHA-256 of all of these: an edit to
the package, another scipy or numpy, or another vehicle is another file, never a stale table.

Where: $QUADFTC_CACHE_DIR if set (empty: no cache), else the user's cache directory
(platformdirs: ~/.cache/quadftc on Linux), a folder per build (an old build's folder can
be removed whole; a vehicle's file is about 0.3 MB). A file is written to a temporary name
and renamed, so an interrupted write leaves nothing half-written; a file that does not
read back as the expected array is designed again and replaced. A directory that cannot be
written costs only the time: the tables are designed and used, with one warning.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ._build import build_digest, files_digest

ENV = "QUADFTC_CACHE_DIR"
_WARNED: set[str] = set()


class CacheWarning(UserWarning):
    """The design cache could not be written (the tables are still designed and used)."""


def cache_dir() -> Path | None:
    """The cache's root, or None when $QUADFTC_CACHE_DIR is set empty (no cache)."""
    env = os.environ.get(ENV)
    if env is not None:
        return Path(env).expanduser() if env.strip() else None
    import platformdirs

    return Path(platformdirs.user_cache_dir("quadftc", appauthor=False))


def key(parts: tuple[str, ...]) -> str:
    """SHA-256 (hex) of parts, each length-prefixed (`files_digest` over no files)."""
    return files_digest(Path(), (), parts)


def path_of(kind: str, parts: tuple[str, ...]) -> Path | None:
    """Where the array of (kind, parts) is kept: one folder per build (`build_digest`, which
    holds scipy's version too), so that an old build's files go together; None with the
    cache off."""
    root = cache_dir()
    return None if root is None else root / kind / build_digest() / f"{key(parts)}.npy"


def _read(path: Path, shape: tuple[int, ...]) -> np.ndarray | None:
    try:
        a = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    return a if a.shape == shape and a.dtype == np.float64 else None


def _write(path: Path, a: np.ndarray) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.save(f, a, allow_pickle=False)
            os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide it from a shared cache's users
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as e:
        where = str(path.parents[2])
        if where not in _WARNED:
            _WARNED.add(where)
            warnings.warn(f"design cache {where} not writable ({e.strerror or e}); "
                          f"tables are designed in every process (set {ENV})",
                          CacheWarning, stacklevel=3)


def cached_array(kind: str, parts: tuple[str, ...], shape: tuple[int, ...],
                 compute: Callable[[], np.ndarray]) -> np.ndarray:
    """The float64 array of the given shape for (kind, parts): read from the cache, or
    computed and kept there. Read-only, as the computed one is passed on."""
    path = path_of(kind, parts)
    a = None if path is None else _read(path, shape)
    if a is None:
        a = np.asarray(compute(), dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{kind}: computed shape {a.shape}, expected {shape}")
        if path is not None:
            _write(path, a)
    a.flags.writeable = False
    return a
