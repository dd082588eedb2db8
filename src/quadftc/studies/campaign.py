"""Monte Carlo campaigns: thousands of randomised flights through the same compiled core.

A campaign is a TOML spec (examples/benchmark.toml, docs/campaigns.md): detector/controller
pairs, vehicles and paths (names or files), healthy and faulty flights, the fault
distribution (rotors, times, types, severities), disturbances, parameter uncertainty, an
optional threshold sweep, a seed. Every table of the spec is validated by the same typed
values the API uses (quadftc._schema), before anything is written or flown.

Flights are cut into chunks; each chunk runs as one batch (`simulate_batch`, parallel over
cores) here, or as one Dask task on a cluster. Finished chunks are kept on disk as Parquet
files, so an interrupted campaign resumes where it stopped. Every flight's configuration
comes from (seed, vehicle, path, flight index) alone: the same spec gives the same table
whatever the chunking, the scheduler or the order in which chunks finish.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import time
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal, cast

import numpy as np
from pydantic import ValidationError, field_validator

from .._build import build_digest
from .._schema import (
    MAX_DURATION_S,
    Flag,
    InputError,
    bounds,
    check_range,
    explain,
    frozen,
    near_hint,
    replace,
)
from .._version import __version__
from ..control.gains import detector_for, mssc_for, observer_for
from ..control.mssc import MSSCConfig
from ..control.spinning import SpinConfig, tables_kept
from ..fdi.detection import DetectorConfig
from ..fdi.observer import ObserverConfig
from ..paths import check_feasible, load_path
from ..plant.disturbances import Altitude, Turbulence, Uncertainty, WindConfig, WindSpeed
from ..plant.faults import FAULT_TYPES, Fault, FaultType
from ..plant.sensors import SensorConfig
from ..plant.vehicle import N_ROTORS, Vehicle, load_vehicle
from ..simulation import Scenario, simulate_batch


class SpecError(InputError):
    """A campaign spec that does not validate; the message names the key and value."""


MAX_RUNS = 1_000_000  # flights per group (pair x vehicle x path) and kind
MAX_FLIGHTS = 5_000_000  # flights in one campaign
MAX_LIST = 50  # entries in a list of the spec
CAMPAIGN_SEED_MAX = 2**63 - 1


Delay = Annotated[float, bounds(0.0, 60.0)]


def _pair_range(v: Any) -> Any:
    """A number x is the range [x, x]; [min, max] stays."""
    if isinstance(v, int | float) and not isinstance(v, bool):
        return (v, v)
    return v


@frozen
class CampaignTable:
    """[campaign]: label, root seed, flight length [s], flights per group, chunk size,
    vehicles and paths (names or files), switch latency range [s] drawn per flight."""

    name: str
    seed: Annotated[int, bounds(0, CAMPAIGN_SEED_MAX)]
    duration_s: Annotated[float, bounds(gt=0.0, le=MAX_DURATION_S)]
    healthy_runs: Annotated[int, bounds(0, MAX_RUNS)]
    faulty_runs: Annotated[int, bounds(0, MAX_RUNS)]
    chunk_size: Annotated[int, bounds(1, 10_000)] = 100
    paths: tuple[str, ...] = ("paper",)
    vehicles: tuple[str, ...] = ("physical",)
    switch_delay_s: tuple[Delay, Delay] = (0.0, 0.0)

    @field_validator("switch_delay_s", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        return _pair_range(v)

    def __post_init__(self) -> None:
        if not (0 < len(self.name) <= 200 and self.name.isprintable()):
            raise ValueError(f"campaign.name must be 1-200 printable characters, got "
                             f"{self.name!r}")
        for key in ("paths", "vehicles"):
            items = getattr(self, key)
            if not 1 <= len(items) <= MAX_LIST:
                raise ValueError(f"campaign.{key} needs 1 to {MAX_LIST} entries, got {len(items)}")
            if len(set(items)) != len(items):
                raise ValueError(f"campaign.{key} repeats an entry: {list(items)}")
        check_range("campaign.switch_delay_s", self.switch_delay_s)


@frozen
class WindTable:
    """[wind]: mean wind speed [m/s] (a value or [min, max], drawn per flight, random
    direction), turbulence level, altitude [m] of the gust model."""

    mean_speed_m_s: tuple[WindSpeed, WindSpeed] = (0.0, 0.0)
    turbulence: Turbulence = "none"
    altitude_m: Altitude = 1.0

    @field_validator("mean_speed_m_s", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        return _pair_range(v)

    def __post_init__(self) -> None:
        check_range("wind.mean_speed_m_s", self.mean_speed_m_s)


Seconds = Annotated[float, bounds(1e-3, 1e4)]
Duty = Annotated[float, bounds(gt=0.0, lt=1.0)]
Length = Annotated[float, bounds(1e-3, MAX_DURATION_S)]
Instant = Annotated[float, bounds(0.0, MAX_DURATION_S)]
Window = tuple[Instant, Instant]
Fraction = Annotated[float, bounds(0.0, 1.0)]
Weight = Annotated[float, bounds(gt=0.0, le=1e6)]


@frozen
class FaultsTable:
    """[faults]: which rotors, when [s], which types (a list, or a table of weights), how much;
    period [s] and duty of intermittent faults, ramp [s] of degrading ones, and an optional
    length [s] after which the rotor recovers. Each range is a value or [min, max]."""

    motors: tuple[Annotated[int, bounds(1, N_ROTORS)], ...] = (1, 2, 3, 4)
    time_window_s: Window = (12.0, 45.0)
    severity: tuple[Fraction, Fraction] = (1.0, 1.0)
    types: dict[FaultType, Weight] | tuple[FaultType, ...] = ("loss",)
    period_s: tuple[Seconds, Seconds] = (0.5, 0.5)
    duty: tuple[Duty, Duty] = (0.5, 0.5)
    ramp_s: tuple[Seconds, Seconds] = (1.0, 1.0)
    length_s: tuple[Length, Length] | None = None

    @field_validator("time_window_s", "severity", "period_s", "duty", "ramp_s",
                              "length_s", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        return _pair_range(v)

    def __post_init__(self) -> None:
        if not 1 <= len(self.motors) <= MAX_LIST:
            raise ValueError(f"faults.motors needs 1 to {MAX_LIST} entries")
        if not self.types:
            raise ValueError("faults.types needs at least one type")
        for key in ("time_window_s", "severity", "period_s", "duty", "ramp_s", "length_s"):
            if getattr(self, key) is not None:
                check_range(f"faults.{key}", getattr(self, key))
        names = self.types if isinstance(self.types, tuple) else tuple(self.types)
        phase, dt = self.period_s[0] * min(self.duty[0], 1.0 - self.duty[1]), Scenario().dt
        if "intermittent" in names and phase < dt:  # as Scenario checks each flight
            raise ValueError(f"faults.period_s {list(self.period_s)} with faults.duty "
                             f"{list(self.duty)} allow a phase of {phase:.3g} s, shorter than "
                             f"one step (dt = {dt} s)")

    @property
    def type_weights(self) -> tuple[tuple[str, ...], np.ndarray]:
        if isinstance(self.types, dict):
            names = tuple(self.types)
            w = np.array([self.types[n] for n in names], dtype=float)
        else:
            names = tuple(self.types)
            w = np.ones(len(names))
        return names, w / w.sum()


@frozen
class Pair:
    """A detector/controller pair of the campaign ([[pairs]])."""

    name: str
    controller: Literal["aftc", "mssc", "pid", "spin"]
    observer: Literal["theorem1", "luenberger"]
    observer_limits: Flag = True
    threshold_rad: Annotated[float, bounds(gt=0.0, le=np.pi)] = 0.02
    persistence: Annotated[int, bounds(1, 10_000)] = 1
    robust_mssc: Flag = False
    confirm_loss: Annotated[float, bounds(0.0, 1.0)] = 0.0
    detector: Literal["paper", "rate"] = "paper"
    loss_threshold: Annotated[float, bounds(gt=0.0, le=1.0)] | None = None
    incremental_tau_s: Annotated[float, bounds(0.0, 1.0)] | None = None
    partial_threshold: Annotated[float, bounds(0.0, 1.0)] | None = None
    spin: SpinConfig = SpinConfig()

    def __post_init__(self) -> None:
        if not (0 < len(self.name) <= 200 and self.name.isprintable()):
            raise ValueError(f"pairs.name must be 1-200 printable characters, got {self.name!r}")
        if self.partial_threshold is not None and self.controller != "spin":
            raise ValueError(f"pairs.partial_threshold sets the spinning scheme's supervisor; "
                             f"pair {self.name!r} has controller {self.controller!r}")


@frozen
class SweepTable:
    """[sweep]: the pair flown again for every (confirmation, threshold, persistence)."""

    pair: str
    thresholds_rad: tuple[Annotated[float, bounds(gt=0.0, le=np.pi)], ...]
    persistence: tuple[Annotated[int, bounds(1, 10_000)], ...]
    confirm_loss: tuple[Annotated[float, bounds(0.0, 1.0)], ...] | None = None
    healthy_runs: Annotated[int, bounds(0, MAX_RUNS)] | None = None
    faulty_runs: Annotated[int, bounds(0, MAX_RUNS)] | None = None

    def __post_init__(self) -> None:
        for key in ("thresholds_rad", "persistence", "confirm_loss"):
            v = getattr(self, key)
            if v is not None and not 1 <= len(v) <= MAX_LIST:
                raise ValueError(f"sweep.{key} needs 1 to {MAX_LIST} entries, got {len(v)}")


TABLES: dict[str, Any] = {"campaign": CampaignTable, "uncertainty": Uncertainty,
                          "sensors": SensorConfig, "wind": WindTable, "faults": FaultsTable,
                          "pairs": Pair, "sweep": SweepTable}
REQUIRED_TABLES = ("campaign", "pairs")


@dataclasses.dataclass(frozen=True)
class Group:
    """Flights of one pair on one vehicle and path: `healthy` healthy ones, then `faulty`."""

    index: int
    pair: Pair
    vehicle: str
    vehicle_index: int
    path: str
    path_index: int
    healthy: int
    faulty: int
    sweep: bool = False

    @property
    def n(self) -> int:
        return self.healthy + self.faulty


@dataclasses.dataclass(frozen=True)
class Spec:
    """A validated campaign spec (all values checked, defaults filled)."""

    raw: dict[str, Any]
    text: str
    campaign: CampaignTable
    uncertainty: Uncertainty
    sensors: SensorConfig
    wind: WindTable
    faults: FaultsTable
    pairs: tuple[Pair, ...]
    sweep: SweepTable | None
    groups: tuple[Group, ...]

    @property
    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def n_flights(self) -> int:
        return sum(g.n for g in self.groups)


def _unknown_keys(where: str, table: Any, cls: Any) -> None:
    """SpecError for a key the table's type does not have, with the nearest valid key."""
    if not isinstance(table, dict):
        raise SpecError(f"[{where}] must be a table, got {table!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    for key in table:
        if key not in names:
            hint = near_hint(key, names)
            raise SpecError(f"unknown key '{where}.{key}'{hint}")


def _table(where: str, data: Any, cls: Any) -> Any:
    _unknown_keys(where, data, cls)
    try:
        return cls(**data)
    except ValidationError as e:
        raise SpecError(explain(e, "spec: ", f"{where}.")) from None


def parse_spec(text: str) -> Spec:
    """Validate a TOML campaign spec; SpecError names the bad key and value."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"not valid TOML: {e}") from None
    for key in raw:
        if key not in TABLES:
            hint = near_hint(key, list(TABLES), "'[{}]'")
            if key == "vehicle":
                hint = " (vehicles go in campaign.vehicles, uncertainty in [uncertainty])"
            raise SpecError(f"unknown table '[{key}]'{hint}")
    for key in REQUIRED_TABLES:
        if key not in raw:
            raise SpecError(f"missing table '[{key}]'" if key == "campaign"
                            else "at least one [[pairs]] entry is needed")
    camp = _table("campaign", raw["campaign"], CampaignTable)
    unc = _table("uncertainty", raw.get("uncertainty", {}), Uncertainty)
    sensors = _table("sensors", raw.get("sensors", {"gyro_range_deg_s": 2000.0}), SensorConfig)
    wind = _table("wind", raw.get("wind", {}), WindTable)
    faults = _table("faults", raw.get("faults", {}), FaultsTable)
    if camp.faulty_runs > 0 and not faults.time_window_s[1] < camp.duration_s:
        raise SpecError(f"faults.time_window_s must end before campaign.duration_s = "
                        f"{camp.duration_s:g}, got {list(faults.time_window_s)}")
    pairs_raw = raw["pairs"]
    if not isinstance(pairs_raw, list) or not pairs_raw:
        raise SpecError("at least one [[pairs]] entry is needed")
    if len(pairs_raw) > MAX_LIST:
        raise SpecError(f"at most {MAX_LIST} [[pairs]], got {len(pairs_raw)}")
    pairs: list[Pair] = []
    for i, p in enumerate(pairs_raw):
        pair = _table(f"pairs[{i}]", p, Pair)
        if pair.name in [q.name for q in pairs]:
            raise SpecError(f"pairs[{i}].name repeats {pair.name!r}")
        pairs.append(pair)
    sweep = None
    if "sweep" in raw:
        sweep = _table("sweep", raw["sweep"], SweepTable)
        if sweep.pair not in [p.name for p in pairs]:
            raise SpecError(f"sweep.pair must name one of the pairs, got {sweep.pair!r}")
    try:  # every vehicle and path loads, fits, and takes the spreads
        paths = [load_path(p) for p in camp.paths]
        for name in camp.vehicles:
            vehicle = load_vehicle(name)
            try:
                unc.check(vehicle)
            except ValueError as e:
                raise SpecError(f"spec: [uncertainty]: {e}") from None
            for path in paths:
                check_feasible(path, vehicle, camp.duration_s)
    except SpecError:
        raise
    except InputError as e:
        raise SpecError(f"spec: {e}") from None
    spec = Spec(raw, text, camp, unc, sensors, wind, faults, tuple(pairs), sweep, ())
    spec = dataclasses.replace(spec, groups=_groups(spec))
    if spec.n_flights == 0:
        raise SpecError("the spec has no flights (healthy_runs = faulty_runs = 0)")
    if spec.n_flights > MAX_FLIGHTS:
        raise SpecError(f"the spec has {spec.n_flights} flights, more than {MAX_FLIGHTS}")
    return spec


def _groups(spec: Spec) -> tuple[Group, ...]:
    c = spec.campaign
    groups: list[Group] = []
    for vi, veh in enumerate(c.vehicles):
        for pi, path in enumerate(c.paths):
            for pair in spec.pairs:
                groups.append(Group(len(groups), pair, veh, vi, path, pi, c.healthy_runs,
                                    c.faulty_runs))
    if spec.sweep is not None:
        sw = spec.sweep
        base = next(p for p in spec.pairs if p.name == sw.pair)
        for cf in sw.confirm_loss or (base.confirm_loss,):
            for th in sw.thresholds_rad:
                for pe in sw.persistence:
                    pair = dataclasses.replace(base, name=f"{base.name} sigma={th:g} N={pe} "
                                                          f"confirm={cf:g}",
                                               threshold_rad=th, persistence=pe, confirm_loss=cf)
                    groups.append(Group(len(groups), pair, c.vehicles[0], 0, c.paths[0], 0,
                                        c.healthy_runs if sw.healthy_runs is None
                                        else sw.healthy_runs,
                                        c.faulty_runs if sw.faulty_runs is None
                                        else sw.faulty_runs, sweep=True))
    return tuple(groups)


def load_spec(path: str | os.PathLike) -> Spec:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise SpecError(f"spec {str(p)!r} is not UTF-8 text") from None
    except OSError as e:
        raise SpecError(f"cannot read spec {str(p)!r}: {e.strerror}") from None
    return parse_spec(text)


# ---------------------------------------------------------------- flights

@lru_cache(maxsize=64)
def _vehicle(name: str):
    return load_vehicle(name)


@lru_cache(maxsize=64)
def _path(name: str):
    return load_path(name)


def _mssc(pr: Pair, nominal: Vehicle) -> MSSCConfig:
    """The pair's MSSC on the nominal vehicle (gains.mssc_for), its incremental form's
    low-pass replaced where the pair gives incremental_tau_s."""
    m = mssc_for(nominal, pr.robust_mssc)
    if pr.incremental_tau_s is not None:
        m = replace(m, incremental_tau=pr.incremental_tau_s)
    return m


def _detector(pr: Pair, nominal, spec) -> DetectorConfig:
    """The pair's detector on the nominal vehicle (the rate detector's threshold by its rule
    from the spec's gyro noise unless the pair gives loss_threshold)."""
    base = DetectorConfig(pr.threshold_rad, pr.threshold_rad, pr.persistence,
                          confirm=pr.confirm_loss)
    det = detector_for(nominal, pr.detector, spec.sensors.rate_noise_rad_s,
                       Scenario().dt, base)
    if pr.detector == "rate" and pr.loss_threshold is not None:
        det = replace(det, loss_threshold=pr.loss_threshold)
    return det


def _draw_fault(ft: FaultsTable, rng: np.random.Generator) -> Fault:
    motor = int(ft.motors[rng.integers(len(ft.motors))])
    at = round(float(rng.uniform(*ft.time_window_s)), 3)
    names, weights = ft.type_weights
    kind = cast(FaultType, str(names[int(rng.choice(len(names), p=weights))]))
    sev = float(rng.uniform(*ft.severity))
    period = float(rng.uniform(*ft.period_s))
    duty = float(rng.uniform(*ft.duty))
    ramp = float(rng.uniform(*ft.ramp_s))
    until = None if ft.length_s is None else at + float(rng.uniform(*ft.length_s))
    extra: dict[str, Any] = {}
    if kind in ("loss", "intermittent", "degrading"):
        extra["severity"] = sev
    if kind == "intermittent":
        extra.update(period=period, duty=duty)
    if kind == "degrading":
        extra["ramp"] = ramp
    return Fault(motor, at, type=kind, until=until, **extra)


def flight(spec: Spec, group: Group, i: int) -> tuple[Scenario, dict[str, Any]]:
    """Flight i of a group: its scenario and the row fields that describe it.

    Fault, wind, vehicle, latency and noise seed depend on (seed, vehicle, path, i) only, so
    every pair flies the same flights (common random numbers)."""
    ss = np.random.SeedSequence([spec.campaign.seed, group.vehicle_index, group.path_index, i])
    rng = np.random.default_rng(ss)
    noise_seed = int(ss.generate_state(1, dtype=np.uint32)[0])
    nominal = _vehicle(group.vehicle)
    plant = spec.uncertainty.sample(nominal, rng)
    lo, hi = spec.wind.mean_speed_m_s
    wind = WindConfig(mean_speed_m_s=float(rng.uniform(lo, hi)),
                      mean_direction_rad=float(rng.uniform(0, 2 * np.pi)),
                      turbulence=spec.wind.turbulence, altitude_m=spec.wind.altitude_m)
    healthy = i < group.healthy
    fault = _draw_fault(spec.faults, rng)
    delay = float(rng.uniform(*spec.campaign.switch_delay_s))
    pr = group.pair
    scn = Scenario(
        plant=plant, model=nominal, faults=() if healthy else (fault,),
        sensors=spec.sensors,
        observer=observer_for(nominal, ObserverConfig(kind=pr.observer,
                                                      limits=pr.observer_limits)),
        detector=_detector(pr, nominal, spec),
        mssc=_mssc(pr, nominal), spin=pr.spin,
        scheme=pr.controller, path=_path(group.path), duration=spec.campaign.duration_s,
        seed=noise_seed, log_every=0, wind=wind, switch_delay=delay,
        partial_threshold=pr.partial_threshold,
    )
    row = {"group": group.index, "pair": pr.name, "controller": pr.controller,
           "observer": pr.observer, "detector": pr.detector,
           "threshold_rad": pr.threshold_rad,
           "persistence": pr.persistence, "confirm_loss": pr.confirm_loss,
           "sweep": group.sweep, "vehicle": group.vehicle, "path": group.path,
           "flight": i, "seed": noise_seed, "healthy": healthy,
           "fault_type": None if healthy else fault.type,
           "switch_delay_s": delay, "true_mass_kg": plant.mass_kg,
           "true_thrust_coefficient": plant.thrust_coefficient,
           "wind_mean_m_s": wind.mean_speed_m_s}
    return scn, row


def chunks(spec: Spec) -> list[tuple[int, int]]:
    """(group, chunk) pairs covering every flight."""
    size = spec.campaign.chunk_size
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
    size = spec.campaign.chunk_size
    idx = range(chunk * size, min(g.n, (chunk + 1) * size))
    made = [flight(spec, g, i) for i in idx]
    results = simulate_batch([s for s, _ in made])
    rows = []
    for (_, row), res in zip(made, results, strict=True):
        m = dict(res.metrics)
        m.pop("wall_time_s")
        m["faults"] = json.dumps(m["faults"])
        rows.append({**row, **m})
    df = _typed(pd.DataFrame(rows))
    df["quadftc_version"] = __version__
    df["build_digest"] = build_digest()
    df["spec_name"] = spec.campaign.name
    df["spec_digest"] = spec.digest
    df["campaign_seed"] = spec.campaign.seed
    return df


TEXT_COLUMNS = {"pair", "controller", "observer", "vehicle", "path", "crash_reason",
                "mode_after_switch", "fault_type", "faults"}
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

def _chunk_path(out: Path, g: int, c: int) -> Path:
    return out / "chunks" / f"g{g:03d}-c{c:05d}.parquet"


def _flights_in(spec: Spec, g: int, c: int) -> int:
    size = spec.campaign.chunk_size
    return min(spec.groups[g].n, (c + 1) * size) - c * size


def _write_chunk(df, path: Path) -> None:
    tmp = path.with_suffix(".tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def _chunk_done(spec: Spec, out: Path, g: int, c: int) -> bool:
    """A chunk on disk counts only when it is a complete Parquet file of this spec and this
    build with the chunk's flight count; anything else (empty, truncated, another spec or
    build) is flown again."""
    p = _chunk_path(out, g, c)
    if not p.exists():
        return False
    try:
        import pyarrow.parquet as pq

        meta = pq.read_metadata(p)
        if meta.num_rows != _flights_in(spec, g, c):
            raise ValueError("row count")
        cols = pq.read_table(p, columns=["spec_digest", "build_digest"])
        if set(cols.column(0).to_pylist()) != {spec.digest}:
            raise ValueError("digest")
        if set(cols.column(1).to_pylist()) != {build_digest()}:
            raise ValueError("build")
    except Exception:  # noqa: BLE001 - any unreadable chunk is flown again
        p.unlink()
        return False
    return True


def pending(spec: Spec, out: Path) -> list[tuple[int, int]]:
    """Chunks not yet complete on disk in out (all of them for a new folder)."""
    return [(g, c) for g, c in chunks(spec) if not _chunk_done(spec, out, g, c)]


def check_out(spec: Spec, out: Path) -> None:
    """Refuse, before anything is flown or written, an output folder that holds another
    campaign, a corrupt one, or one flown by another build (`build_digest`: its flights'
    numbers are not this code's, so resuming would mix two codes in one table)."""
    meta = out / "campaign.json"
    if meta.is_symlink() or (meta.exists() and not meta.is_file()):
        raise SpecError(f"output folder {str(out)!r}: campaign.json is not a file")
    if meta.exists():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
            digest = old["spec_digest"]
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
            raise SpecError(f"output folder {str(out)!r} holds a corrupt campaign.json; "
                            "use another --out or remove it") from None
        if digest != spec.digest:
            raise SpecError(f"output folder {str(out)!r} holds another campaign (spec digest "
                            f"{digest}, this spec {spec.digest}); use another --out")
        build = old.get("build_digest")  # old is a dict: old["spec_digest"] was read
        if build != build_digest():
            raise SpecError(f"output folder {str(out)!r} holds flights of another quadftc "
                            f"build (build digest {build}, this build {build_digest()}): "
                            "resuming would mix two codes' numbers; use another --out")
    for sub in ("chunks",):
        p = out / sub
        if p.exists() and not p.is_dir():
            raise SpecError(f"output folder {str(out)!r}: {sub} is not a folder")


def prepare_out(spec: Spec, out: Path) -> list[tuple[int, int]]:
    """Create or reopen the campaign folder; returns the chunks still to run."""
    check_out(spec, out)
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    (out / "spec.toml").write_text(spec.text, encoding="utf-8")
    (out / "campaign.json").write_text(json.dumps(
        {"spec_digest": spec.digest, "name": spec.campaign.name, "quadftc_version": __version__,
         "build_digest": build_digest(), "seed": spec.campaign.seed}, indent=2) + "\n")
    return pending(spec, out)


def _progress(total: int, done: int, stream):
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="flight", file=stream, dynamic_ncols=True,
                mininterval=1.0, disable=None)


def run_local(spec: Spec, out: Path, todo: list[tuple[int, int]], bar) -> None:
    for g, c in todo:
        df = run_chunk(spec.text, g, c)
        _write_chunk(df, _chunk_path(out, g, c))
        bar.update(len(df))


def run_dask(spec: Spec, out: Path, todo: list[tuple[int, int]], bar, client) -> None:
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
        theirs = set(df["build_digest"])
        if theirs != {build_digest()}:
            raise SpecError(f"a Dask worker runs another quadftc build (build digest "
                            f"{', '.join(sorted(theirs))}, this build {build_digest()}); "
                            "install the same quadftc, numpy and numba on every worker")
        _write_chunk(df, _chunk_path(out, g, c))
        bar.update(len(df))


def collect(spec: Spec, out: Path):
    """All chunks, in flight order, as one table; also written as Parquet and CSV."""
    import pandas as pd

    parts = [pd.read_parquet(_chunk_path(out, g, c)) for g, c in chunks(spec)]
    df = pd.concat(parts, ignore_index=True).sort_values(["group", "flight"],
                                                          ignore_index=True)
    df.to_parquet(out / "flights.parquet", index=False)
    df.to_csv(out / "flights.csv", index=False)
    return df


SCHEDULER_PROBE_S = 3.0  # [s] a scheduler's port must answer within this


def _client(scheduler: str):
    """A Dask client of the scheduler at this address. The address is parsed and its port
    probed first, so that no Client is made that cannot connect (a failed Client collected
    later can deadlock the start of the next one in distributed)."""
    import gc
    import socket

    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        proto, loc = parse_address(scheduler, strict=True)
        if proto not in ("tcp", "tls"):
            raise ValueError(f"protocol {proto!r} is not tcp or tls")
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as e:
        raise SpecError(f"not a Dask scheduler address: {scheduler!r} ({e})") from None
    try:
        socket.create_connection((host, port), timeout=SCHEDULER_PROBE_S).close()
    except OSError as e:
        raise SpecError(f"cannot reach the Dask scheduler {scheduler!r}: "
                        f"{e.strerror or e}") from None
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, ValueError, TypeError) as e:
        gc.collect()  # let the failed client go now, not inside the next one
        raise SpecError(f"cannot reach the Dask scheduler {scheduler!r}: {e}") from None


def run_campaign(spec: Spec, out: Path, scheduler: str | None = None,
                 stream=sys.stderr, client: Any = None) -> Any:
    """Run (or resume) a campaign into out; returns the flights table.

    With a scheduler address (or a connected Dask client) the chunks run as Dask tasks; the
    scheduler is reached and the folder checked before anything is written."""
    check_out(spec, out)
    own = client is None and scheduler is not None
    if scheduler is not None and client is None:
        client = _client(scheduler)
    try:
        todo = prepare_out(spec, out)
        done = spec.n_flights - sum(_flights_in(spec, g, c) for g, c in todo)
        with _progress(spec.n_flights, done, stream) as bar:
            if todo:
                if client is not None:
                    run_dask(spec, out, todo, bar, client)
                else:
                    run_local(spec, out, todo, bar)
    finally:
        if own:
            client.close()
    return collect(spec, out)


# ---------------------------------------------------------------- planning

BYTES_PER_ROW = 2_000  # a flight's row in pandas, strings included (measured: 1.1-1.6 kB)
# [s] compute per simulated second on one core: make bench, 2026-12-15, 50 runs of 50 s per
# second in a batch on two cores (until then 4.6e-4, from before the loop's geometry as data).
CORE_S_PER_SIM_S = 8.0e-4
# [s] designing one vehicle's spin gain tables (four lost rotors: frozen LQR designs, the
# band's hypotheses), paid once per vehicle, configuration and build (the disk cache,
# quadftc._cache): measured 2.9 s on `physical`, 2.4 s on `x450` (2026-12-22, free machine).
SPIN_DESIGN_S = 3.0


def available_memory() -> int:
    """Bytes of memory this machine can still give (MemAvailable, else physical memory)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def plan(spec: Spec, todo_flights: int) -> dict[str, float]:
    """Flights, estimated time [s] on this machine's cores and memory [bytes] it needs."""
    from ..paths import path_table

    cores = max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                else os.cpu_count() or 1)
    seconds = todo_flights * spec.campaign.duration_s * CORE_S_PER_SIM_S / cores
    if todo_flights:
        designs = {(g.vehicle, g.pair.spin) for g in spec.groups if g.pair.controller == "spin"}
        seconds += SPIN_DESIGN_S * sum(not tables_kept(_vehicle(v), cfg) for v, cfg in designs)
    path_bytes = max(path_table(load_path(p), spec.campaign.duration_s).nbytes
                     for p in spec.campaign.paths)
    chunk = spec.campaign.chunk_size * (path_bytes + 64_000)
    memory = spec.n_flights * BYTES_PER_ROW * 3 + chunk  # table, its Parquet and CSV copies
    return {"flights": float(todo_flights), "seconds": seconds, "memory_bytes": float(memory)}


def load_core() -> float:
    """Load the compiled batch core (compiling it on a first run after an install or an
    upgrade, 1-2 min; later runs read it from numba's cache), so that the plan's estimate is
    of the flights alone; returns the seconds it took."""
    t0 = time.perf_counter()
    simulate_batch([Scenario(duration=0.002, log_every=0)] * 2)
    return time.perf_counter() - t0


def run_campaign_cli(spec_file: str, out: Path, scheduler: str | None, say) -> int:
    """`quadftc campaign`: validate, plan (refuse what does not fit), run, summarise."""
    from .summary import write_summary

    spec = load_spec(spec_file)
    check_out(spec, out)
    todo = sum(_flights_in(spec, g, c) for g, c in pending(spec, out))
    p = plan(spec, todo)
    avail = available_memory()
    if p["memory_bytes"] > avail:
        raise SpecError(f"the campaign's {spec.n_flights} flights need about "
                        f"{p['memory_bytes'] / 2**30:.1f} GiB of memory; this machine has "
                        f"{avail / 2**30:.1f} GiB available")
    client = None if scheduler is None else _client(scheduler)
    try:
        if todo:
            load = load_core()
            if load >= 1.0:
                print(f"quadftc campaign: compiled the core in {load:.0f} s (once per "
                      f"install; read from the cache after)", file=sys.stderr)
        print(f"quadftc campaign: {spec.n_flights} flights ({todo} to fly), about "
              f"{p['seconds']:.0f} s on this machine's cores, "
              f"{p['memory_bytes'] / 2**20:.0f} MiB of memory", file=sys.stderr)
        t0 = time.perf_counter()
        df = run_campaign(spec, out, client=client)
    finally:
        if client is not None:
            client.close()
    wall = time.perf_counter() - t0
    timing = {"wall_s": wall, "flights_run": int(todo),
              "flights_per_s": todo / wall if wall > 0 else None,
              "scheduler": scheduler or "local cores"}
    s = write_summary(df, out, spec.campaign.name, timing)
    say(f"quadftc campaign: {todo} flights run, {s['flights']} in the table, {wall:.1f} s "
        f"-> {out / 'SUMMARY.md'}")
    return 0


__all__ = ["FAULT_TYPES", "Spec", "SpecError", "chunks", "flight", "load_spec", "parse_spec",
           "run_campaign"]
