"""The design cache (quadftc._cache): tables designed once per vehicle, configuration and
build, read back bit for bit, never stale, never half-written, never in the way."""

import os
import re
import stat

import numpy as np
import pytest

from quadftc import _cache
from quadftc._schema import InputError
from quadftc.cli import main
from quadftc.control import spinning as S
from quadftc.plant.vehicle import preset

V = preset("physical")
CFG = S.SpinConfig()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(_cache.ENV, str(tmp_path))
    S._packed.cache_clear()
    yield tmp_path
    S._packed.cache_clear()


def _no_design(*_):
    raise AssertionError("designed again")


@pytest.fixture
def fake(monkeypatch):
    """A stand-in design (the real one costs seconds), distinct per vehicle and config;
    returns the list of (vehicle, config) designed."""
    designed = []

    def design(v, c):
        designed.append((v, c))
        return np.full(S.N_SPIN, v.mass_kg + c.kp)

    monkeypatch.setattr(S, "_design", design)
    return designed


def test_a_second_process_reads_the_tables_bit_for_bit_instead_of_designing(cache,
                                                                            monkeypatch):
    first = S.pack_spin(V, CFG)
    files = list(cache.rglob("*.npy"))
    assert len(files) == 1 and files[0].parent.name == _cache.build_digest()
    assert stat.S_IMODE(files[0].stat().st_mode) == 0o644
    S._packed.cache_clear()  # as a new process: only the disk has them
    monkeypatch.setattr(S, "_design", _no_design)
    again = S.pack_spin(V, CFG)
    assert again.tobytes() == first.tobytes()


def test_the_cached_tables_are_the_designed_ones(cache, monkeypatch):
    """What is read back from the disk, against a design made with the cache off."""
    S.pack_spin(V, CFG)
    S._packed.cache_clear()
    real = S._design
    monkeypatch.setattr(S, "_design", _no_design)
    cached = S.pack_spin(V, CFG)  # from the file
    monkeypatch.setattr(S, "_design", real)
    monkeypatch.setenv(_cache.ENV, "")  # off: designed here and now
    S._packed.cache_clear()
    assert S.pack_spin(V, CFG).tobytes() == cached.tobytes()
    assert len(list(cache.rglob("*.npy"))) == 1


def test_another_vehicle_config_or_build_is_another_file(cache, fake, monkeypatch):
    S.pack_spin(V, CFG)
    S.pack_spin(V, S.SpinConfig(kp=5.0))
    S.pack_spin(V.with_(mass_kg=0.55), CFG)
    assert len(list(cache.rglob("*.npy"))) == 3 and len(fake) == 3
    S._packed.cache_clear()
    S.pack_spin(V, CFG)
    assert len(fake) == 3  # the same three read back
    S._packed.cache_clear()
    monkeypatch.setattr(_cache, "build_digest", lambda: "another-build")
    S.pack_spin(V, CFG)
    assert len(fake) == 4 and (cache / "spin" / "another-build").is_dir()


@pytest.mark.parametrize("damage", [b"", b"\x93NUMPY garbage", None])
def test_a_damaged_or_foreign_file_is_designed_again_and_replaced(cache, fake, damage):
    good = S.pack_spin(V, CFG)
    (path,) = cache.rglob("*.npy")
    if damage is None:
        np.save(path, np.zeros(7))  # a readable array of the wrong shape
    else:
        path.write_bytes(damage)
    S._packed.cache_clear()
    assert S.pack_spin(V, CFG).tobytes() == good.tobytes()
    assert np.load(path).tobytes() == good.tobytes() and len(fake) == 2


def test_an_unwritable_cache_warns_once_and_still_flies_the_designed_tables(tmp_path, fake,
                                                                            monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(_cache.ENV, str(blocker))
    monkeypatch.setattr(_cache, "_WARNED", set())
    S._packed.cache_clear()
    try:
        with pytest.warns(_cache.CacheWarning, match="not writable") as rec:
            a = S.pack_spin(V, CFG)
            S._packed.cache_clear()
            S.pack_spin(V, CFG)
        assert len(rec) == 1 and str(blocker) in str(rec[0].message)
    finally:
        S._packed.cache_clear()
    assert a.tobytes() == np.full(S.N_SPIN, V.mass_kg + CFG.kp).tobytes() and len(fake) == 2
    assert blocker.read_text() == "not a folder"


def test_an_interrupted_write_leaves_no_file(cache, fake, monkeypatch):
    """Nothing is under a .npy name while it is written (a process killed there, where no
    handler runs, leaves no half file), and an interrupt removes the temporary one."""
    seen = []

    def interrupted(f, a, allow_pickle):
        f.write(b"\x93NUMPY")
        seen.append(list(cache.rglob("*.npy")))
        raise KeyboardInterrupt

    monkeypatch.setattr(_cache.np, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        S.pack_spin(V, CFG)
    assert seen == [[]] and [p for p in cache.rglob("*") if p.is_file()] == []


def test_tables_kept_says_whether_pack_spin_will_read_them(cache, fake, monkeypatch):
    assert not S.tables_kept(V, CFG)
    S.pack_spin(V, CFG)
    assert S.tables_kept(V, CFG) and not S.tables_kept(V, S.SpinConfig(kp=5.0))
    monkeypatch.setenv(_cache.ENV, "")
    assert not S.tables_kept(V, CFG)


def test_the_cache_root_comes_from_the_environment_or_the_user_cache(monkeypatch, tmp_path):
    monkeypatch.setenv(_cache.ENV, str(tmp_path / "c"))
    assert _cache.cache_dir() == tmp_path / "c"
    monkeypatch.setenv(_cache.ENV, "  ")
    assert _cache.cache_dir() is None and _cache.path_of("spin", ("x",)) is None
    monkeypatch.delenv(_cache.ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _cache.cache_dir() == tmp_path / "xdg" / "quadftc"


def test_the_key_separates_its_parts():
    assert _cache.key(("ab", "c")) != _cache.key(("a", "bc"))
    assert _cache.key(("a",)) == _cache.key(("a",))
    assert os.path.basename(str(_cache.path_of("spin", ("a",)))) == _cache.key(("a",)) + ".npy"


BUILD = "0123456789abcdef"  # a build folder's name, as build_digest() gives (16 hex digits)


def _file(folder, stem, value=0.0, size=10):
    """An array file as the cache names it (64 hex digits), in folder."""
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / f"{stem:064x}.npy"
    np.save(f, np.full(size, value))
    return f


def _kept(kind, i, size=1000):
    return _cache.cached_array(kind, (str(i),), (size,), lambda: np.full(size, float(i)))


def test_a_write_keeps_the_kinds_last_used_builds_and_nothing_else_goes(cache):
    """A write keeps KEEP_BUILDS build folders of its kind: its own and the two used last
    (by their folders' times); other kinds' builds, and whatever under the root the cache did
    not name, stay."""
    assert _cache.KEEP_BUILDS == 3
    old = []
    for n, t in enumerate((100.0, 400.0, 200.0, 300.0)):
        d = cache / "spin" / f"{n:016x}"
        _file(d, n)
        os.utime(d, (t, t))
        old.append(d)
    other_kind = cache / "plan" / f"{9:016x}"
    _file(other_kind, 9)
    os.utime(other_kind, (50.0, 50.0))
    foreign = [cache / "spin" / "notes", cache / "spin" / "0123456789abcdeg"]
    for d in foreign:
        _file(d, 1)
    _kept("spin", 1, size=10)
    now = cache / "spin" / _cache.build_digest()
    assert sorted(d.name for d in (cache / "spin").iterdir()) == sorted(
        [now.name, old[1].name, old[3].name] + [d.name for d in foreign])
    assert other_kind.exists() and all(d.exists() for d in foreign)


def test_the_cache_is_trimmed_below_its_limit_least_recently_used_first(cache, monkeypatch):
    """With room for 4.2 files of 8,128 bytes, a fifth write trims the cache to 0.9 of the
    limit (3.78 files): the two least recently used go (a read marks its file used), the
    file just written and the one just read stay, and what is left reads back without a
    design. With room for less than one file, a write keeps just its own. A .npy file the
    cache did not name, the oldest of all, is neither counted nor removed."""
    size = 1000
    one = 8 * size + 128  # .npy header
    monkeypatch.setenv(_cache.MAX_MB_ENV, repr(4.2 * one / 2**20))
    mine = cache / "t" / "notes" / "mine.npy"
    mine.parent.mkdir(parents=True)
    np.save(mine, np.zeros(size))
    os.utime(mine, (1.0, 1.0))
    files = []
    for i in range(4):
        _kept("t", i, size)
        files.append(_cache.path_of("t", (str(i),)))
        os.utime(files[i], (1000.0 + i, 1000.0 + i))
    assert sum(f.stat().st_size for f in files) == 4 * one
    assert _cache.cached_array("t", ("0",), (size,), _no_design)[0] == 0.0  # read: now used
    _kept("t", 4, size)
    left = sorted(f.stem for f in (cache / "t").rglob("*.npy") if f != mine)
    assert left == sorted(_cache.path_of("t", (str(i),)).stem for i in (0, 3, 4))
    assert mine.exists()
    for i in (0, 3, 4):
        assert _cache.cached_array("t", (str(i),), (size,), _no_design)[0] == float(i)
    monkeypatch.setenv(_cache.MAX_MB_ENV, repr(0.5 * one / 2**20))
    _kept("t", 5, size)
    assert [f.stem for f in (cache / "t").rglob("*.npy") if f != mine] == [
        _cache.path_of("t", ("5",)).stem]
    assert mine.exists()


@pytest.mark.parametrize("raw", ["abc", "", "0", "-5", "nan", "inf", "2e9"])
def test_a_bad_size_limit_is_refused_naming_it_before_anything_is_designed(cache, monkeypatch,
                                                                           raw):
    monkeypatch.setenv(_cache.MAX_MB_ENV, raw)
    with pytest.raises(InputError, match=re.escape(f"{_cache.MAX_MB_ENV}={raw!r}")):
        _cache.cached_array("t", ("1",), (3,), _no_design)
    assert not any(cache.iterdir())


def test_a_bad_size_limit_is_a_one_line_error_and_exit_status_2(cache, monkeypatch, capsys,
                                                               tmp_path):
    monkeypatch.setenv(_cache.MAX_MB_ENV, "lots")
    out = tmp_path / "run"
    assert main(["run", "--controller", "spin", "--duration", "1", "--fault-time", "0.5",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "QUADFTC_CACHE_MAX_MB='lots'" in err and err.count("\n") == 1
    assert not out.exists()
    monkeypatch.setenv(_cache.MAX_MB_ENV, "0.5")
    assert _cache.max_bytes() == 2**19
    monkeypatch.delenv(_cache.MAX_MB_ENV)
    assert _cache.max_bytes() == int(_cache.DEFAULT_MAX_MB * 2**20)
