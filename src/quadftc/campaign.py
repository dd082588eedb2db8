"""Monte Carlo campaigns: thousands of randomised flights through the same compiled core.

A campaign is a TOML spec (see examples/benchmark.toml): detector/controller
pairs, paths, healthy and faulty flights, fault distribution, disturbances,
parameter uncertainty, an optional threshold sweep, a seed. Flights are cut
into chunks; each chunk runs as one batch (`simulate_batch`, parallel over
cores) here, or as one Dask task on a cluster. Finished chunks are kept on
disk as Parquet files, so an interrupted campaign resumes where it stopped.
Every flight's configuration comes from (seed, path, flight index) alone:
the same spec gives the same table whatever the chunking, the scheduler or
the order in which chunks finish.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .control import MSSCConfig
from .detection import DetectorConfig
from .disturbances import TURBULENCE_W20, Uncertainty, WindConfig
from .faults import NO_FAULT, Fault
from .observer import KINDS as OBSERVERS
from .observer import ObserverConfig
from .params import PRESETS
from .reference import PATHS
from .scenarios import ROBUST_MSSC
from .sensors import SensorConfig
from .simulation import Scenario, simulate_batch
from .supervision import SCHEMES


class SpecError(ValueError):
    """A campaign spec that does not validate; the message names the key and value."""


# ---------------------------------------------------------------- the spec schema

def _num(lo: float | None = None, hi: float | None = None, lo_open: bool = False):
    def check(key: str, v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SpecError(f"{key} must be a finite number, got {v!r}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise SpecError(f"{key} must be {'>' if lo_open else '>='} {lo:g}, got {v!r}")
        if hi is not None and v > hi:
            raise SpecError(f"{key} must be <= {hi:g}, got {v!r}")
        return float(v)
    return check


def _int(lo: int, hi: int | None = None):
    def check(key: str, v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise SpecError(f"{key} must be an integer, got {v!r}")
        if v < lo or (hi is not None and v > hi):
            raise SpecError(f"{key} must be in [{lo}, {hi if hi is not None else 'inf'}], "
                            f"got {v!r}")
        return v
    return check


def _choice(options):
    def check(key: str, v: Any) -> str:
        if v not in options:
            raise SpecError(f"{key} must be one of {sorted(options)}, got {v!r}")
        return v
    return check


def _bool(key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise SpecError(f"{key} must be true or false, got {v!r}")
    return v


def _text(key: str, v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise SpecError(f"{key} must be a non-empty string, got {v!r}")
    return v


def _range(lo: float, hi: float):
    """A value or a [min, max] pair, drawn uniformly per flight."""
    one = _num(lo, hi)

    def check(key: str, v: Any) -> tuple[float, float]:
        if isinstance(v, list):
            if len(v) != 2:
                raise SpecError(f"{key} must be a number or [min, max], got {v!r}")
            a, b = one(key, v[0]), one(key, v[1])
            if a > b:
                raise SpecError(f"{key} must have min <= max, got {v!r}")
            return a, b
        x = one(key, v)
        return x, x
    return check


def _list(item, allow_empty: bool = False):
    def check(key: str, v: Any) -> list:
        if not isinstance(v, list) or (not v and not allow_empty):
            raise SpecError(f"{key} must be a non-empty list, got {v!r}")
        return [item(f"{key}[{i}]", x) for i, x in enumerate(v)]
    return check


SCHEMA: dict[str, dict[str, Any]] = {
    "campaign": {"name": _text, "seed": _int(0, 2**63 - 1), "duration_s": _num(0, lo_open=True),
                 "healthy_runs": _int(0), "faulty_runs": _int(0), "chunk_size": _int(1),
                 "paths": _list(_choice(PATHS))},
    "vehicle": {"preset": _choice(PRESETS)},
    "vehicle.uncertainty": {"mass": _num(0, 0.3), "inertia": _num(0, 0.3),
                            "thrust_factor": _num(0, 0.3), "drag_factor": _num(0, 0.3),
                            "motor_time_constant": _num(0, 0.3)},
    "sensors": {"angle_noise_rad": _num(0), "rate_noise_rad_s": _num(0),
                "gyro_bias_rad_s": _num(0), "gyro_range_deg_s": _num(0, lo_open=True),
                "position_noise_m": _num(0)},
    "wind": {"mean_speed_m_s": _range(0, 30), "turbulence": _choice(TURBULENCE_W20),
             "altitude_m": _num(0, lo_open=True)},
    "faults": {"motors": _list(_int(1, 4)), "time_window_s": _range(0, 1e6),
               "severity": _range(0, 1)},
    "pairs": {"name": _text, "controller": _choice(SCHEMES), "observer": _choice(OBSERVERS),
              "observer_limits": _bool, "threshold_rad": _num(0, lo_open=True),
              "persistence": _int(1), "robust_mssc": _bool, "confirm_loss": _num(0, 1)},
    "sweep": {"pair": _text, "healthy_runs": _int(0), "faulty_runs": _int(0),
              "thresholds_rad": _list(_num(0, lo_open=True)), "persistence": _list(_int(1)),
              "confirm_loss": _list(_num(0, 1))},
}
REQUIRED = {"campaign": ("name", "seed", "duration_s", "healthy_runs", "faulty_runs"),
            "pairs": ("name", "controller", "observer")}
DEFAULTS: dict[str, dict[str, Any]] = {
    "campaign": {"chunk_size": 100, "paths": ["paper"]},
    "vehicle": {"preset": "physical"},
    "vehicle.uncertainty": {},
    "sensors": {"angle_noise_rad": 0.0, "rate_noise_rad_s": 0.0, "gyro_bias_rad_s": 0.0,
                "gyro_range_deg_s": 2000.0, "position_noise_m": 0.0},
    "wind": {"mean_speed_m_s": (0.0, 0.0), "turbulence": "none", "altitude_m": 1.0},
    "faults": {"motors": [1, 2, 3, 4], "time_window_s": (12.0, 45.0), "severity": (1.0, 1.0)},
    "pairs": {"observer_limits": True, "threshold_rad": 0.02, "persistence": 1,
              "robust_mssc": False, "confirm_loss": 0.0},
}


def _check_table(path: str, table: Any) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise SpecError(f"[{path}] must be a table, got {table!r}")
    schema = SCHEMA[path]
    out: dict[str, Any] = dict(DEFAULTS.get(path, {}))
    for key, value in table.items():
        full = f"{path}.{key}"
        if isinstance(value, dict) and f"{path}.{key}" in SCHEMA:
            continue
        if key not in schema:
            near = difflib.get_close_matches(key, list(schema), n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise SpecError(f"unknown key '{full}'{hint}")
        out[key] = schema[key](full, value)
    for key in REQUIRED.get(path, ()):
        if key not in out:
            raise SpecError(f"missing key '{path}.{key}'")
    return out


@dataclass(frozen=True)
class Pair:
    """A detector/controller pair of the campaign."""

    name: str
    controller: str
    observer: str
    observer_limits: bool = True
    threshold_rad: float = 0.02
    persistence: int = 1
    robust_mssc: bool = False
    confirm_loss: float = 0.0


@dataclass(frozen=True)
class Spec:
    """A validated campaign spec (all values checked, defaults filled)."""

    raw: dict[str, Any]
    text: str
    campaign: dict[str, Any]
    vehicle: dict[str, Any]
    uncertainty: dict[str, Any]
    sensors: dict[str, Any]
    wind: dict[str, Any]
    faults: dict[str, Any]
    pairs: tuple[Pair, ...]
    sweep: dict[str, Any] | None = None
    groups: tuple[Group, ...] = field(default=())

    @property
    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Group:
    """Flights of one pair on one path: `healthy` healthy ones, then `faulty` ones."""

    index: int
    pair: Pair
    path: str
    path_index: int
    healthy: int
    faulty: int
    sweep: bool = False

    @property
    def n(self) -> int:
        return self.healthy + self.faulty


def parse_spec(text: str) -> Spec:
    """Validate a TOML campaign spec; SpecError names the bad key and value."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"not valid TOML: {e}") from None
    for key in raw:
        if key not in ("campaign", "vehicle", "sensors", "wind", "faults", "pairs", "sweep"):
            near = difflib.get_close_matches(key, list(SCHEMA), n=1)
            hint = f" (did you mean '[{near[0]}]'?)" if near else ""
            raise SpecError(f"unknown table '[{key}]'{hint}")
    if "campaign" not in raw:
        raise SpecError("missing table '[campaign]'")
    camp = _check_table("campaign", raw["campaign"])
    veh_raw = raw.get("vehicle", {})
    vehicle = _check_table("vehicle", veh_raw)
    unc = _check_table("vehicle.uncertainty", veh_raw.get("uncertainty", {})
                       if isinstance(veh_raw, dict) else {})
    sensors = _check_table("sensors", raw.get("sensors", {}))
    wind = _check_table("wind", raw.get("wind", {}))
    faults = _check_table("faults", raw.get("faults", {}))
    if camp["duration_s"] <= faults["time_window_s"][1] and camp["faulty_runs"] > 0:
        raise SpecError(f"faults.time_window_s must end before campaign.duration_s = "
                        f"{camp['duration_s']:g}, got {list(faults['time_window_s'])}")
    pairs_raw = raw.get("pairs")
    if not isinstance(pairs_raw, list) or not pairs_raw:
        raise SpecError("at least one [[pairs]] entry is needed")
    pairs = []
    for i, p in enumerate(pairs_raw):
        d = _check_table("pairs", p)
        pairs.append(Pair(**d))
        if [q.name for q in pairs].count(d["name"]) > 1:
            raise SpecError(f"pairs[{i}].name repeats {d['name']!r}")
    sweep = None
    if "sweep" in raw:
        sweep = _check_table("sweep", raw["sweep"])
        for k in ("pair", "thresholds_rad", "persistence"):
            if k not in sweep:
                raise SpecError(f"missing key 'sweep.{k}'")
        if sweep["pair"] not in [p.name for p in pairs]:
            raise SpecError(f"sweep.pair must name one of the pairs, got {sweep['pair']!r}")
        sweep.setdefault("healthy_runs", camp["healthy_runs"])
        sweep.setdefault("faulty_runs", camp["faulty_runs"])
    spec = Spec(raw, text, camp, vehicle, unc, sensors, wind, faults, tuple(pairs), sweep)
    return _with_groups(spec)


def _with_groups(spec: Spec) -> Spec:
    groups: list[Group] = []
    for pi, path in enumerate(spec.campaign["paths"]):
        for pair in spec.pairs:
            groups.append(Group(len(groups), pair, path, pi, spec.campaign["healthy_runs"],
                                spec.campaign["faulty_runs"]))
    if spec.sweep is not None:
        base = next(p for p in spec.pairs if p.name == spec.sweep["pair"])
        for cf in spec.sweep.get("confirm_loss", [base.confirm_loss]):
            for th in spec.sweep["thresholds_rad"]:
                for pe in spec.sweep["persistence"]:
                    pair = Pair(f"{base.name} sigma={th:g} N={pe} confirm={cf:g}",
                                base.controller, base.observer, base.observer_limits, th, pe,
                                base.robust_mssc, cf)
                    groups.append(Group(len(groups), pair, spec.campaign["paths"][0], 0,
                                        spec.sweep["healthy_runs"], spec.sweep["faulty_runs"],
                                        sweep=True))
    return Spec(spec.raw, spec.text, spec.campaign, spec.vehicle, spec.uncertainty,
                spec.sensors, spec.wind, spec.faults, spec.pairs, spec.sweep, tuple(groups))


def load_spec(path: str | os.PathLike) -> Spec:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise SpecError(f"cannot read spec {str(p)!r}: {e.strerror}") from None
    return parse_spec(text)


# ---------------------------------------------------------------- flights

def flight(spec: Spec, group: Group, i: int) -> tuple[Scenario, dict[str, Any]]:
    """Flight i of a group: its scenario and the row fields that describe it.

    Fault, wind, vehicle and noise seed depend on (seed, path, i) only, so every
    pair flies the same flights (common random numbers)."""
    ss = np.random.SeedSequence([spec.campaign["seed"], group.path_index, i])
    rng = np.random.default_rng(ss)
    noise_seed = int(ss.generate_state(1, dtype=np.uint32)[0])
    nominal = PRESETS[spec.vehicle["preset"]]
    plant = Uncertainty(**spec.uncertainty).sample(nominal, rng)
    lo, hi = spec.wind["mean_speed_m_s"]
    wind = WindConfig(mean_speed=float(rng.uniform(lo, hi)),
                      mean_direction=float(rng.uniform(0, 2 * np.pi)),
                      turbulence=spec.wind["turbulence"], altitude=spec.wind["altitude_m"])
    healthy = i < group.healthy
    motors = spec.faults["motors"]
    k = int(motors[rng.integers(len(motors))])
    t_f = float(rng.uniform(*spec.faults["time_window_s"]))
    sev = float(rng.uniform(*spec.faults["severity"]))
    fault = NO_FAULT if healthy else Fault(k, round(t_f, 3), sev)
    pr = group.pair
    s = spec.sensors
    scn = Scenario(
        plant=plant, model=nominal, fault=fault,
        sensors=SensorConfig(angle_noise=s["angle_noise_rad"], rate_noise=s["rate_noise_rad_s"],
                             gyro_range_deg_s=s["gyro_range_deg_s"],
                             pos_noise=s["position_noise_m"], gyro_bias=s["gyro_bias_rad_s"]),
        observer=ObserverConfig(kind=pr.observer, limits=pr.observer_limits),
        detector=DetectorConfig(pr.threshold_rad, pr.threshold_rad, pr.persistence,
                                confirm=pr.confirm_loss),
        mssc=ROBUST_MSSC if pr.robust_mssc else MSSCConfig(),
        scheme=pr.controller, path=group.path, duration=spec.campaign["duration_s"],
        seed=noise_seed, log_every=0, wind=wind,
    )
    row = {"group": group.index, "pair": pr.name, "controller": pr.controller,
           "observer": pr.observer, "threshold_rad": pr.threshold_rad,
           "persistence": pr.persistence, "confirm_loss": pr.confirm_loss,
           "sweep": group.sweep, "path": group.path,
           "flight": i, "seed": noise_seed, "healthy": healthy,
           "true_mass_kg": plant.m, "true_b": plant.b, "wind_mean_m_s": wind.mean_speed}
    return scn, row


def chunks(spec: Spec) -> list[tuple[int, int]]:
    """(group, chunk) pairs covering every flight."""
    size = spec.campaign["chunk_size"]
    return [(g.index, c) for g in spec.groups for c in range(math.ceil(g.n / size))]


def run_chunk(spec_text: str, group_index: int, chunk: int, threads: int | None = None):
    """Run one chunk as one batch; returns its rows as a pandas DataFrame.

    The same function serves the local runner and the Dask workers."""
    import pandas as pd

    if threads is not None:
        import numba

        most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        numba.set_num_threads(max(1, min(threads, most)))
    spec = parse_spec(spec_text)
    g = spec.groups[group_index]
    size = spec.campaign["chunk_size"]
    idx = range(chunk * size, min(g.n, (chunk + 1) * size))
    made = [flight(spec, g, i) for i in idx]
    results = simulate_batch([s for s, _ in made])
    rows = []
    for (_, row), res in zip(made, results, strict=True):
        m = dict(res.metrics)
        m.pop("wall_time_s")
        rows.append({**row, **m})
    df = _typed(pd.DataFrame(rows))
    df["quadftc_version"] = __version__
    df["spec_name"] = spec.campaign["name"]
    df["spec_digest"] = spec.digest
    df["campaign_seed"] = spec.campaign["seed"]
    return df


TEXT_COLUMNS = {"pair", "controller", "observer", "path", "crash_reason", "mode_after_switch"}
BOOL_COLUMNS = {"healthy", "sweep", "detected", "false_alarm", "crashed"}
INT_COLUMNS = {"group", "flight", "seed", "persistence"}


def _typed(df):
    """One dtype per column whatever a chunk holds (None -> NaN in numeric columns)."""
    import pandas as pd

    for c in df.columns:
        if c in TEXT_COLUMNS:
            df[c] = df[c].astype("string")
        elif c in BOOL_COLUMNS:
            df[c] = df[c].astype(bool)
        elif c in INT_COLUMNS:
            df[c] = df[c].astype("int64")
        elif c == "isolation_correct":
            df[c] = df[c].astype("boolean")
        else:
            df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    return df


# ---------------------------------------------------------------- running

class Progress:
    """A one-line progress bar on stderr (a line per 10 % when not a terminal)."""

    def __init__(self, total_chunks: int, total_flights: int, done_chunks: int = 0,
                 done_flights: int = 0, stream=sys.stderr) -> None:
        self.tc, self.tf = total_chunks, total_flights
        self.c, self.f = done_chunks, done_flights
        self.f0 = done_flights
        self.t0 = time.perf_counter()
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.last_decile = -1

    def update(self, flights: int) -> None:
        self.c += 1
        self.f += flights
        dt = max(time.perf_counter() - self.t0, 1e-9)
        rate = (self.f - self.f0) / dt
        eta = (self.tf - self.f) / rate if rate > 0 else float("inf")
        frac = self.f / max(self.tf, 1)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        line = (f"[{bar}] {self.c}/{self.tc} chunks, {self.f}/{self.tf} flights, "
                f"{rate:.0f} flights/s, ETA {eta:.0f} s")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.c == self.tc else ""))
            self.stream.flush()
        elif int(frac * 10) > self.last_decile or self.c == self.tc:
            self.last_decile = int(frac * 10)
            self.stream.write(line + "\n")
            self.stream.flush()


def _chunk_path(out: Path, g: int, c: int) -> Path:
    return out / "chunks" / f"g{g:03d}-c{c:05d}.parquet"


def _write_chunk(df, path: Path) -> None:
    tmp = path.with_suffix(".tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def prepare_out(spec: Spec, out: Path) -> list[tuple[int, int]]:
    """Create or reopen the campaign folder; returns the chunks still to run."""
    meta = out / "campaign.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        if old.get("spec_digest") != spec.digest:
            raise SpecError(f"output folder {str(out)!r} holds another campaign (spec digest "
                            f"{old.get('spec_digest')}, this spec {spec.digest}); "
                            "use another --out")
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    (out / "spec.toml").write_text(spec.text)
    meta.write_text(json.dumps({"spec_digest": spec.digest, "name": spec.campaign["name"],
                                "quadftc_version": __version__,
                                "seed": spec.campaign["seed"]}, indent=2) + "\n")
    return [(g, c) for g, c in chunks(spec) if not _chunk_path(out, g, c).exists()]


def pending_flights(spec: Spec, out: Path) -> int:
    """Flights whose chunk is not yet on disk in out (all of them for a new folder)."""
    return sum(_flights_in(spec, g, c) for g, c in chunks(spec)
               if not _chunk_path(out, g, c).exists())


def _flights_in(spec: Spec, g: int, c: int) -> int:
    size = spec.campaign["chunk_size"]
    return min(spec.groups[g].n, (c + 1) * size) - c * size


def run_local(spec: Spec, out: Path, todo: list[tuple[int, int]], progress: Progress) -> None:
    for g, c in todo:
        df = run_chunk(spec.text, g, c)
        _write_chunk(df, _chunk_path(out, g, c))
        progress.update(len(df))


def run_dask(spec: Spec, out: Path, todo: list[tuple[int, int]], progress: Progress,
             client) -> None:
    """One Dask task per chunk; the client writes each chunk as it completes."""
    from distributed import as_completed

    nthreads = client.nthreads()
    per_task = max(1, min(nthreads.values()) if nthreads else 1)
    futures = {client.submit(run_chunk, spec.text, g, c, per_task, pure=False,
                             key=f"quadftc-{spec.digest}-g{g}-c{c}"): (g, c)
               for g, c in todo}
    for fut in as_completed(futures):
        g, c = futures[fut]
        df = fut.result()
        _write_chunk(df, _chunk_path(out, g, c))
        progress.update(len(df))


def collect(spec: Spec, out: Path):
    """All chunks, in flight order, as one table; also written as Parquet and CSV."""
    import pandas as pd

    parts = [pd.read_parquet(_chunk_path(out, g, c)) for g, c in chunks(spec)]
    df = pd.concat(parts, ignore_index=True).sort_values(["group", "flight"],
                                                          ignore_index=True)
    df.to_parquet(out / "flights.parquet", index=False)
    df.to_csv(out / "flights.csv", index=False)
    return df


def run_campaign(spec: Spec, out: Path, scheduler: str | None = None,
                 stream=sys.stderr) -> Any:
    """Run (or resume) a campaign into out; returns the flights table.

    With a scheduler address the chunks run as Dask tasks; the scheduler is reached
    before anything is written."""
    client = None
    if scheduler:
        from distributed import Client

        client = Client(scheduler, timeout="10s")
    try:
        todo = prepare_out(spec, out)
        total_f = sum(g.n for g in spec.groups)
        done_f = total_f - sum(_flights_in(spec, g, c) for g, c in todo)
        n_chunks = len(chunks(spec))
        progress = Progress(n_chunks, total_f, n_chunks - len(todo), done_f, stream)
        if todo:
            if client is not None:
                run_dask(spec, out, todo, progress, client)
            else:
                run_local(spec, out, todo, progress)
    finally:
        if client is not None:
            client.close()
    return collect(spec, out)
