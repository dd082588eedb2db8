"""Reference paths: named families, TOML and CSV files, one compiled evaluator.

``load_path("circle")`` gives a family with its documented defaults (docs/paths.md);
``load_path("my.toml")`` a family from a file (``type`` and its keys); ``load_path("my.csv")``
a path through samples (header ``t,x,y,z``, optionally ``yaw``). Every path is checked
against the vehicle before flying (`check_feasible`).
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import cast

import numpy as np
from pydantic import ValidationError

from .._schema import InputError, explain, near_hint, validate
from ..plant.vehicle import Vehicle
from .evaluate import (
    KIND_PIECES,
    N_REF,
    P_HEAD,
    P_KIND,
    P_NSEG,
    REF_ACC,
    REF_POS,
    REF_VEL,
    REF_YAW,
    reference,
    sample,
)
from .specs import (
    CirclePath,
    CsvPath,
    Figure8Path,
    HoverPath,
    LinePath,
    PaperPath,
    PathSpec,
    WaypointsPath,
    path_table,
)

PATH_NAMES: dict[str, PathSpec] = {
    "paper": PaperPath(),
    "hover": HoverPath(),
    "circle": CirclePath(),
    "figure8": Figure8Path(),
    "line": LinePath(),
    "waypoints": WaypointsPath(),
}
FAMILIES = {cls.type: cls for cls in (PaperPath, HoverPath, CirclePath, Figure8Path, LinePath,
                                      WaypointsPath)}
THRUST_USE = 0.9  # a path may ask for at most this fraction of the rotors' thrust
CHECK_HZ = 100.0  # feasibility is checked on samples at this rate
PIECE_SAMPLES = 4  # and at least this many times on every piece of a path's table


def parse_path_toml(text: str, where: str = "path: ", base: Path | None = None) -> PathSpec:
    """A path family from TOML text (`type` and its keys). `type = "csv"` names a CSV file
    (`file`, relative to base, the TOML file's folder) with CsvPath's other keys
    (climb_s, noise_m, yaw_noise_rad)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{where}not valid TOML: {e}") from None
    kind = data.get("type")
    if kind is None:
        raise InputError(f"{where}missing key 'type' (one of {', '.join([*FAMILIES, 'csv'])})")
    if kind == "csv":
        return _csv_from_toml(data, where, base)
    if not isinstance(kind, str) or kind not in FAMILIES:
        raise InputError(f"{where}key 'type' must be one of {', '.join([*FAMILIES, 'csv'])}, "
                         f"got {kind!r}{near_hint(kind, [*FAMILIES, 'csv'])}")
    return cast(PathSpec, validate(FAMILIES[kind], data, where))


def _csv_from_toml(data: dict[str, object], where: str, base: Path | None) -> CsvPath:
    for key in ("samples", "name"):
        if key in data:
            raise InputError(f"{where}unknown key '{key}' (a CSV path's samples come from "
                             f"key 'file')")
    file = data.pop("file", None)
    if not isinstance(file, str) or not file.lower().endswith(".csv"):
        raise InputError(f"{where}key 'file' must name a .csv file, got {file!r}")
    target = Path(file) if base is None else base / file
    spec = cast(CsvPath, _read_path(target, file))  # a .csv file gives a CsvPath
    # named as this file names it, so that the path prints back to the same file (describe)
    return validate(CsvPath, {**data, "name": file, "samples": spec.samples}, where)


def parse_path_csv(text: str, name: str = "csv", where: str = "path: ") -> CsvPath:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise InputError(f"{where}the CSV file is empty")
    header = [h.strip() for h in rows[0]]
    if header not in (["t", "x", "y", "z"], ["t", "x", "y", "z", "yaw"]):
        raise InputError(f"{where}the CSV header must be t,x,y,z or t,x,y,z,yaw, got "
                         f"{','.join(header)!r}")
    data = []
    for i, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{where}row {i} has {len(row)} values, expected {len(header)}")
        try:
            vals = tuple(float(c) for c in row)
        except ValueError:
            raise InputError(f"{where}row {i} holds a value that is not a number: "
                             f"{','.join(row)!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"{where}row {i} holds a value that is not finite: "
                             f"{','.join(row)!r}")
        data.append(vals)
    try:
        return CsvPath(name=name, samples=tuple(data))
    except ValidationError as e:
        raise InputError(explain(e, where)) from None


def load_path(name_or_file: str | Path) -> PathSpec:
    """A named family (PATH_NAMES), a .toml family file or a .csv path file."""
    key = str(name_or_file)
    if key in PATH_NAMES:
        return PATH_NAMES[key]
    p = Path(key)
    if p.suffix.lower() not in (".toml", ".csv"):
        raise InputError(f"path must be one of {', '.join(PATH_NAMES)} or a .toml or .csv "
                         f"file, got {key!r}{near_hint(key, list(PATH_NAMES))}")
    return _read_path(p, key)


def _read_path(p: Path, key: str) -> PathSpec:
    suffix = p.suffix.lower()
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"path file {key!r} is not UTF-8 text") from None
    except OSError as e:
        raise InputError(f"cannot read path file {key!r}: {e.strerror}") from None
    where = f"path file {key}: "
    if suffix == ".toml":
        return parse_path_toml(text, where, p.parent)
    return parse_path_csv(text, p.name, where)


def sample_path(path: PathSpec, duration: float, ts: np.ndarray) -> np.ndarray:
    """The reference (len(ts), N_REF) at times ts [s], by the loop's own evaluator."""
    out = np.zeros((len(ts), N_REF))
    sample(path_table(path, duration), np.ascontiguousarray(ts, dtype=float), out)
    return out


def takeoff_point(path: PathSpec, duration: float) -> tuple[float, float]:
    """Where the vehicle stands at t = 0 (below the path's first point)."""
    ref = sample_path(path, duration, np.zeros(1))[0]
    return float(ref[REF_POS]), float(ref[REF_POS + 1])


def check_grid(duration: float) -> np.ndarray:
    """Every 1 / CHECK_HZ [s] from 0 to duration [s], both ends included."""
    return np.linspace(0.0, duration, max(2, int(duration * CHECK_HZ) + 1))


def check_times(path: PathSpec, duration: float) -> np.ndarray:
    """The times [s] a path is checked at: every 1 / CHECK_HZ from 0 to duration, and on each
    piece of its table shorter than PIECE_SAMPLES / CHECK_HZ (a CSV file sampled faster than
    CHECK_HZ) its start and PIECE_SAMPLES - 1 evenly spaced times inside, so that no piece
    goes unseen."""
    ts = check_grid(duration)
    table = path_table(path, duration)
    if int(table[P_KIND]) != KIND_PIECES:
        return ts
    breaks = table[P_HEAD:P_HEAD + int(table[P_NSEG]) + 1]
    start, length = breaks[:-1], np.diff(breaks)
    short = (length < PIECE_SAMPLES / CHECK_HZ) & (start < duration)
    inside = start[short, None] + length[short, None] * np.arange(PIECE_SAMPLES) / PIECE_SAMPLES
    extra = inside[(inside >= 0.0) & (inside <= duration)]
    return np.unique(np.concatenate([ts, extra])) if extra.size else ts


def path_demands(path: PathSpec, vehicle: Vehicle, duration: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(ts [s], ref (len(ts), N_REF), thrust [N], tilt [deg]): the path sampled at
    `check_times` (CHECK_HZ, and every piece of its table) and the thrust vector it needs,
    m (a + g e_z) plus the drag of the vehicle's fastest axis on the path's speed, its
    magnitude and its angle from the vertical."""
    ts = check_times(path, duration)
    ref = sample_path(path, duration, ts)
    acc = ref[:, REF_ACC:REF_ACC + 3]
    vel = ref[:, REF_VEL:REF_VEL + 3]
    drag = max(vehicle.translational_drag_n_s_m)
    f = vehicle.mass_kg * (acc + np.array([0.0, 0.0, vehicle.gravity_m_s2])) + drag * vel
    thrust = np.linalg.norm(f, axis=1)
    tilt = np.degrees(np.arccos(np.clip(f[:, 2] / np.maximum(thrust, 1e-12), -1.0, 1.0)))
    return ts, ref, thrust, tilt


@lru_cache(maxsize=256)
def check_feasible(path: PathSpec, vehicle: Vehicle, duration: float) -> None:
    """InputError naming the time and the demand if the path asks for more tilt or thrust
    than the vehicle can give (its tilt_max_deg; THRUST_USE of its rotors' thrust), with the
    drag of its fastest axis on the path's speed (`path_demands`)."""
    ts, _, thrust, tilt = path_demands(path, vehicle, duration)
    i = int(np.argmax(tilt))
    if tilt[i] > vehicle.tilt_max_deg:
        raise InputError(f"path {path.label!r} asks for {tilt[i]:.1f} deg of tilt at t = "
                         f"{ts[i]:.2f} s; vehicle {vehicle.name!r} allows "
                         f"{vehicle.tilt_max_deg:g} deg (tilt_max_deg){_rest_hint(path, ts[i])}")
    j = int(np.argmax(thrust))
    limit = THRUST_USE * vehicle.max_thrust_n
    if thrust[j] > limit:
        raise InputError(f"path {path.label!r} asks for {thrust[j]:.2f} N of thrust at t = "
                         f"{ts[j]:.2f} s; vehicle {vehicle.name!r} gives {limit:.2f} N "
                         f"({100 * THRUST_USE:g} % of its rotors' maximum)"
                         f"{_rest_hint(path, ts[j])}")


def _rest_hint(path: PathSpec, t: float) -> str:
    """The reason when a CSV path's demand falls in its first or last sample interval: the
    spline is at rest there, so a file that starts or ends moving must stop in one step.
    Elsewhere, the samples' noise (noise_hint)."""
    if not isinstance(path, CsvPath):
        return ""
    first, last = path.rest_pieces_s
    step = 1.0 / CHECK_HZ  # the check's own sampling
    for (a, b), row in ((first, "first"), (last, "last")):
        if a - step <= t <= b + step:
            return (f"; that is the file's {row} sample interval, where the path is at rest "
                    f"(docs/paths.md): start and end the file at rest")
    return f"; {noise_hint(path)}"


def noise_hint(path: CsvPath) -> str:
    """What to do about a CSV path's noise, with the samples' noise estimate."""
    noise = f"{1e3 * path.noise_estimate_m:.3g} mm of noise"
    if path.noise_m > 0:
        return (f"{path.name} is smoothed for {path.noise_m:g} m and its samples' third "
                f"differences suggest about {noise}: a larger noise_m smooths more "
                f"(docs/paths.md)")
    return (f"the spline passes through every sample of {path.name}, whose third "
            f"differences suggest about {noise}: if the file is recorded, smooth it with "
            f"noise_m in a path file of type 'csv' (docs/paths.md)")


__all__ = ["PATH_NAMES", "REF_YAW", "CirclePath", "CsvPath", "Figure8Path", "HoverPath",
           "LinePath", "PaperPath", "PathSpec", "WaypointsPath", "check_feasible", "check_grid",
           "check_times", "load_path", "noise_hint", "parse_path_csv", "parse_path_toml",
           "path_demands", "path_table", "reference", "sample_path", "takeoff_point"]
