"""The compiled core's memory contract: borrowed views (quadftc._jit) alias their array, the
loop frees what it allocates, and the arrays behind its borrowed views outlive the loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from numba import njit

from quadftc._jit import borrowed, keep_alive


@njit(cache=False)
def _write_through(a, b, c):
    va, vb, vc = borrowed(a), borrowed(b), borrowed(c)
    va[1] = 7.0
    vb[1, 1] = 8.0  # b[1, 1] is the base array's [1, 2]
    vc[2, 1, 0] = 9.0
    sub = va[2:5]  # a slice of a borrowed view is a view of the same memory
    sub[0] = 10.0
    keep_alive((a, b, c))
    return (va.shape[0], vb.shape[0], vb.shape[1], vc.shape[2], vb.strides[0], vb.strides[1],
            va[3] + vb[0, 0] + vc[0, 0, 0])


def test_borrowed_view_aliases_the_array_with_its_shape_and_strides():
    a = np.arange(6.0)
    b = np.arange(12.0).reshape(3, 4)[:, ::2]  # non-contiguous
    c = np.zeros((3, 2, 4))
    n0, n1, n2, n3, s0, s1, total = _write_through(a, b, c)
    assert (n0, n1, n2, n3) == (6, 3, 2, 4)
    assert (s0, s1) == b.strides == (32, 16)
    assert a[1] == 7.0 and a[2] == 10.0
    assert b[1, 1] == 8.0 and c[2, 1, 0] == 9.0
    assert total == 3.0  # reads go to the same memory: a[3] + b[0, 0] + c[0, 0, 0]


def _run_child(code: str, env: dict[str, str]) -> dict:
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, **env}, timeout=600, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


_STATS = """
import json
from numba.core.runtime import rtsys
from quadftc import Fault, Scenario, simulate, simulate_batch
scns = [Scenario(scheme="aftc", duration=3.0, log_every=10, faults=Fault(2, 1.5)),
        Scenario(scheme="pid", duration=3.0, log_every=0, seed=4)]
simulate(scns[0]); simulate_batch(scns)  # loaded or compiled, outside the count
a = rtsys.get_allocation_stats()
for s in scns:
    simulate(s)
simulate_batch(scns)
b = rtsys.get_allocation_stats()
print(json.dumps({"alloc": b.alloc - a.alloc, "free": b.free - a.free,
                  "mi_alloc": b.mi_alloc - a.mi_alloc, "mi_free": b.mi_free - a.mi_free}))
"""


def test_the_loop_frees_every_array_it_allocates():
    d = _run_child(_STATS, {"NUMBA_NRT_STATS": "1"})
    assert d["alloc"] > 0  # the count is on: each run allocates its work arrays
    assert d["alloc"] == d["free"] and d["mi_alloc"] == d["mi_free"], d


_FLIGHT = """
import json, hashlib
from quadftc.studies.scenarios import PHYSICAL_STUDY
r = PHYSICAL_STUDY.with_(duration=24.0)
from quadftc import simulate
res = simulate(r)
m = {k: v for k, v in res.metrics.items() if k != "wall_time_s"}
h = hashlib.sha256(b"".join(res.series[k].tobytes() for k in sorted(res.series))).hexdigest()
print(json.dumps({"metrics": m, "series": h}))
"""


def test_work_arrays_behind_borrowed_views_live_through_the_loop():
    """glibc's MALLOC_PERTURB_ fills freed memory with a byte pattern (with its per-thread
    cache off, which skips the filling): were the loop's work arrays (the allocation tables
    among them, read every tick) freed before the loop ended, the flight would differ from
    the same flight without it."""
    plain = _run_child(_FLIGHT, {})
    other = _run_child(_FLIGHT, {"MALLOC_PERTURB_": "165",
                                 "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"})
    assert plain["metrics"]["detected"] is True and plain["metrics"]["crashed"] is False
    assert other == plain


def test_the_cache_stamp_covers_every_module_the_core_is_built_from(tmp_path):
    """numba stamps a cache with its function's own file; the package's locators stamp every
    cached function with core_stamp(), so an edited callee or packed layout elsewhere
    recompiles the loop instead of running stale code against it."""
    import shutil
    from pathlib import Path

    import quadftc
    import quadftc.simulation as S
    from quadftc import _jit

    names = {p.relative_to(_jit._ROOT).as_posix() for p in _jit.core_sources()}
    assert {"simulation.py", "control/spinning.py", "plant/vehicle.py", "plant/model.py",
            "paths/specs.py", "fdi/detection.py"} <= names  # vehicle.py: V_* slots, no jit
    assert not names & {"cli.py", "plots.py", "animation.py", "studies/paper.py"}
    loc = S.core_advance._cache._impl.locator
    assert type(loc).__name__.startswith("QuadftcStamped") and _jit.STAMPED
    assert loc.get_source_stamp() == _jit.core_stamp()

    root = tmp_path / "quadftc"
    shutil.copytree(Path(quadftc.__file__).parent, root,
                    ignore=shutil.ignore_patterns("__pycache__"))
    base = _jit.core_stamp(root)
    assert base == _jit.core_stamp()  # contents, not paths or times
    cli = root / "cli.py"
    cli.write_text(cli.read_text() + "\n# a front-end edit\n")
    assert _jit.core_stamp(root) == base
    spin = root / "control" / "spinning.py"
    from quadftc.control.spinning import N_SPIN_STATE

    text = spin.read_text()
    assert f"N_SPIN_STATE = {N_SPIN_STATE}\n" in text
    spin.write_text(text.replace(f"N_SPIN_STATE = {N_SPIN_STATE}\n",
                                 f"N_SPIN_STATE = {N_SPIN_STATE + 1}\n"))
    assert _jit.core_stamp(root) != base
