"""The spinning controller's design time per preset: designing its gain tables (the design
cache off) against reading them back from the design cache (quadftc._cache) in a new
process's place (the in-process copy dropped).

Run: python benchmarks/bench_design.py [PRESET ...]. Prints its figures; nothing here is a
test. Uses a temporary cache folder, never the user's.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

from quadftc import PRESET_NAMES, preset
from quadftc.control import spinning as S


def _timed(v, cfg) -> float:
    S._packed.cache_clear()
    t0 = time.perf_counter()
    S.pack_spin(v, cfg)
    return time.perf_counter() - t0


def main(names: list[str]) -> None:
    cfg = S.SpinConfig()
    print(f"spin table design (cores: {os.cpu_count()}; four lost rotors each)")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["QUADFTC_CACHE_DIR"] = cache
        for name in names:
            v = preset(name)
            design = _timed(v, cfg)  # designed, then written to the empty cache
            read = min(_timed(v, cfg) for _ in range(5))
            print(f"  {name:10s} designed in {design:6.2f} s, read back in {read * 1e3:6.2f} ms")


if __name__ == "__main__":
    main(sys.argv[1:] or [n for n in PRESET_NAMES])
