"""Command line: `quadftc run | paper | campaign | attribute | envelope | replay | animate |
vehicle | path`.

Bad input prints one line naming the bad value on stderr and exits with 2; nothing is
written then. A flight that crashes is a result, not an error. Warnings (a measured inertia
slightly outside the triangle inequality, say) are one line each on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any, Literal, NoReturn

from ._schema import MAX_DURATION_S, MAX_SEED, InputError, PhysicsWarning

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
CONTROLLERS = {"aftc": "the paper's AFTC (MSSC, FDI, then Eq. 33-35)",
               "mssc": "the MSSC without switching",
               "pid": "the PID fail-safe of the paper's ref. [8]",
               "spin": "the MSSC, then the spinning two-rotor controller"}
MAX_NAME = 255  # bytes of one path component on common file systems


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


def _number_list(kind: str, lo: float, hi: float, most: int = 100):
    one = _number(kind, lo, hi=hi)

    def parse(text: str) -> list[float]:
        items = [t for t in text.split(",") if t.strip()]
        if not 1 <= len(items) <= most:
            raise argparse.ArgumentTypeError(f"{kind}: 1 to {most} comma-separated values, "
                                             f"got {text!r}")
        values = sorted({one(t.strip()) for t in items})
        return values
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
    from .studies.scenarios import ROBUST_MSSC

    p = _Parser(prog="quadftc", description="Active fault-tolerant control of quadrotors.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    r = sub.add_parser("run", help="simulate one flight and write metrics, time series, figures")
    r.add_argument("--vehicle", "--preset", dest="vehicle", default="paper", metavar="NAME|FILE",
                   help="preset (paper, physical, crazyflie, x450, x500) or a vehicle file "
                        "(.toml); default: paper. --preset is the old name of this option")
    r.add_argument("--controller", choices=list(CONTROLLERS), default="aftc",
                   help="; ".join(f"{k}: {d}" for k, d in CONTROLLERS.items()))
    r.add_argument("--observer", choices=["theorem1", "luenberger"], default=None,
                   help="default: theorem1 (the paper); luenberger with --controller spin")
    r.add_argument("--observer-limits", choices=["table2", "none"], default=None,
                   help="clip the observed state to Table 2 (default: table2; none with "
                        "--controller spin)")
    r.add_argument("--fault", action="append", default=None, metavar="KEY=VALUE,...",
                   help="a rotor fault, e.g. motor=2,type=stuck,at=22 (repeatable); keys "
                        "motor, type (loss, off, stuck, intermittent, degrading), at, until, "
                        "severity, speed, period, duty, ramp (docs/faults.md)")
    r.add_argument("--fault-motor", choices=["none", "1", "2", "3", "4"], default=None,
                   help="short form: this motor loses --fault-severity of its thrust at "
                        "--fault-time (default: motor 1 at 22 s; none for a healthy flight)")
    r.add_argument("--fault-time", type=_number("fault time [s]", 0.0, hi=MAX_DURATION_S),
                   default=None)
    r.add_argument("--fault-severity", type=_number("fault severity", 0.0, hi=1.0), default=None,
                   help="1 = complete loss, 0.5 = half of the rotor's effect left")
    r.add_argument("--duration", type=_number("duration [s]", 0.0, lo_open=True,
                                              hi=MAX_DURATION_S), default=50.0)
    r.add_argument("--noise", type=_number("angle noise std [rad]", 0.0, hi=1.0), default=0.0,
                   help="std of the white noise on sensed angles [rad]")
    r.add_argument("--rate-noise", type=_number("rate noise std [rad/s]", 0.0, hi=10.0),
                   default=0.0)
    r.add_argument("--gyro-range", type=_number("gyro range [deg/s]", 0.0, lo_open=True,
                                                hi=1e6),
                   default=2000.0, help="sensed body rates are clipped to +-this [deg/s]")
    r.add_argument("--detector", choices=["paper", "rate"], default=None,
                   help="paper: angle residuals (Sec. 3.1); rate: body-rate residuals "
                        "(docs/detection.md); default: rate with --controller spin, else paper")
    r.add_argument("--threshold", type=_number("threshold [rad]", 0.0, lo_open=True, hi=math.pi),
                   default=None, help="paper detector: sigma_phi = sigma_theta [rad] "
                                      "(default: 0.02)")
    r.add_argument("--loss-threshold", type=_number("loss threshold", 0.0, lo_open=True, hi=1.0),
                   default=None, help="rate detector: lost thrust, in units of the rotor's "
                                      "hover thrust, that raises the alarm (default: the rule "
                                      "of docs/detection.md from the vehicle and --rate-noise)")
    r.add_argument("--persistence", type=_integer("persistence", 1, 10_000), default=None,
                   help="consecutive samples beyond the threshold before a fault is declared "
                        "(default: 1; 2 for the paper detector with --controller spin)")
    r.add_argument("--switch-delay", type=_number("switch delay [s]", 0.0, hi=60.0), default=0.0)
    r.add_argument("--partial-threshold", type=_number("partial threshold", 0.0, hi=1.0),
                   default=None,
                   help="with --controller spin: an isolated loss whose estimated lost fraction "
                        "is below this re-weights the four rotors; at or above it the rotor is "
                        "switched off (default: the vehicle's partial-loss limit, docs/gains.md; "
                        "0: every isolation a complete loss)")
    r.add_argument("--spin", action="append", default=None, metavar="KEY=VALUE,...",
                   help="with --controller spin: the spinning controller's settings, any field "
                        "of SpinConfig, e.g. pair_only=true,boost=0 (repeatable; values are "
                        "numbers, true/false, or none for ki; docs/spinning-flight.md)")
    r.add_argument("--deriv-tau", type=_number("derivative filter tau [s]", 0.0, hi=10.0),
                   default=None,
                   help="MSSC: 0 = the paper's raw backward differences, >0 = filtered "
                        f"(default on paper/physical: 0, {ROBUST_MSSC.deriv_tau:g} with "
                        "--controller spin; other vehicles: 1/K_m, docs/gains.md)")
    r.add_argument("--incremental-tau", type=_number("incremental form tau [s]", 0.0, hi=1.0),
                   default=None,
                   help="MSSC's incremental form (INDI) before the switch, its low-pass [s]: "
                        "0 = off (default: 1/(5 K_m) with --controller spin, else 0; "
                        "docs/spinning-flight.md, section 3)")
    r.add_argument("--boundary", type=_number("boundary layer", 0.0, hi=100.0), default=None,
                   help="MSSC: 0 = the paper's sgn(s), >0 = sat(s/boundary) "
                        f"(default on paper/physical: 0, {ROBUST_MSSC.boundary:g} with "
                        "--controller spin; other vehicles: 0.05, docs/gains.md)")
    r.add_argument("--path", default="paper", metavar="NAME|FILE",
                   help="paper, hover, circle, figure8, line, waypoints, or a path file "
                        "(.toml or .csv); default: paper (docs/paths.md)")
    r.add_argument("--seed", type=_integer("seed", 0, MAX_SEED), default=0)
    r.add_argument("--no-figures", action="store_true", help="write metrics and series only")
    r.add_argument("--animate", action="store_true",
                   help="also write animation.gif (3-D view at 25 frames per second)")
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

    e = sub.add_parser("envelope", help="sweep the fault-to-switch latency against the fault "
                       "time, per motor: heat map, CSV and ENVELOPE.md")
    e.add_argument("--vehicle", default="physical", metavar="NAME|FILE",
                   help="preset name or vehicle file (default: physical)")
    e.add_argument("--path", default="paper", metavar="NAME|FILE", help="default: paper")
    e.add_argument("--max-delay", type=_number("max delay [s]", 0.0, hi=5.0), default=0.3,
                   help="largest switch delay [s] (default: 0.3)")
    e.add_argument("--delay-step", type=_number("delay step [s]", 0.0, lo_open=True, hi=5.0),
                   default=0.025, help="step of the switch delay [s] (default: 0.025)")
    e.add_argument("--fault-times", type=_number_list("fault times [s]", 0.0, MAX_DURATION_S),
                   default=None, metavar="T1,T2,...",
                   help="fault times [s] along the path (default: 12,22,32,42)")
    e.add_argument("--out", default="out/envelope", help="output folder (default: "
                   "out/envelope)")

    at = sub.add_parser("attribute", help="re-fly a campaign's lost flights with one source "
                        "of trouble removed at a time: ATTRIBUTION.md and attribution.csv")
    at.add_argument("campaign_dir", metavar="DIR", help="folder written by quadftc campaign")
    at.add_argument("--max-lost", type=_number("max lost flights", 1.0, hi=10_000.0),
                    default=10_000, help="re-fly at most this many lost flights, in flight "
                    "order (default: 10000)")

    an = sub.add_parser("animate", help="render a run folder (quadftc run) as a 3-D animation")
    an.add_argument("run_dir", metavar="RUN_DIR", help="folder written by quadftc run")
    an.add_argument("--out", required=True, metavar="FILE", help=".gif, or .mp4 with ffmpeg")
    an.add_argument("--fps", type=_number("frames per second", 0.0, lo_open=True, hi=120.0),
                    default=25.0)

    rp = sub.add_parser("replay", help="replay a PX4 flight log (or a folder of logs) through "
                        "the detectors")
    rp.add_argument("log", metavar="LOG|DIR", help="a .ulg file, or a folder of .ulg files or "
                    "ulog2csv CSV files")
    rp.add_argument("--vehicle", default="x450", metavar="NAME|FILE",
                    help="the vehicle flown (needs a [throttle_map]; default: x450)")
    rp.add_argument("--labels", default=None, metavar="FILE",
                    help="CSV log,fault_time_s,motor[,type] to score the replay")
    rp.add_argument("--detector", choices=["paper", "rate"], default="rate")
    rp.add_argument("--loss-threshold", type=_number("loss threshold", 0.0, lo_open=True,
                                                     hi=1.0), default=None,
                    help="rate detector threshold (default: the rule, from the log's gyro noise)")
    rp.add_argument("--motor-channels", default=None, metavar="C1,C2,C3,C4",
                    help="actuator_outputs channels (1-based) of motors 1-4, e.g. 5,6,7,8 "
                    "(default: from the log's PWM_*_FUNCn / MOT_ORDERING parameters, else "
                    "1,2,3,4; docs/replay.md)")
    rp.add_argument("--no-figures", action="store_true")
    rp.add_argument("--out", default="out/replay", help="output folder (default: out/replay)")

    v = sub.add_parser("vehicle", help="print a vehicle as a complete vehicle file (TOML)")
    v.add_argument("name", metavar="NAME|FILE", help="preset name or vehicle file")

    pt = sub.add_parser("path", help="print a path as a complete path file (TOML) with what it "
                                     "asks of a vehicle")
    pt.add_argument("name", metavar="NAME|FILE",
                    help="paper, hover, circle, figure8, line, waypoints, or a path file "
                         "(.toml or .csv)")
    pt.add_argument("--vehicle", default="paper", metavar="NAME|FILE",
                    help="preset or vehicle file the demands are checked against (default: "
                         "paper)")
    pt.add_argument("--duration", type=_number("duration [s]", 0.0, lo_open=True,
                                               hi=MAX_DURATION_S), default=50.0,
                    help="flight time [s] the path is sampled over (default: 50, as "
                         "quadftc run)")
    return p


def _check_out(out: str) -> Path:
    """The output folder must be a folder or creatable, with a writable ancestor."""
    path = Path(out)
    if not out.strip():
        raise InputError("output folder is empty: ''")
    for part in path.parts:
        if len(os.fsencode(part)) > MAX_NAME:
            raise InputError(f"output folder name is too long ({len(os.fsencode(part))} bytes, "
                             f"at most {MAX_NAME}): {part[:40]!r}...")
    if path.is_symlink() and not path.exists():
        raise InputError(f"output folder is a dangling symbolic link: {out!r}")
    if path.exists() and not path.is_dir():
        raise InputError(f"output folder is a file: {out!r}")
    probe = path if path.exists() else path.parent
    while not probe.exists() and probe != probe.parent:
        if probe.is_symlink():
            raise InputError(f"output folder is under a dangling symbolic link: {str(probe)!r}")
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"output folder is under a file: {str(probe)!r}")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"output folder is not writable: {out!r}")
    try:  # access() says yes to root on /proc and read-only mounts: try it
        os.rmdir(tempfile.mkdtemp(prefix=".quadftc-probe-", dir=probe))
    except OSError as e:
        raise InputError(f"output folder is not writable: {out!r} ({e.strerror})") from None
    return path


def _staging(out: Path) -> Path:
    """A fresh folder beside out, moved into place only when complete."""
    parent = out.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{out.name[:40]}.partial-", dir=parent))
    except OSError as e:
        raise InputError(f"output folder is not writable: {str(out)!r} ({e.strerror})") from None


def _publish(stage: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for item in stage.iterdir():
        target = out / item.name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(item, target)
    stage.rmdir()


def _write_staged(out: Path, write) -> Any:
    """Run write(stage) in a staging folder and move its files into out when it succeeds."""
    stage = _staging(out)
    try:
        result = write(stage)
        _publish(stage, out)
        return result
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)


def _faults_from_args(a: argparse.Namespace):
    from .plant.faults import Fault, parse_fault_arg
    from .studies.scenarios import FAULT_TIME

    short = (a.fault_motor, a.fault_time, a.fault_severity)
    if a.fault:
        if any(v is not None for v in short):
            raise InputError("use --fault or --fault-motor/--fault-time/--fault-severity, "
                             "not both")
        return tuple(parse_fault_arg(text) for text in a.fault)
    motor = a.fault_motor or "1"
    if motor == "none":
        if a.fault_time is not None or a.fault_severity is not None:
            raise InputError("--fault-time and --fault-severity need a --fault-motor")
        return ()
    at = FAULT_TIME if a.fault_time is None else a.fault_time
    if not at < a.duration:
        default = (" (the default: --fault-time sets it, --fault-motor none flies without a "
                   "fault)" if a.fault_time is None else "")
        raise InputError(f"fault time {at:g} s{default} is outside the run (0 to "
                         f"{a.duration:g} s)")
    sev = 1.0 if a.fault_severity is None else a.fault_severity
    return (Fault(int(motor), at, sev),)


def _spin_from_args(texts: list[str] | None):
    """SpinConfig from --spin's ``key=value,...`` texts (the fields of SpinConfig)."""
    import dataclasses

    from ._schema import key_values, validate
    from .control.spinning import SpinConfig

    if not texts:
        return SpinConfig()
    names = [f.name for f in dataclasses.fields(SpinConfig)]
    flags = {f.name for f in dataclasses.fields(SpinConfig) if isinstance(f.default, bool)}
    given: dict[str, str] = {}
    for text in texts:
        key_values("--spin", text, names, given)
    data: dict[str, object] = {}
    for key, value in given.items():
        if key in flags or value in ("true", "false"):
            if value not in ("true", "false"):
                raise InputError(f"--spin {key}={value}: {key} must be true or false, got "
                                 f"{value!r}")
            data[key] = value == "true"
        elif value == "none":
            data[key] = None
        else:
            try:
                data[key] = float(value)
            except ValueError:
                raise InputError(f"--spin {key}={value}: {key} must be a number, true, false "
                                 f"or none, got {value!r}") from None
    return validate(SpinConfig, data, f"--spin {','.join(texts)}: ")


def _scenario_from_args(a: argparse.Namespace):
    from pydantic import ValidationError

    from ._schema import explain, replace
    from .control.gains import detector_for, mssc_for, observer_for
    from .fdi.detection import DetectorConfig
    from .fdi.observer import ObserverConfig
    from .paths import load_path
    from .plant.sensors import SensorConfig
    from .plant.vehicle import load_vehicle
    from .simulation import Scenario

    spin = a.controller == "spin"
    observer: Literal["theorem1", "luenberger"] = a.observer or (
        "luenberger" if spin else "theorem1")
    limits = (a.observer_limits or ("none" if spin else "table2")) == "table2"
    kind: Literal["paper", "rate"] = a.detector or ("rate" if spin else "paper")
    if kind == "rate" and a.threshold is not None:
        raise InputError("--threshold is the paper detector's; the rate detector's is "
                         "--loss-threshold")
    if kind == "paper" and a.loss_threshold is not None:
        raise InputError("--loss-threshold is the rate detector's; the paper detector's is "
                         "--threshold")
    persistence = a.persistence or (2 if spin and kind == "paper" else 1)
    if a.spin and not spin:
        raise InputError("--spin sets the spinning controller; it needs --controller spin")
    if a.partial_threshold is not None and not spin:
        raise InputError("--partial-threshold sets the spinning scheme's supervisor; it needs "
                         "--controller spin")
    try:
        spin_cfg = _spin_from_args(a.spin)
        vehicle = load_vehicle(a.vehicle)
        path = load_path(a.path)
        faults = _faults_from_args(a)
        mssc = mssc_for(vehicle, robust=spin)
        thr = 0.02 if a.threshold is None else a.threshold
        detector = detector_for(vehicle, kind, a.rate_noise, Scenario().dt,
                                DetectorConfig(thr, thr, persistence))
        if a.loss_threshold is not None:
            detector = replace(detector, loss_threshold=a.loss_threshold)
        if a.deriv_tau is not None:
            mssc = replace(mssc, deriv_tau=a.deriv_tau)
        if a.boundary is not None:
            mssc = replace(mssc, boundary=a.boundary)
        if a.incremental_tau is not None:
            mssc = replace(mssc, incremental_tau=a.incremental_tau)
        return Scenario(
            plant=vehicle,
            faults=faults,
            sensors=SensorConfig(angle_noise_rad=a.noise, rate_noise_rad_s=a.rate_noise,
                                 gyro_range_deg_s=a.gyro_range),
            observer=observer_for(vehicle, ObserverConfig(kind=observer, limits=limits)),
            detector=detector,
            mssc=mssc,
            scheme=a.controller,
            switch_delay=a.switch_delay,
            partial_threshold=a.partial_threshold,
            spin=spin_cfg,
            path=path,
            duration=a.duration,
            seed=a.seed,
        )
    except ValidationError as e:
        raise InputError(explain(e)) from None


def scenario_json(scn) -> dict:
    """The scenario as JSON-ready data, as flown: model = plant if not given, the spinning
    position loop's ki its integral_gain if the rule's (None)."""
    import dataclasses

    d = dataclasses.asdict(scn)
    d["model"] = d["model"] or d["plant"]
    d["spin"]["ki"] = scn.spin.integral_gain
    return json.loads(json.dumps(d, default=float, allow_nan=False))


def _dump(obj) -> str:
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


def _warn_beyond_limits(scn, motors) -> None:
    """One warning per motor whose loss leaves scn's vehicle a steady spin beyond the spinning
    controller's limits (read from the design cache where it has them)."""
    from ._schema import warn
    from .control.spinning import beyond_limits

    for motor in motors:
        why = beyond_limits(scn.vehicle, scn.spin, motor)
        if why:
            warn(why)


def _cmd_run(a: argparse.Namespace) -> int:
    scn = _scenario_from_args(a)
    out = _check_out(a.out)
    from .paths import CsvPath, noise_hint
    from .simulation import simulate

    if scn.scheme == "spin":  # the faults that can reach the lost mode (not a partial loss)
        _warn_beyond_limits(scn, sorted({f.motor for f in scn.faults
                                         if f.severity >= scn.partial_limit}))

    res = simulate(scn)

    def write(stage: Path) -> None:
        (stage / "metrics.json").write_text(_dump(res.metrics))
        (stage / "scenario.json").write_text(_dump(scenario_json(scn)))
        res.write_csv(stage / "timeseries.csv")
        if not a.no_figures:
            from .plots import run_figures

            faults = "; ".join(f"motor {f.motor} {f.type} at {f.at:g} s" for f in scn.faults)
            label = (f"{a.controller}, {scn.observer.kind} observer, vehicle {scn.plant.name}, "
                     f"path {scn.path.label}, fault: {faults or 'none'}")
            run_figures(res, stage, label)
        if a.animate:
            from .animation import animate_run

            animate_run(stage, stage / "animation.gif")

    _write_staged(out, write)
    m = res.metrics
    status = f"crashed ({m['crash_reason']}) at {m['crash_time_s']:.3f} s" if m["crashed"] \
        else f"flew {m['sim_time_s']:.1f} s"
    if m["flip_time_s"] is not None:
        status += f", flipped at {m['flip_time_s']:.3f} s"
    det = (f"detected at {m['detection_time_s']:.3f} s, isolated motor {m['isolated_motor']}"
           if m["detected"] else "no detection")
    _say(f"quadftc run: {status}; {det}; wall {m['wall_time_s'] * 1e3:.1f} ms -> {out}")
    lost_after_fault = (m["crashed"] and m["fault_time_s"] is not None
                        and m["crash_time_s"] >= m["fault_time_s"])
    lost_before_fault = m["crashed"] and not lost_after_fault
    if lost_before_fault and isinstance(scn.path, CsvPath):
        _say(f"quadftc run: hint: {noise_hint(scn.path)}")
    if lost_after_fault and scn.scheme != "spin":
        _say(f"quadftc run: hint: --controller {scn.scheme} is {CONTROLLERS[scn.scheme]}; "
             "--controller spin is quadftc's controller for flying on after a rotor is lost "
             "(README, 'Beyond the paper')")
    return 0


def _cmd_paper(a: argparse.Namespace) -> int:
    out = _check_out(a.out)
    from .studies.paper import write_study

    summary = _write_staged(out, write_study)
    _say(f"quadftc paper: {summary} -> {out / 'REPORT.md'}")
    return 0


def _cmd_vehicle(a: argparse.Namespace) -> int:
    from .control.spinning import recovery_lines
    from .plant.vehicle import load_vehicle

    v = load_vehicle(a.name)
    weight = v.mass_kg * v.gravity_m_s2
    speeds = ", ".join(f"{s:.0f}" for s in v.hover_speeds)
    acc = ", ".join(f"{x:.0f}" for x in v.hover_angular_acceleration)
    lines = [v.to_toml().rstrip("\n"), "",
             f"# Derived (comments, not read back): thrust-to-weight "
             f"{v.max_thrust_n / weight:.2f}; hover speeds {speeds} rad/s; angular "
             f"acceleration from the hover (roll, pitch, yaw) {acc} rad/s^2 (docs/gains.md).",
             "# After a complete loss, the spinning controller's relaxed hover "
             "(docs/spinning-flight.md):"]
    _say("\n".join(lines + [f"#   {line}" for line in recovery_lines(v)]))
    return 0


def _cmd_path(a: argparse.Namespace) -> int:
    from .paths import load_path
    from .paths.describe import comment, describe_path, path_toml
    from .plant.vehicle import load_vehicle

    path = load_path(a.name)
    vehicle = load_vehicle(a.vehicle)
    lines = describe_path(path, vehicle, a.duration)
    _say(path_toml(path) + "\n# Derived (comments, not read back):\n"
         + "\n".join(comment(f"  {line}") for line in lines))
    return 0


def _cmd_envelope(a: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .paths import load_path
    from .plant.vehicle import load_vehicle
    from .studies import envelope as E

    vehicle = load_vehicle(a.vehicle)
    path = load_path(a.path)
    steps = int(math.floor(a.max_delay / a.delay_step + 1e-9))
    if steps + 1 > 1000:
        raise InputError(f"--max-delay / --delay-step gives {steps + 1} delays (at most 1000)")
    delays = [round(i * a.delay_step, 6) for i in range(steps + 1)]
    times = a.fault_times or list(E.DEFAULT_FAULT_TIMES_S)
    scns = E.envelope_scenarios(vehicle, path, delays, times)  # every input checked first
    out = _check_out(a.out)
    _warn_beyond_limits(scns[0], range(1, 5))
    total = len(delays) * len(times) * 4
    _say(f"quadftc envelope: {total} flights ({len(delays)} delays x {len(times)} fault times "
         f"x 4 motors) on {vehicle.name}")
    with tqdm(total=total, unit="flight", file=sys.stderr, dynamic_ncols=True,
              disable=None) as bar:
        env = E.run_envelope(vehicle, path, delays, times, progress=bar.update)

    def write(stage: Path) -> None:
        E.write_csv(env, stage / "envelope.csv")
        E.figure(env, stage / "envelope.png")
        (stage / "ENVELOPE.md").write_text(E.markdown(env))

    _write_staged(out, write)
    best = ", ".join(f"motor {k}: {E.ms_text(env.largest_survived(k)[0])}"
                     for k in env.motors)
    _say(f"quadftc envelope: largest switch delay survived at every fault time: {best} -> "
         f"{out / 'ENVELOPE.md'}")
    return 0


def _cmd_replay(a: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .plant.vehicle import load_vehicle
    from .replay import core, logs
    from .replay import report as rep
    from .replay.channels import parse_channels

    if a.detector == "paper" and a.loss_threshold is not None:
        raise InputError("--loss-threshold is the rate detector's")
    channels = parse_channels(a.motor_channels) if a.motor_channels is not None else None
    vehicle = load_vehicle(a.vehicle)
    src = Path(a.log)
    labels = rep.read_labels(Path(a.labels)) if a.labels else {}
    folder = src.is_dir()
    if folder:
        found = logs.logs_in_folder(src)
        if not found:
            raise InputError(f"folder {a.log!r} holds no .ulg file and no ulog2csv log")
    else:
        if not src.exists():
            raise InputError(f"log {a.log!r} does not exist")
        found = [(src.name, src)]
    names = {n for n, _ in found}
    unknown = sorted(set(labels) - names)
    if unknown:
        raise InputError(f"labels file names log {unknown[0]!r}, which is not in {a.log!r}")
    out = _check_out(a.out)
    results = []
    with tqdm(total=len(found), unit="log", file=sys.stderr, dynamic_ncols=True,
              disable=None if folder else True) as bar:
        for name, where in found:
            lg = (logs.read_csv_folder(where, name, channels) if where.is_dir()
                  else logs.read_ulog(where, channels))
            r = core.replay(lg, vehicle, a.detector, a.loss_threshold)
            results.append((name, r, labels.get(name)))
            bar.update(1)

    def write_one(dest: Path, name: str, r, label) -> dict:
        m = {"log": name, **rep.metrics(r, label)}
        (dest / "metrics.json").write_text(_dump(m))
        rep.write_series(r, dest / "timeseries.csv")
        if not a.no_figures:
            rep.figures(r, dest, f"{name} on {vehicle.name}: {a.detector} detector", label)
        return m

    def write(stage: Path) -> list[dict]:
        if not folder:
            rows = [write_one(stage, *results[0])]
            (stage / "REPLAY.md").write_text(rep.markdown(rows, None, vehicle.name, a.detector))
            return rows
        rows = []
        for name, r, label in results:
            sub = stage / Path(name).stem
            sub.mkdir()
            rows.append(write_one(sub, name, r, label))
        rep.write_table(rows, stage / "table.csv")
        summ = rep.summary(rows, bool(labels))
        (stage / "summary.json").write_text(_dump(summ))
        (stage / "REPLAY.md").write_text(rep.markdown(rows, summ, vehicle.name, a.detector))
        return rows

    rows = _write_staged(out, write)
    for m in rows:
        det = (f"alarm at {m['detection_time_s']:.3f} s, motor {m['isolated_motor']}"
               if m["detected"] else "no alarm")
        score = ""
        if m.get("fault_time_s") is not None:
            score = (" (false alarm)" if m["false_alarm"] else
                     f" ({1e3 * m['detection_delay_s']:.1f} ms after the fault)"
                     if m["detection_delay_s"] is not None else " (fault missed)")
        damaged = "; damaged log" if m["log_damaged"] else ""
        _say(f"quadftc replay: {m['log']}: {det}{score}; airborne {m['airborne_s']:.1f} s"
             f"{damaged}")
    _say(f"quadftc replay: {len(rows)} log(s) -> {out}")
    return 0


def _cmd_animate(a: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .animation import animate_run

    out = Path(a.out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise InputError(f"--out {a.out!r}: the file must end in .gif or .mp4")
    if out.exists() and out.is_dir():
        raise InputError(f"--out {a.out!r} is a folder")
    parent = _check_out(str(out.parent)) if str(out.parent) not in ("", ".") else Path(".")
    stage = parent / f".{out.name}.partial{out.suffix}"
    try:
        with tqdm(unit="frame", file=sys.stderr, dynamic_ncols=True, disable=None) as bar:
            n = animate_run(Path(a.run_dir), stage, a.fps, progress=bar.update)
        os.replace(stage, out)
    finally:
        if stage.exists():
            stage.unlink()
    _say(f"quadftc animate: {n} frames -> {out}")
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
    from .studies.campaign import run_campaign_cli

    return run_campaign_cli(a.spec, _check_out(a.out), a.scheduler, _say)


def _cmd_attribute(a: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .studies.attribution import run_attribution_cli

    if a.max_lost != int(a.max_lost):
        raise InputError(f"--max-lost must be a whole number, got {a.max_lost:g}")
    folder = _check_out(a.campaign_dir)

    def bar(total: int):
        return tqdm(total=total, unit="flight", file=sys.stderr, dynamic_ncols=True,
                    disable=None)

    return run_attribution_cli(folder, int(a.max_lost), _write_staged, _say, bar)


def _say(text: str) -> None:
    """Print to stdout; a reader that closed the pipe (quadftc ... | head) is not an error."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    lines = [ln.strip() for ln in str(message).splitlines() if ln.strip()]
    text = lines[0] if lines else category.__name__  # a library's may start with a newline
    print(f"quadftc: warning: {text}", file=sys.stderr)


COMMANDS = {"run": _cmd_run, "paper": _cmd_paper, "campaign": _cmd_campaign,
            "attribute": _cmd_attribute, "envelope": _cmd_envelope, "replay": _cmd_replay,
            "animate": _cmd_animate, "vehicle": _cmd_vehicle, "path": _cmd_path}


def main(argv: list[str] | None = None) -> int:
    from pydantic import ValidationError

    from ._schema import explain

    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default", PhysicsWarning)
            a = _parser().parse_args(argv)
            if a.version:
                from . import __version__

                _say(__version__)
                return 0
            if a.command not in COMMANDS:
                raise InputError("a command is needed: run, paper, campaign, attribute, envelope, "
                                 "replay, animate, vehicle or path (see quadftc --help)")
            return COMMANDS[a.command](a)
    except InputError as e:
        print(f"quadftc: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValidationError as e:
        print(f"quadftc: error: {explain(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("quadftc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        warnings.showwarning = old_show


if __name__ == "__main__":
    sys.exit(main())
