"""PX4 flight logs as topics: a ULog file (read with pyulog, the `logs` extra) or a folder of
ulog2csv CSV files (`<log>_<topic>_<instance>.csv`).

Timestamps are PX4's microseconds, cast to signed integers before anything is subtracted
(some topics' first sample predates the header's start). Times handed on are seconds since
the ULog header's start_timestamp; a CSV folder has no header, so its times are the
timestamps themselves (seconds since boot), which is what ulog2csv writes.
"""

from __future__ import annotations

import contextlib
import csv
import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._schema import InputError, warn
from .channels import IDENTITY, Channels, airframe_problem, motor_channels

REQUIRED = {
    "vehicle_angular_velocity": ("timestamp", "xyz[0]", "xyz[1]", "xyz[2]"),
    "vehicle_attitude": ("timestamp", "q[0]", "q[1]", "q[2]", "q[3]"),
    "vehicle_land_detected": ("timestamp", "landed"),
}
# The motor commands: at least one of these. actuator_motors (PX4 1.13 on) holds NaN for a
# motor stopped or disarmed; NaN is read in its control fields only (NAN_READ: topic ->
# the fields' prefix), nowhere else.
COMMANDS = {
    "actuator_outputs": IDENTITY.fields,  # the default map's; a log's map may read others
    "actuator_motors": ("timestamp", "control[0]", "control[1]", "control[2]", "control[3]"),
}
NAN_READ = {"actuator_motors": "control["}
# PX4 publishes one actuator_outputs instance per output driver (the IO board's MAIN, the FMU's
# AUX, UAVCAN), and the motors may be on any of its channels (channels.py): the instance and
# channel map replayed are the ones whose motor channels move (`motor_instance`). Every other
# topic: instance 0.
MULTI = ("actuator_outputs",)
OPTIONAL = {"vehicle_local_position": ("timestamp", "x", "y", "z", "vx", "vy", "vz")}
WANTED = (*REQUIRED, *COMMANDS, *OPTIONAL)
MAX_LOG_BYTES = 2 * 1024**3


@dataclass(frozen=True)
class Log:
    """name: the log's file name; start_us: the time origin [us]; topics: topic -> field ->
    array (timestamps as int64 microseconds); params: PX4's parameters as logged (a ULog's
    initial values; none from a CSV folder)."""

    name: str
    start_us: int
    topics: dict[str, dict[str, np.ndarray]]
    params: dict[str, float] = field(default_factory=dict)
    instances: dict[str, int] = field(default_factory=dict)  # MULTI topic -> instance read
    channels: Channels = IDENTITY  # actuator_outputs' channels of motors 1-4
    damaged: bool = False  # pyulog found corruption and skipped what it could not read

    def times(self, topic: str, field: str = "timestamp") -> np.ndarray:
        """Seconds since start_us of a topic's timestamps (timestamp_sample where asked)."""
        d = self.topics[topic]
        ts = d[field] if field in d else d["timestamp"]
        return (ts.astype(np.int64) - self.start_us) / 1e6

    def field(self, topic: str, name: str) -> np.ndarray:
        return self.topics[topic][name].astype(float)


def _problem(topic: str, data: dict[str, np.ndarray], fields: tuple[str, ...]) -> str | None:
    """Why a topic cannot be replayed (a field missing, too few samples), or None."""
    missing = [f for f in fields if f not in data]
    if missing:
        return f"topic {topic!r} has no field {missing[0]!r}"
    n = len(data["timestamp"])
    if n == 0:
        return f"topic {topic!r} has no samples"
    if n < 2 and topic != "vehicle_land_detected":
        return f"topic {topic!r} has {n} samples"
    if topic in MULTI and _spread(data, fields) == 0.0:
        return (f"topic {topic!r}: {', '.join(fields[1:])} never change (no motor drives "
                f"them)")
    return None


def _spread(data: dict[str, np.ndarray], fields: tuple[str, ...]) -> float:
    """How far the command fields move over the log: the sum of their ranges (NaN-safe; -1
    if a field is missing or there are fewer than two samples)."""
    if any(f not in data for f in fields) or len(data["timestamp"]) < 2:
        return -1.0
    total = 0.0
    for f in fields[1:]:
        v = np.asarray(data[f], dtype=float)
        v = v[np.isfinite(v)]
        total += float(v.max() - v.min()) if v.size else 0.0
    return total


def motor_instance(topic: str, instances: dict[int, dict[str, np.ndarray]],
                   maps: tuple[Channels, ...] = (IDENTITY,)) -> tuple[int, Channels]:
    """Which instance of a MULTI topic, and which of the candidate channel maps, carry the
    motors: the pair whose motor fields move the most over the log (`_spread`); the lowest
    instance, then the first map, on a tie."""
    pairs = [(k, j) for k in sorted(instances) for j in range(len(maps))]
    k, j = max(pairs, key=lambda kj: (_spread(instances[kj[0]], maps[kj[1]].fields),
                                      -kj[0], -kj[1]))
    return k, maps[j]


def _check(topics: dict[str, dict[str, np.ndarray]], where: str, ch: Channels | str) -> None:
    """Every REQUIRED topic usable, and at least one of COMMANDS: an unusable command topic
    is dropped when the other is usable (the other is replayed); actuator_outputs is read on
    the channels ch, unusable where ch is why no map was found. OPTIONAL topics that lack a
    field are dropped."""
    for topic, fields in REQUIRED.items():
        if topic not in topics:
            raise InputError(f"{where}: topic {topic!r} is missing (replay needs "
                             f"{', '.join(REQUIRED)} and motor commands)")
        why = _problem(topic, topics[topic], fields)
        if why:
            raise InputError(f"{where}: {why}")
    present = [t for t in COMMANDS if t in topics]
    if not present:
        raise InputError(f"{where}: topic {' or '.join(repr(t) for t in COMMANDS)} is missing "
                         f"(replay needs one of them and {', '.join(REQUIRED)})")
    read: dict[str, tuple[str, ...]] = {**COMMANDS}
    if isinstance(ch, Channels):
        read["actuator_outputs"] = ch.fields
    problems = {t: (f"topic {t!r}: {ch}" if t == "actuator_outputs" and isinstance(ch, str)
                    else _problem(t, topics[t], read[t])) for t in present}
    if all(problems.values()):
        raise InputError(f"{where}: {problems[present[0]]}")
    for topic, why in problems.items():
        if why:
            del topics[topic]
    for topic, fields in OPTIONAL.items():
        if topic in topics and any(f not in topics[topic] for f in fields):
            del topics[topic]


def _signed(a: np.ndarray) -> np.ndarray:
    return a.astype(np.int64) if a.dtype.kind in "ui" else a


def read_ulog(file: Path, channels: Channels | None = None) -> Log:
    """A ULog's topics and parameters; actuator_outputs on the user's channels, else on the
    channel map its parameters give (channels.motor_channels)."""
    try:
        from pyulog import ULog
    except ImportError:
        raise InputError("reading .ulg files needs the 'logs' extra (pyulog): "
                         "pip install 'quadftc[logs]'") from None
    if not file.is_file():
        raise InputError(f"log {str(file)!r} is not a file")
    if file.stat().st_size > MAX_LOG_BYTES:
        raise InputError(f"log {str(file)!r} is larger than {MAX_LOG_BYTES >> 30} GiB")
    with open(file, "rb") as fh:
        if fh.read(7) != b"ULog\x01\x12\x35":
            raise InputError(f"log {str(file)!r} is not a ULog file (no ULog header)")
    wanted = list(WANTED)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints what it skips
            ulog = ULog(str(file), wanted, parse_header_only=False)
    except Exception as e:  # pyulog raises many kinds on a damaged file
        raise InputError(f"log {str(file)!r} could not be read: "
                         f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
                         ) from None
    if not ulog.data_list:
        raise InputError(f"log {str(file)!r} holds no logged data (truncated or empty)")
    topics: dict[str, dict[str, np.ndarray]] = {}
    multi: dict[str, dict[int, dict[str, np.ndarray]]] = {}
    for d in ulog.data_list:
        if d.name in MULTI:
            multi.setdefault(d.name, {})[d.multi_id] = {k: _signed(np.asarray(v))
                                                        for k, v in d.data.items()}
        elif d.multi_id == 0 and d.name in wanted:
            topics[d.name] = {k: _signed(np.asarray(v)) for k, v in d.data.items()}
    params = {k: float(v) for k, v in ulog.initial_parameters.items()
              if isinstance(v, int | float) and np.isfinite(v)}
    why = airframe_problem(params)
    if why:
        raise InputError(f"log {file.name!r}: {why}")
    if ulog.file_corruption:
        warn(f"log {file.name!r} is damaged: pyulog skipped what it could not read, so its "
             "replay may be wrong (metrics.json log_damaged)")
    return _assemble(file.name, int(ulog.start_timestamp), topics, multi, params,
                     [channels] if channels else motor_channels(params),
                     damaged=bool(ulog.file_corruption))


def _assemble(name: str, start_us: int, topics: dict[str, dict[str, np.ndarray]],
              multi: dict[str, dict[int, dict[str, np.ndarray]]], params: dict[str, float],
              maps: list[Channels] | str, damaged: bool = False) -> Log:
    """A reader's topics as a Log: the motor instance and channel map picked, then checked."""
    instances, ch = _pick_instances(multi, topics, maps)
    _check(topics, f"log {name!r}", ch)
    return Log(name, start_us, topics, params, instances,
               ch if isinstance(ch, Channels) else IDENTITY, damaged)


def _pick_instances(multi: dict[str, dict[int, dict[str, np.ndarray]]],
                    topics: dict[str, dict[str, np.ndarray]], maps: list[Channels] | str
                    ) -> tuple[dict[str, int], Channels | str]:
    """Put each MULTI topic's motor instance into topics; returns topic -> instance and the
    channel map picked among maps (or maps, the reason there is none)."""
    picked: dict[str, int] = {}
    ch: Channels | str = maps if isinstance(maps, str) else maps[0]
    for topic, by_id in multi.items():
        if isinstance(maps, str):
            picked[topic] = min(by_id)
        else:
            picked[topic], ch = motor_instance(topic, by_id, tuple(maps))
        topics[topic] = by_id[picked[topic]]
    return picked, ch


def _csv_files(folder: Path) -> dict[str, dict[str, dict[int, Path]]]:
    """log -> topic -> instance -> file of the WANTED topics in a ulog2csv folder (instance 0
    only, but every instance of a MULTI topic)."""
    found: dict[str, dict[str, dict[int, Path]]] = {}
    for f in sorted(folder.glob("*.csv")):
        for topic in WANTED:
            m = re.fullmatch(rf"(.+)_{topic}_(\d+)\.csv", f.name)
            if m and (m.group(2) == "0" or topic in MULTI):
                found.setdefault(m.group(1), {}).setdefault(topic, {})[int(m.group(2))] = f
    return found


def read_csv_folder(folder: Path, log: str | None = None,
                    channels: Channels | None = None) -> Log:
    """The topics of one log in a ulog2csv folder (`log`: its name; None = the only one);
    actuator_outputs on the user's channels, else output[0..3] (no parameters in a folder)."""
    found = _csv_files(folder)
    if not found:
        raise InputError(f"folder {str(folder)!r} holds no ulog2csv files of the topics "
                         f"{', '.join((*REQUIRED, *COMMANDS))}")
    if log is None:
        if len(found) > 1:
            raise InputError(f"folder {str(folder)!r} holds {len(found)} logs; name one")
        log = next(iter(found))
    if log not in found:
        raise InputError(f"folder {str(folder)!r} has no log {log!r}")
    topics, multi = {}, {}
    for topic, files in found[log].items():
        if topic in MULTI:
            multi[topic] = {k: _read_csv(f, NAN_READ.get(topic)) for k, f in files.items()}
        else:
            topics[topic] = _read_csv(files[0], NAN_READ.get(topic))
    return _assemble(log, 0, topics, multi, {}, [channels or IDENTITY])


def _read_csv(f: Path, nan_prefix: str | None = None) -> dict[str, np.ndarray]:
    """A ulog2csv file's columns (timestamps as int64); every value finite, but NaN in the
    fields whose names start with nan_prefix."""
    try:
        with open(f, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{f.name}: cannot be read ({type(e).__name__})") from None
    if not rows:
        raise InputError(f"{f.name}: empty file")
    head, body = rows[0], rows[1:]
    try:
        data = np.array(body, dtype=float).reshape(len(body), len(head))
    except ValueError:
        raise InputError(f"{f.name}: not a table of numbers under its header") from None
    nan_ok = np.array([nan_prefix is not None and h.startswith(nan_prefix) for h in head])
    if not (np.isfinite(data) | (nan_ok & np.isnan(data))).all():
        raise InputError(f"{f.name}: holds a value that is not finite")
    out = {}
    for j, name in enumerate(head):
        col = data[:, j]
        out[name] = col.astype(np.int64) if name.startswith("timestamp") else col
    return out


def load_log(path: Path, channels: Channels | None = None) -> Log:
    """A ULog file, or a ulog2csv folder holding one log."""
    if path.is_dir():
        return read_csv_folder(path, channels=channels)
    if not path.exists():
        raise InputError(f"log {str(path)!r} does not exist")
    return read_ulog(path, channels)


def logs_in_folder(folder: Path) -> list[tuple[str, Path]]:
    """(name, file-or-folder) of every log under folder: .ulg files (any depth), else the
    logs of a ulog2csv folder."""
    ulgs = sorted(folder.rglob("*.ulg"))
    if ulgs:
        return [(f.name, f) for f in ulgs]
    names = {log for log, topics in _csv_files(folder).items()
             if any(t in topics for t in COMMANDS)}
    return [(n, folder) for n in sorted(names)]
