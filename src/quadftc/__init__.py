"""quadftc: active fault-tolerant control of quadrotors, from the paper of
Hwang & Kim (JKIECS 2022) to flight that survives the loss of a rotor."""

from .control import MSSCConfig, PIDConfig
from .detection import DetectorConfig
from .faults import NO_FAULT, Fault
from .observer import ObserverConfig
from .params import PAPER, PHYSICAL, PRESETS, TABLE2, QuadParams, StateLimits
from .sensors import SensorConfig
from .simulation import LOG_COLUMNS, Result, Scenario, simulate, simulate_batch
from .spinning import SpinConfig, spinning_equilibrium

__version__ = "0.1.0"

__all__ = [
    "LOG_COLUMNS", "NO_FAULT", "PAPER", "PHYSICAL", "PRESETS", "TABLE2",
    "DetectorConfig", "Fault", "MSSCConfig", "ObserverConfig", "PIDConfig", "QuadParams",
    "Result", "Scenario", "SensorConfig", "SpinConfig", "StateLimits", "simulate",
    "simulate_batch", "spinning_equilibrium",
    "__version__",
]
