"""Fuzzing the command line and every file format (hypothesis).

Every generated input must end with exit 0 and valid outputs (JSON without NaN), or with exit 2,
one line on stderr that starts with 'quadftc: error:', and nothing written. An exception that
escapes `main` is a finding. Examples per test: QUADFTC_FUZZ_EXAMPLES (default 40, for CI);
QUADFTC_FUZZ_REPORT=FILE appends the outcome counts of the run to FILE (JSON lines).
"""

import contextlib
import io
import json
import math
import os
import shutil
import tempfile
import tomllib
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadftc.cli import main
from quadftc.plant.vehicle import preset

EXAMPLES = int(os.environ.get("QUADFTC_FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
COUNTS: Counter = Counter()

# Numbers a hostile but fair user types: valid ones, edges, and things that are not numbers.
WEIRD_TEXT = ["0", "-0", "-1", "1e-300", "1e300", "9e15", "nan", "inf", "-inf", "", " ", "abc",
              "1,5", "0x10", "1e", "++1", "١", "1_000", "None", "true", "4294967296", "-4294967297"]


def number_text(lo: float, hi: float):
    """Mostly numbers in [lo, hi] (the ranges straddle each option's bounds), one in five weird."""
    num = st.floats(lo, hi, allow_nan=False).map(lambda v: f"{v:.6g}")
    return st.one_of(num, num, num, st.integers(int(lo), int(hi)).map(str),
                     st.sampled_from(WEIRD_TEXT))


def no_nan_json(path: Path) -> object:
    def refuse(c):
        raise AssertionError(f"{path.name} holds {c}")
    return json.loads(path.read_text(), parse_constant=refuse)


def check_outcome(rc: int, err: str, out: Path, root: Path, before: set[str], what: str) -> None:
    COUNTS[(what, rc)] += 1
    assert rc in (0, 2), (rc, err)
    assert "Traceback" not in err
    if rc == 2:
        lines = err.strip("\n").split("\n")
        errors = [line for line in lines if line.startswith("quadftc: error:")]
        assert len(errors) == 1 and lines[-1] == errors[0], err
        assert not out.exists(), f"error path wrote {out}"
        assert {p.name for p in root.iterdir()} == before, "error path left files behind"
    else:
        assert not [p for p in root.iterdir() if ".partial-" in p.name]
        for j in out.rglob("*.json"):
            no_nan_json(j)


def run_main(argv: list[str]) -> tuple[int, str]:
    rc, err, _ = run_main_out(argv)
    return rc, err


def run_main_out(argv: list[str]) -> tuple[int, str, str]:
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(argv)
    return rc, err.getvalue(), out.getvalue()


@contextlib.contextmanager
def workdir():
    d = Path(tempfile.mkdtemp(prefix="qf-fuzz-"))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


# ---------------------------------------------------------------- quadftc run
FLAGS = {
    "--vehicle": st.sampled_from(["paper", "physical", "crazyflie", "x450", "x500", "heavy", ""]),
    "--controller": st.sampled_from(["aftc", "mssc", "pid", "spin", "lqr"]),
    "--observer": st.sampled_from(["theorem1", "luenberger", "kalman"]),
    "--observer-limits": st.sampled_from(["table2", "none", "x"]),
    "--fault-motor": st.sampled_from(["none", "1", "2", "3", "4", "0", "5"]),
    "--fault-time": number_text(-1, 5),
    "--fault-severity": number_text(-0.5, 1.5),
    "--duration": st.one_of(number_text(0.0005, 3.0), st.sampled_from(["0", "1e9", "0.0001"])),
    "--noise": number_text(-0.01, 0.05),
    "--rate-noise": number_text(-0.1, 0.5),
    "--gyro-range": number_text(-10, 3000),
    "--threshold": number_text(-0.1, 0.5),
    "--persistence": number_text(-2, 20000),
    "--switch-delay": number_text(-1, 100),
    "--deriv-tau": number_text(-1, 20),
    "--boundary": number_text(-1, 200),
    "--path": st.sampled_from(["paper", "hover", "circle", "figure8", "line", "waypoints",
                               "spiral", "x.json"]),
    "--seed": number_text(-5, 2**33),
}
fault_arg = st.lists(st.sampled_from(
    ["motor=1", "motor=2", "motor=9", "type=off", "type=stuck", "type=intermittent",
     "type=degrading", "type=nope", "at=0.5", "at=-1", "until=0.2", "until=2", "severity=0.5",
     "severity=2", "speed=100", "speed=1e9", "period=0.1", "duty=0.5", "duty=1", "ramp=0.3",
     "at=nan", "motor", "=", ""]), min_size=1, max_size=5).map(",".join)


good_fault = st.builds(
    lambda m, kind, at: f"motor={m},type={kind},at={at}" + {
        "intermittent": ",period=0.2,duty=0.5", "degrading": ",ramp=0.3"}.get(kind, ""),
    st.integers(1, 4), st.sampled_from(["loss", "off", "stuck", "intermittent", "degrading"]),
    st.sampled_from(["0.1", "0.3", "1"]))


@st.composite
def run_argv(draw):
    argv = ["run"]
    for flag in draw(st.lists(st.sampled_from(list(FLAGS)), max_size=5, unique=True)):
        argv += [flag, draw(FLAGS[flag])]
    if "--fault-motor" not in argv and "--fault-time" not in argv and draw(st.booleans()):
        for _ in range(draw(st.integers(1, 2))):
            argv += ["--fault", draw(st.one_of(fault_arg, good_fault))]
    if not {"--fault", "--fault-motor", "--fault-time"} & set(argv):  # the default is at 22 s
        argv += draw(st.sampled_from([["--fault-motor", "none"], ["--fault-time", "0.3"], []]))
    if "--duration" not in argv:
        argv += ["--duration", draw(st.sampled_from(["0.5", "1.5", "2.5"]))]
    if draw(st.integers(0, 9)) > 0:
        argv.append("--no-figures")
    return argv


@FUZZ
@given(run_argv())
def test_fuzz_run(argv):
    with workdir() as root:
        out = root / "out"
        before = {p.name for p in root.iterdir()}
        rc, err = run_main([*argv, "--out", str(out)])
        check_outcome(rc, err, out, root, before, "run")
        if rc == 0:
            m = no_nan_json(out / "metrics.json")
            assert isinstance(m, dict) and m["sim_time_s"] > 0
            assert (out / "timeseries.csv").stat().st_size > 0


# ---------------------------------------------------------------- files
def mutate_table(draw, table: dict, keys_extra: list[str]) -> dict:
    """Drop, replace or add keys with values of random types."""
    t = dict(table)
    values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12),
                       st.booleans(), st.text(max_size=8), st.lists(st.floats(-2, 2), max_size=4),
                       st.just([[0.1, 0.2], [0.3]]), st.just({"a": 1}))
    for _ in range(draw(st.integers(0, 3))):
        action = draw(st.sampled_from(["drop", "set", "add", "scale"]))
        keys = list(t)
        if action == "drop" and keys:
            t.pop(draw(st.sampled_from(keys)))
        elif action == "set" and keys:
            t[draw(st.sampled_from(keys))] = draw(values)
        elif action == "add":
            t[draw(st.sampled_from(keys_extra))] = draw(values)
        elif action == "scale" and keys:
            k = draw(st.sampled_from(keys))
            if isinstance(t[k], int | float) and not isinstance(t[k], bool):
                t[k] = t[k] * draw(st.sampled_from([-1, 0, 1e-9, 0.5, 2, 1e6]))
    return t


def to_toml(d: dict) -> str:
    """A small TOML writer for fuzzed tables (scalars, arrays, one level of tables/arrays)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            if math.isnan(v):
                return "nan"
            return {float("inf"): "inf", float("-inf"): "-inf"}.get(v, repr(v))
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{json.dumps(k)} = {val(x)}" for k, x in v.items()) + " }"
        raise TypeError(v)
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables += [f"\n[[{k}]]\n" + "\n".join(f"{kk} = {val(vv)}" for kk, vv in x.items())
                       for x in v]
        elif isinstance(v, dict) and k in ("throttle_map", "campaign", "uncertainty", "sensors",
                                           "wind", "faults", "sweep"):
            tables.append(f"\n[{k}]\n" + "\n".join(f"{kk} = {val(vv)}" for kk, vv in v.items()))
        else:
            lines.append(f"{json.dumps(k)} = {val(v)}")
    return "\n".join(lines) + "\n" + "\n".join(tables) + "\n"


VEHICLE = tomllib.loads(preset("x450").to_toml())


@st.composite
def vehicle_text(draw):
    d = mutate_table(draw, VEHICLE, ["mass", "rotor_count", "products_of_inertia_kg_m2"])
    rotors_ok = (isinstance(d.get("rotors"), list) and d["rotors"]
                 and all(isinstance(r, dict) for r in d["rotors"]))
    if rotors_ok and draw(st.booleans()):
        rotors = [dict(r) for r in d["rotors"]]
        i = draw(st.integers(0, len(rotors) - 1))
        rotors[i] = mutate_table(draw, rotors[i], ["spin", "thrust_coefficient"])
        d["rotors"] = rotors[: draw(st.integers(0, 5))] if draw(st.booleans()) else rotors
    text = to_toml(d)
    return draw(st.sampled_from([text, text, text, text[: len(text) // 2], "\xff\xfe" + text]))


@FUZZ
@given(vehicle_text())
def test_fuzz_vehicle_file(text):
    with workdir() as root:
        f = root / "v.toml"
        f.write_bytes(text.encode("utf-8", "surrogateescape") if isinstance(text, str) else text)
        out = root / "out"
        before = {p.name for p in root.iterdir()}
        rc, err = run_main(["run", "--vehicle", str(f), "--duration", "0.5", "--fault-motor",
                            "none", "--no-figures", "--out", str(out)])
        check_outcome(rc, err, out, root, before, "vehicle file")
        rc, err = run_main(["vehicle", str(f)])
        COUNTS[("vehicle command", rc)] += 1
        assert rc in (0, 2) and "Traceback" not in err


PATH_TABLES = [{"type": "circle", "radius_m": 2.0, "speed_m_s": 1.0},
               {"type": "line", "start_m": [0.0, 0.0, 1.0], "end_m": [5.0, 0.0, 1.0]},
               {"type": "waypoints", "points_m": [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]]},
               {"type": "figure8", "size_m": 1.0, "period_s": 10.0},
               {"type": "hover", "height_m": 1.0},
               {"type": "csv", "file": "s.csv", "noise_m": 0.001, "climb_s": 5.0}]
SAMPLES = "t,x,y,z,yaw\n" + "\n".join(f"{i},{0.1 * i * i:.3f},0,1,0" for i in range(8)) + "\n"


@st.composite
def path_file(draw):
    if draw(st.booleans()):
        d = mutate_table(draw, draw(st.sampled_from(PATH_TABLES)), ["type", "radius", "extra"])
        return "p.toml", to_toml(d)
    n = draw(st.integers(0, 8))
    header = draw(st.sampled_from(["t,x,y,z", "t,x,y,z,yaw", "t,x,y", "x,y,z,t", ""]))
    cells = st.one_of(st.floats(-5, 5).map(lambda v: f"{v:.3f}"), st.sampled_from(WEIRD_TEXT))
    rows = [",".join(draw(cells) if draw(st.integers(0, 9)) == 0 else f"{v:.3f}"
                     for v in (i * 0.5, 0.1 * i, 0.0, 1.0)) for i in range(n)]
    return "p.csv", "\n".join([header, *rows]) + "\n"


@FUZZ
@given(path_file())
def test_fuzz_path_file(named):
    """`quadftc run --path` and `quadftc path`: exit 0 or one line and 2; `quadftc path`'s
    printed file, read back beside the samples, is the same path."""
    from quadftc.paths import load_path, parse_path_toml

    name, text = named
    with workdir() as root:
        (root / name).write_text(text)
        (root / "s.csv").write_text(SAMPLES)  # the samples a 'csv' path file may name
        out = root / "out"
        before = {p.name for p in root.iterdir()}
        rc, err = run_main(["run", "--path", str(root / name), "--duration", "12", "--fault-motor",
                            "none", "--no-figures", "--out", str(out)])
        check_outcome(rc, err, out, root, before, "path file")
        rc, err, printed = run_main_out(["path", str(root / name), "--duration", "12"])
        check_outcome(rc, err, out, root, before, "path command")
        # refused, or what was printed reads back to the same path
        assert rc == 2 or parse_path_toml(printed, base=root) == load_path(root / name)


SPEC = tomllib.loads((Path(__file__).parents[1] / "examples" / "small.toml").read_text())


@st.composite
def spec_text(draw):
    d = {k: (dict(v) if isinstance(v, dict) else [dict(x) for x in v] if isinstance(v, list)
             else v) for k, v in SPEC.items()}
    d["campaign"].update(healthy_runs=draw(st.integers(0, 2)), faulty_runs=draw(st.integers(0, 2)),
                         duration_s=draw(st.sampled_from([2.0, 3.0, 13.0])), chunk_size=2)
    d["faults"]["time_window_s"] = [0.5, 1.5]
    d.pop("sweep", None) if draw(st.booleans()) else None
    table = draw(st.sampled_from(["campaign", "faults", "sensors", "wind", "uncertainty"]))
    d[table] = mutate_table(draw, d[table], ["extra", "seed", "types", "vehicles", "paths"])
    if draw(st.integers(0, 4)) == 0:
        d["pairs"] = [mutate_table(draw, d["pairs"][0], ["detector", "name"])]
    text = to_toml(d)
    return draw(st.sampled_from([text, text, text, text + "\n[bogus]\n", text[:-40]]))


@settings(max_examples=max(EXAMPLES // 2, 10), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(spec_text())
def test_fuzz_campaign_spec(text):
    with workdir() as root:
        (root / "s.toml").write_text(text)
        out = root / "out"
        before = {p.name for p in root.iterdir()}
        rc, err = run_main(["campaign", str(root / "s.toml"), "--out", str(out)])
        check_outcome(rc, err, out, root, before, "campaign spec")
        if rc == 0:
            s = no_nan_json(out / "summary.json")
            assert isinstance(s, dict) and s["flights"] >= 1


@pytest.fixture(scope="module", autouse=True)
def report_counts():
    yield
    target = os.environ.get("QUADFTC_FUZZ_REPORT")
    if target:
        with open(target, "a") as fh:
            fh.write(json.dumps({f"{w} exit {rc}": n for (w, rc), n in sorted(COUNTS.items())})
                     + "\n")


# ---------------------------------------------------------------- quadftc run --spin
SPIN_KEYS = ["q_rate", "q_axis", "q_input", "r_input", "kp", "kd", "ki", "tilt_max",
             "spin_limit", "boost", "boost_rate", "boost_time", "boost_max_g", "thrust_use",
             "inertia_error", "asymmetry_error", "pair_only", "pair", "", "KP"]
spin_value = st.one_of(number_text(-1, 1e4), st.sampled_from(["true", "false", "none", "1"]))
spin_arg = st.lists(st.tuples(st.sampled_from(SPIN_KEYS), spin_value), min_size=1,
                    max_size=3).map(lambda kv: ",".join(f"{k}={v}" for k, v in kv))


@settings(max_examples=max(EXAMPLES // 3, 5), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(spin_arg, min_size=1, max_size=2))
def test_fuzz_run_spin_settings(texts):
    """Any --spin text: a flight (the gain tables designed with those settings) or one error
    line, never an exception; the x450 with motor 1 lost 0.1 s into a 0.4 s flight."""
    argv = ["run", "--controller", "spin", "--vehicle", "x450", "--duration", "0.4",
            "--fault-time", "0.1", "--no-figures"]
    for t in texts:
        argv += ["--spin", t]
    with workdir() as root:
        out = root / "out"
        before = {p.name for p in root.iterdir()}
        rc, err = run_main([*argv, "--out", str(out)])
        check_outcome(rc, err, out, root, before, "run --spin")
