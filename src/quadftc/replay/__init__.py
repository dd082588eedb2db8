"""Replay PX4 flight logs through quadftc's detectors (docs/replay.md)."""

from .core import Prepared, Replay, prepare, replay
from .logs import Log, load_log, logs_in_folder, read_csv_folder, read_ulog

__all__ = ["Log", "Prepared", "Replay", "load_log", "logs_in_folder", "prepare",
           "read_csv_folder", "read_ulog", "replay"]
