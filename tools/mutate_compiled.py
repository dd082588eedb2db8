"""Sampled mutation testing of the compiled (numba) modules: `make mutation-compiled`.

mutmut cannot mutate jitted code (its trampolines do not compile), so this draws a random
sample of one-token mutations inside the jitted functions of the modules below, writes each
mutant into a copy of src/, and runs a selection of tests against it with its own numba cache
(a cached caller would keep the unmutated callee). A mutant is killed when a test fails or
the run exceeds the timeout. Prints one line per mutant and the score with its binomial
standard error; writes mutants-compiled.json.

Usage: python tools/mutate_compiled.py [--sample N] [--seed S] [--jobs J] [--timeout S]
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODULES = ("plant/model.py", "plant/faults.py", "plant/sensors.py", "plant/disturbances.py",
           "fdi/observer.py", "fdi/detection.py", "control/mssc.py", "control/allocation.py",
           "control/spinning.py", "control/supervision.py", "control/pid.py", "metrics.py",
           "simulation.py", "paths/evaluate.py", "envs/core.py")
TESTS = ("tests/test_model.py", "tests/test_faults.py", "tests/test_metrics.py",
         "tests/test_detection.py", "tests/test_simulation.py", "tests/test_spinning.py",
         "tests/test_vehicle.py", "tests/test_paths.py", "tests/test_envs.py")
SWAP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
        ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
        ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.And: ast.Or, ast.Or: ast.And}


@dataclass(frozen=True)
class Site:
    module: str
    index: int  # the index-th mutable node of the module's jitted functions, in walk order
    line: int
    what: str


def _jitted(tree: ast.Module) -> list[ast.FunctionDef]:
    def is_jit(d: ast.expr) -> bool:
        f = d.func if isinstance(d, ast.Call) else d
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
        return "jit" in name
    return [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
            and any(is_jit(d) for d in n.decorator_list)]


def _mutable(fn: ast.FunctionDef):
    for n in ast.walk(fn):
        if isinstance(n, ast.BinOp | ast.BoolOp) and type(n.op) in SWAP:
            yield n, f"{type(n.op).__name__} -> {SWAP[type(n.op)].__name__}"
        elif isinstance(n, ast.Compare) and type(n.ops[0]) in SWAP:
            yield n, f"{type(n.ops[0]).__name__} -> {SWAP[type(n.ops[0])].__name__}"
        elif isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub):
            yield n, "drop unary minus"
        elif (isinstance(n, ast.Constant) and type(n.value) in (int, float)
              and not isinstance(n.value, bool)):
            yield n, f"{n.value!r} -> {_bump(n.value)!r}"


def _bump(v: float) -> float:
    if isinstance(v, int):
        return v + 1
    return 1.0 if v == 0.0 else v * 2.0


def _nodes(tree: ast.Module):
    out = []
    for fn in _jitted(tree):
        out.extend(_mutable(fn))
    return out


def sites() -> list[Site]:
    found = []
    for mod in MODULES:
        tree = ast.parse((ROOT / "src/quadftc" / mod).read_text())
        found += [Site(mod, i, n.lineno, what) for i, (n, what) in enumerate(_nodes(tree))]
    return found


def mutant_source(site: Site) -> str:
    tree = ast.parse((ROOT / "src/quadftc" / site.module).read_text())
    node, _ = _nodes(tree)[site.index]
    if isinstance(node, ast.BinOp | ast.BoolOp):
        node.op = SWAP[type(node.op)]()
    elif isinstance(node, ast.Compare):
        node.ops[0] = SWAP[type(node.ops[0])]()
    elif isinstance(node, ast.UnaryOp):
        node.op = ast.UAdd()
    else:
        node.value = _bump(node.value)
    return ast.unparse(tree)


def run_tests(src: Path, cache: Path, timeout: float, tests: tuple[str, ...]) -> tuple[str, float]:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache),
               QUADFTC_FUZZ_EXAMPLES="5")
    t0 = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                            *tests], cwd=ROOT, env=env, timeout=timeout,
                           capture_output=True, text=True, check=False)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    # pytest: 1 tests failed; 2 collection interrupted (here: the mutant breaks an import
    # or a module-level computation, with an unmutated baseline passing); 3 internal error.
    code = {0: "survived", 1: "killed", 2: "killed (error)", 3: "killed (error)"}.get(
        r.returncode, f"error {r.returncode}")
    if code == "killed" and ("TypingError" in r.stdout or "LoweringError" in r.stdout):
        code = "killed (compile)"
    return code, time.perf_counter() - t0


def one(site: Site | None, timeout: float, tests: tuple[str, ...]) -> dict:
    """Run the tests on a copy of src/ with site mutated (None: unmutated)."""
    with tempfile.TemporaryDirectory(prefix="qmut-") as tmp:
        src = Path(tmp) / "src"
        shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns(
            "__pycache__", "*.nbi", "*.nbc", "*.egg-info"))
        if site is not None:
            (src / "quadftc" / site.module).write_text(mutant_source(site))
        verdict, wall = run_tests(src, Path(tmp) / "cache", timeout, tests)
    if site is None:
        return {"verdict": verdict, "wall_s": round(wall, 1)}
    return {"module": site.module, "line": site.line, "mutation": site.what,
            "verdict": verdict, "wall_s": round(wall, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=900.0, help="per mutant [s]")
    ap.add_argument("--out", default="mutants-compiled.json")
    a = ap.parse_args()
    if not (1 <= a.sample <= 10_000 and 1 <= a.jobs <= 64 and 1.0 <= a.timeout <= 86_400.0):
        ap.error(f"--sample {a.sample} (1-10000), --jobs {a.jobs} (1-64), --timeout "
                 f"{a.timeout} (1-86400 s)")
    # The unmutated copy must pass first: a failing baseline would count as kills.
    base = one(None, a.timeout, TESTS)
    print(f"baseline (no mutation, cold numba cache): {base['verdict']} in {base['wall_s']} s",
          flush=True)
    if base["verdict"] != "survived":
        sys.exit("the unmutated copy fails its tests; fix that first")
    all_sites = sites()
    pick = random.Random(a.seed).sample(all_sites, min(a.sample, len(all_sites)))
    print(f"{len(all_sites)} mutation sites in the jitted functions of {len(MODULES)} modules; "
          f"sampling {len(pick)} (seed {a.seed}), {a.jobs} at a time", flush=True)
    results = []
    with ThreadPoolExecutor(a.jobs) as ex:
        for r in ex.map(lambda s: one(s, a.timeout, TESTS), pick):
            results.append(r)
            print(f"  {r['verdict']:17s} {r['module']}:{r['line']}  {r['mutation']}  "
                  f"({r['wall_s']} s)", flush=True)
    killed = sum(r["verdict"].startswith("killed") or r["verdict"] == "timeout"
                 for r in results)
    n = len(results)
    p = killed / n if n else math.nan
    se = math.sqrt(p * (1 - p) / n) if n else math.nan
    print(f"killed {killed} of {n}: {100 * p:.0f} % (standard error {100 * se:.0f} points)")
    Path(a.out).write_text(json.dumps({"sites": len(all_sites), "seed": a.seed,
                                       "killed": killed, "sampled": n, "results": results},
                                      indent=2) + "\n")


if __name__ == "__main__":
    main()
