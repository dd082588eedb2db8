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

Bounded: after each write, each kind keeps its KEEP_BUILDS most recently used build folders
(the current one always), and the whole cache is trimmed to $QUADFTC_CACHE_MAX_MB (default
DEFAULT_MAX_MB MiB), least recently used files first (a read marks its file used). A file
another process removes meanwhile is designed again, never read half.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ._build import build_digest, files_digest
from ._schema import InputError

ENV = "QUADFTC_CACHE_DIR"
MAX_MB_ENV = "QUADFTC_CACHE_MAX_MB"
DEFAULT_MAX_MB = 1024.0  # about 3,000 vehicles' tables
MAX_MB = 1e9  # [MiB] a petabyte: past any disk
KEEP_BUILDS = 3  # per kind: the current build and the two used last before it
TRIM_TO = 0.9  # a trim goes this far below the limit, so that it is not redone every write
_WARNED: set[str] = set()


class CacheWarning(UserWarning):
    """The design cache could not be written (the tables are still designed and used)."""


def max_bytes() -> int:
    """The cache's size limit [bytes]: $QUADFTC_CACHE_MAX_MB [MiB] if set, else
    DEFAULT_MAX_MB. InputError (naming the value) unless a number in (0, MAX_MB]."""
    raw = os.environ.get(MAX_MB_ENV)
    if raw is None:
        return int(DEFAULT_MAX_MB * 2**20)
    try:
        mb = float(raw)
    except ValueError:
        mb = math.nan
    if not 0.0 < mb <= MAX_MB:  # NaN fails too
        raise InputError(f"{MAX_MB_ENV}={raw!r} must be a size in MiB above 0 and at most "
                         f"{MAX_MB:g} (set {ENV} empty to turn the cache off)")
    return int(mb * 2**20)


def cache_dir() -> Path | None:
    """The cache's root, or None when $QUADFTC_CACHE_DIR is set empty (no cache); checks
    $QUADFTC_CACHE_MAX_MB (max_bytes) either way, before anything is designed."""
    max_bytes()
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
    if a.shape != shape or a.dtype != np.float64:
        return None
    _touch(path)
    return a


def _touch(path: Path) -> None:
    """Mark the file and its build folder used now (the trims' order)."""
    for p in (path, path.parent):
        try:
            os.utime(p)
        except OSError:
            pass


def _mtime(p: Path) -> float:
    try:
        return p.stat().st_mtime
    except OSError:
        return math.inf  # gone meanwhile: nothing to remove


def prune(path: Path) -> None:
    """After writing path (root/kind/build/file): keep KEEP_BUILDS build folders of its kind
    (the most recently used; its own always), then trim the whole cache below max_bytes()
    to TRIM_TO of it, least recently used files first (path itself kept). Only the cache's
    own names count (`_ours`). Errors (another process removing the same files) are
    ignored: a trim never costs a flight."""
    try:
        _prune(path)
    except OSError:
        pass


def _ours(name: str, digits: int) -> bool:
    """A name the cache gives: a build folder's (digits = len(build_digest()), a file's stem
    (64, `key`), in lower-case hex. Nothing else under the root is ever removed (it may be a
    folder the user shares with other files)."""
    return len(name) == digits and all(c in "0123456789abcdef" for c in name)


def _prune(path: Path) -> None:
    build, kind, root = path.parent, path.parent.parent, path.parents[2]
    digits = len(build.name)
    others = [d for d in kind.iterdir()
              if d.is_dir() and d != build and _ours(d.name, digits)]
    others.sort(key=_mtime, reverse=True)
    for d in others[KEEP_BUILDS - 1:]:
        shutil.rmtree(d, ignore_errors=True)
    files = []
    for f in root.glob("*/*/*.npy"):
        if not (_ours(f.parent.name, digits) and _ours(f.stem, 64)):
            continue
        try:
            st = f.stat()
        except OSError:
            continue
        files.append((st.st_mtime, st.st_size, f))
    limit = max_bytes()
    total = sum(size for _, size, _ in files)
    if total <= limit:
        return
    for _, size, f in sorted(files, key=lambda x: x[0]):
        if total <= TRIM_TO * limit:
            break
        if f == path:
            continue
        try:
            f.unlink()
        except OSError:
            continue
        total -= size


def _write(path: Path, a: np.ndarray) -> bool:
    """Keep a at path (atomically); False, with one warning per cache, if it cannot."""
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
        return False
    return True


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
        if path is not None and _write(path, a):
            prune(path)
    a.flags.writeable = False
    return a
