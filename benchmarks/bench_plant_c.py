"""The compiled plant against the same plant written in C (benchmarks/plant_ref.c).

Run: python benchmarks/bench_plant_c.py [vehicle]. Compiles plant_ref.c with the system C
compiler (cc; -O3 -mavx2 -ffp-contract=off, so that it does the same arithmetic as numba,
which does not fuse multiply-adds), runs 50,000 RK4 steps of 1 ms in both, and prints the
best of 15 in ms per 50,000 steps and whether the two final states agree bit for bit.
Nothing here is a test; without a C compiler it says so and exits 0.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

import quadftc.plant.vehicle as V
from quadftc import preset
from quadftc._jit import borrowed
from quadftc.plant.model import NX, REST_SPEED, X_POS, X_QUAT, X_RATE, X_ROTOR, X_VEL, rk4_step

STEPS, REPEATS, DT = 50_000, 15, 1e-3
SLOTS = ("V_M", "V_G", "V_JR", "V_KM_UP", "V_KM_DOWN", "V_GYRO", "V_REACT", "V_I", "V_IINV",
         "V_DRAG_T", "V_DRAG_RL", "V_DRAG_RQ", "V_SENSE", "V_MIX")


@njit
def _fly(x, cmd, eff, wind, vp, n):
    # borrowed views, as in the loop (quadftc._jit): no reference counting per step
    x, cmd, eff, wind, vp = borrowed(x), borrowed(cmd), borrowed(eff), borrowed(wind), borrowed(vp)
    for _ in range(n):
        rk4_step(x, cmd, eff, wind, vp, DT)


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def main() -> int:
    name = sys.argv[1] if len(sys.argv) > 1 else "physical"
    v = preset(name)
    vp = v.pack()
    x0 = np.zeros(NX)
    x0[X_QUAT] = 1.0
    x0[X_RATE:X_RATE + 3] = (0.1, -0.2, 0.3)
    x0[X_ROTOR:] = v.hover_speeds
    cmd = v.hover_speeds * 1.01
    if (X_POS, X_VEL, X_QUAT, X_RATE, X_ROTOR, NX) != (0, 3, 6, 10, 13, 17):
        print("the state layout changed; update plant_ref.c")
        return 1
    cc = shutil.which("cc") or shutil.which("gcc")
    print(f"plant RK4, {STEPS:,} steps of {DT * 1e3:g} ms, vehicle {name}, best of {REPEATS}")
    x = x0.copy()
    _fly(x, cmd.copy(), np.ones(4), np.zeros(3), vp, 10)  # compile
    best = np.inf
    for _ in range(REPEATS):
        x = x0.copy()
        t0 = time.perf_counter()
        _fly(x, cmd.copy(), np.ones(4), np.zeros(3), vp, STEPS)
        best = min(best, time.perf_counter() - t0)
    print(f"  numba (quadftc.plant.model.rk4_step)  {best * 1e3:7.2f} ms")
    if cc is None:
        print("  C: no C compiler on this machine, skipped")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        header = [f"#define {s} {getattr(V, s)}" for s in SLOTS]
        header += [f"#define NX {NX}", f"#define NVP {len(vp)}", f"#define STEPS {STEPS}",
                   f"#define REPEATS {REPEATS}", f"#define DT {DT!r}",
                   f"#define REST_SPEED {REST_SPEED!r}",
                   f"static const double VP[NVP] = {_c_array(vp)};",
                   f"static const double X0[{NX}] = {_c_array(x0)};",
                   f"static const double CMD[4] = {_c_array(cmd)};"]
        (Path(tmp) / "params.h").write_text("\n".join(header) + "\n")
        exe = Path(tmp) / "plant"
        src = Path(__file__).with_name("plant_ref.c")
        flags = ["-O3", "-mavx2", "-ffp-contract=off"]
        build = subprocess.run([cc, *flags, f"-I{tmp}", "-o", str(exe), str(src), "-lm"],
                               capture_output=True, text=True, check=False)
        if build.returncode != 0:  # not x86-64: the same without -mavx2
            flags = ["-O3", "-ffp-contract=off"]
            build = subprocess.run([cc, *flags, f"-I{tmp}", "-o", str(exe), str(src), "-lm"],
                                   capture_output=True, text=True, check=False)
        if build.returncode != 0:
            print(f"  C: {cc} could not build plant_ref.c: {build.stderr.strip()[:200]}")
            return 0
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    state_line, ms_line = out.strip().splitlines()
    xc = np.array([float(s) for s in state_line.split()])
    print(f"  C ({Path(cc).name} {' '.join(flags)})  {float(ms_line):7.2f} ms")
    same = np.array_equal(xc, x)
    print(f"  final states {'identical bit for bit' if same else 'differ'}"
          + ("" if same else f" (max |difference| {np.max(np.abs(xc - x)):.3g})"))
    print(f"  numba / C: {best * 1e3 / float(ms_line):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
