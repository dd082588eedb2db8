"""Command line: `quadftc run` (one flight) and `quadftc paper` (the paper's study).

Bad input prints one line naming the bad value on stderr and exits with 2;
nothing is written then. A flight that crashes is a result, not an error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path
from typing import NoReturn

EXIT_BAD_INPUT = 2


class InputError(Exception):
    """Bad user input: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise InputError(message)


def _number(kind: str, lo: float | None = None, lo_open: bool = False,
            hi: float | None = None):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{kind} must be finite, got {text!r}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(
                f"{kind} must be {'>' if lo_open else '>='} {lo:g}, got {text!r}")
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"{kind} must be <= {hi:g}, got {text!r}")
        return v
    parse.__name__ = kind
    return parse


def _integer(kind: str, lo: int, hi: int | None = None):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{kind} must be an integer, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"{kind} must be {rng}, got {text!r}")
        return v
    parse.__name__ = kind
    return parse


def _parser() -> _Parser:
    p = _Parser(prog="quadftc", description="Active fault-tolerant control of quadrotors.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    r = sub.add_parser("run", help="simulate one flight and write metrics, time series, figures")
    r.add_argument("--preset", choices=["paper", "physical"], default="paper",
                   help="vehicle parameters (default: paper)")
    r.add_argument("--controller", choices=["aftc", "mssc", "pid", "spin"], default="aftc",
                   help="aftc: MSSC + FDI + Eq. 33-35; mssc: never switches; pid: ref. [8]; "
                        "spin: MSSC, then the spinning two-rotor controller")
    r.add_argument("--observer", choices=["theorem1", "luenberger"], default=None,
                   help="default: theorem1 (the paper); luenberger with --controller spin")
    r.add_argument("--observer-limits", choices=["table2", "none"], default=None,
                   help="clip the observed state to Table 2 (default: table2; none with "
                        "--controller spin)")
    r.add_argument("--fault-motor", choices=["none", "1", "2", "3", "4"], default="1")
    r.add_argument("--fault-time", type=_number("fault time [s]", 0.0), default=22.0)
    r.add_argument("--fault-severity", type=_number("fault severity", 0.0, hi=1.0), default=1.0,
                   help="1 = complete loss, 0.5 = half of the rotor's effect left")
    r.add_argument("--duration", type=_number("duration [s]", 0.0, lo_open=True), default=50.0)
    r.add_argument("--noise", type=_number("angle noise std [rad]", 0.0), default=0.0,
                   help="std of the white noise on sensed angles [rad]")
    r.add_argument("--rate-noise", type=_number("rate noise std [rad/s]", 0.0), default=0.0)
    r.add_argument("--gyro-range", type=_number("gyro range [deg/s]", 0.0, lo_open=True),
                   default=2000.0, help="sensed body rates are clipped to +-this [deg/s]")
    r.add_argument("--threshold", type=_number("threshold [rad]", 0.0, lo_open=True),
                   default=0.02, help="sigma_phi = sigma_theta [rad]")
    r.add_argument("--persistence", type=_integer("persistence", 1), default=None,
                   help="consecutive samples beyond the threshold before a fault is declared "
                        "(default: 1, the paper; 2 with --controller spin)")
    r.add_argument("--switch-delay", type=_number("switch delay [s]", 0.0), default=0.0)
    r.add_argument("--deriv-tau", type=_number("derivative filter tau [s]", 0.0), default=None,
                   help="MSSC: 0 = the paper's raw backward differences, >0 = filtered "
                        "(default: 0; 0.02 with --controller spin)")
    r.add_argument("--boundary", type=_number("boundary layer", 0.0), default=None,
                   help="MSSC: 0 = the paper's sgn(s), >0 = sat(s/boundary) "
                        "(default: 0; 0.05 with --controller spin)")
    r.add_argument("--path", choices=["paper", "hover"], default="paper")
    r.add_argument("--seed", type=_integer("seed", 0, 2**32 - 1), default=0)
    r.add_argument("--no-figures", action="store_true", help="write metrics and series only")
    r.add_argument("--out", default="out/run", help="output folder (default: out/run)")

    pa = sub.add_parser("paper", help="reproduce the paper's simulation study with a REPORT.md")
    pa.add_argument("--out", default="out/paper", help="output folder (default: out/paper)")

    c = sub.add_parser("campaign", help="run a Monte Carlo campaign from a TOML spec")
    c.add_argument("spec", help="campaign spec (TOML), e.g. examples/benchmark.toml")
    c.add_argument("--out", default="out/campaign", help="output folder; an interrupted "
                   "campaign resumes from the chunks already there (default: out/campaign)")
    c.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask distributed scheduler (e.g. tcp://127.0.0.1:8786); "
                        "default: this machine's cores")
    return p


def _check_out(out: str) -> Path:
    """The output folder's parent must exist or be creatable, and be writable."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(f"output folder is a file: {out!r}")
    probe = path if path.exists() else path.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"output folder is not writable: {out!r}")
    return path


def _staging(out: Path) -> Path:
    """A fresh folder beside out, moved into place only when complete."""
    parent = out.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=parent))
    except OSError as e:
        raise InputError(f"output folder is not writable: {str(out)!r} ({e.strerror})") from None


def _publish(stage: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for item in stage.iterdir():
        target = out / item.name
        if target.is_dir():
            shutil.rmtree(target)
        os.replace(item, target)
    stage.rmdir()


def _scenario_from_args(a: argparse.Namespace):
    from .control import MSSCConfig
    from .detection import DetectorConfig
    from .faults import Fault
    from .observer import ObserverConfig
    from .params import PRESETS
    from .scenarios import ROBUST_MSSC
    from .sensors import SensorConfig
    from .simulation import Scenario

    spin = a.controller == "spin"
    observer = a.observer or ("luenberger" if spin else "theorem1")
    limits = (a.observer_limits or ("none" if spin else "table2")) == "table2"
    persistence = a.persistence or (2 if spin else 1)
    tau = a.deriv_tau if a.deriv_tau is not None else (ROBUST_MSSC.deriv_tau if spin else 0.0)
    bl = a.boundary if a.boundary is not None else (ROBUST_MSSC.boundary if spin else 0.0)
    motor = 0 if a.fault_motor == "none" else int(a.fault_motor)
    if motor and not a.fault_time < a.duration:
        raise InputError(
            f"fault time {a.fault_time:g} s is outside the run (0 to {a.duration:g} s)")
    try:
        return Scenario(
            plant=PRESETS[a.preset],
            fault=Fault(motor, a.fault_time, a.fault_severity),
            sensors=SensorConfig(angle_noise=a.noise, rate_noise=a.rate_noise,
                                 gyro_range_deg_s=a.gyro_range),
            observer=ObserverConfig(kind=observer, limits=limits),
            detector=DetectorConfig(a.threshold, a.threshold, persistence),
            mssc=MSSCConfig(boundary=bl, deriv_tau=tau),
            scheme=a.controller,
            switch_delay=a.switch_delay,
            path=a.path,
            duration=a.duration,
            seed=a.seed,
        )
    except ValueError as e:
        raise InputError(str(e)) from None


def scenario_json(scn) -> dict:
    d = asdict(scn)
    d["model"] = d["model"] or d["plant"]
    return json.loads(json.dumps(d, default=float))


def _cmd_run(a: argparse.Namespace) -> int:
    scn = _scenario_from_args(a)
    out = _check_out(a.out)
    from .simulation import simulate

    res = simulate(scn)
    stage = _staging(out)
    try:
        (stage / "metrics.json").write_text(json.dumps(res.metrics, indent=2) + "\n")
        (stage / "scenario.json").write_text(json.dumps(scenario_json(scn), indent=2) + "\n")
        res.write_csv(stage / "timeseries.csv")
        if not a.no_figures:
            from .plots import run_figures

            label = (f"{a.controller}, {scn.observer.kind} observer, {a.preset} preset, "
                     f"fault: motor {a.fault_motor} at {a.fault_time:g} s")
            run_figures(res, stage, label)
        _publish(stage, out)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
    m = res.metrics
    status = f"crashed ({m['crash_reason']}) at {m['crash_time_s']:.3f} s" if m["crashed"] \
        else f"flew {m['sim_time_s']:.1f} s"
    det = (f"detected at {m['detection_time_s']:.3f} s, isolated motor {m['isolated_motor']}"
           if m["detected"] else "no detection")
    print(f"quadftc run: {status}; {det}; wall {m['wall_time_s'] * 1e3:.1f} ms -> {out}")
    return 0


def _cmd_paper(a: argparse.Namespace) -> int:
    out = _check_out(a.out)
    from .paper import write_study

    stage = _staging(out)
    try:
        summary = write_study(stage)
        _publish(stage, out)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
    print(f"quadftc paper: {summary} -> {out / 'REPORT.md'}")
    return 0


def _cmd_campaign(a: argparse.Namespace) -> int:
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
        if a.scheduler:
            import distributed  # noqa: F401
    except ImportError as e:
        raise InputError(f"campaigns need the 'campaign' extra ({e.name} is missing): "
                         "pip install 'quadftc[campaign]'") from None
    import time

    from .campaign import SpecError, load_spec, pending_flights, run_campaign
    from .summary import write_summary

    try:
        spec = load_spec(a.spec)
    except SpecError as e:
        raise InputError(f"spec {a.spec}: {e}") from None
    out = _check_out(a.out)
    t0 = time.perf_counter()
    try:
        ran = pending_flights(spec, out)
        df = run_campaign(spec, out, a.scheduler)
    except SpecError as e:
        raise InputError(str(e)) from None
    except OSError as e:
        if a.scheduler:
            raise InputError(f"cannot reach the Dask scheduler {a.scheduler!r}: {e}") from None
        raise
    wall = time.perf_counter() - t0
    timing = {"wall_s": wall, "flights_run": int(ran), "flights_per_s": ran / wall if wall else 0,
              "scheduler": a.scheduler or "local cores"}
    s = write_summary(df, out, spec.campaign["name"], timing)
    print(f"quadftc campaign: {ran} flights run, {s['flights']} in the table, {wall:.1f} s "
          f"-> {out / 'SUMMARY.md'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        a = _parser().parse_args(argv)
        if a.version:
            from . import __version__

            print(__version__)
            return 0
        if a.command == "run":
            return _cmd_run(a)
        if a.command == "paper":
            return _cmd_paper(a)
        if a.command == "campaign":
            return _cmd_campaign(a)
        raise InputError("a command is needed: run, paper or campaign (see quadftc --help)")
    except InputError as e:
        print(f"quadftc: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("quadftc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
