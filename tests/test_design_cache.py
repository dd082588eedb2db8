"""The design cache (quadftc._cache): tables designed once per vehicle, configuration and
build, read back bit for bit, never stale, never half-written, never in the way."""

import os
import stat

import numpy as np
import pytest

from quadftc import _cache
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
