"""Rotor faults in the vocabulary of PX4's `failure` command and ArduPilot's SIM_ENGINE_FAIL.

Types (docs/faults.md):
- ``loss``: a fraction ``severity`` of the rotor's thrust is lost (with its drag torque and
  momentum: a damaged propeller); severity 1 is a complete loss.
- ``off``: complete loss (the propeller is gone or the motor stops at once), severity 1.
- ``stuck``: the rotor no longer follows its command: it holds its speed at onset, or goes to
  ``speed`` [rad/s] with its motor lag (``speed = 0`` is a motor whose output is cut).
- ``intermittent``: the lost fraction ``severity`` comes and goes: off for ``duty`` of every
  ``period`` [s], starting at onset.
- ``degrading``: the lost fraction ramps from 0 to ``severity`` over ``ramp`` [s].
Every fault has an onset ``at`` [s] and an optional end ``until`` [s] (the rotor recovers).
A flight may hold several faults (two rotors, or one after another). Ground truth goes
only to the plant and to the metrics; observer, detector and controllers never see it.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from .._jit import jit_inline
from .._schema import MAX_DURATION_S, InputError, bounds, frozen, key_values, validate
from .model import X_ROTOR
from .vehicle import N_ROTORS

FaultType = Literal["loss", "off", "stuck", "intermittent", "degrading"]
FAULT_TYPES = ("loss", "off", "stuck", "intermittent", "degrading")
T_LOSS, T_OFF, T_STUCK, T_INTERMITTENT, T_DEGRADING = range(5)
MAX_FAULTS = 8
# Which optional keys each type takes (severity is the lost fraction).
KEYS = {"loss": {"severity"}, "off": set(), "stuck": {"speed"},
        "intermittent": {"severity", "period", "duty"}, "degrading": {"severity", "ramp"}}
NOT_SET = -1.0  # packed value of an absent optional key

Time = Annotated[float, bounds(0.0, MAX_DURATION_S)]


@frozen
class Fault:
    """A fault of rotor ``motor`` (1-4) from ``at`` [s] (until ``until`` [s] if given).

    severity: lost fraction in [0, 1]; speed [rad/s] (stuck); period [s], duty in (0, 1)
    (intermittent); ramp [s] (degrading). See the module docstring for the types.
    """

    motor: Annotated[int, bounds(1, N_ROTORS)]
    at: Time = 22.0
    severity: Annotated[float, bounds(0.0, 1.0)] = 1.0
    type: FaultType = "loss"
    until: Time | None = None
    speed: Annotated[float, bounds(0.0, 2e4)] | None = None
    period: Annotated[float, bounds(1e-3, MAX_DURATION_S)] | None = None
    duty: Annotated[float, bounds(gt=0.0, lt=1.0)] | None = None
    ramp: Annotated[float, bounds(1e-3, MAX_DURATION_S)] | None = None

    def __post_init__(self) -> None:
        allowed = KEYS[self.type]
        for key in ("speed", "period", "duty", "ramp"):
            if getattr(self, key) is not None and key not in allowed:
                raise ValueError(f"fault key '{key}' does not apply to type '{self.type}'")
        if self.severity != 1.0 and "severity" not in allowed:
            raise ValueError(f"fault key 'severity' does not apply to type '{self.type}' "
                             f"(got {self.severity!r})")
        if self.type == "intermittent" and (self.period is None or self.duty is None):
            raise ValueError("an intermittent fault needs 'period' [s] and 'duty' (0-1)")
        if self.type == "degrading" and self.ramp is None:
            raise ValueError("a degrading fault needs 'ramp' [s]")
        if self.until is not None and not self.until > self.at:
            raise ValueError(f"fault 'until' = {self.until!r} s must come after 'at' = "
                             f"{self.at!r} s")

    def as_dict(self) -> dict:
        """The fault as flown, for metrics.json (absent keys left out)."""
        d = {"motor": self.motor, "type": self.type, "at_s": self.at}
        if self.until is not None:
            d["until_s"] = self.until
        if "severity" in KEYS[self.type]:
            d["severity"] = self.severity
        for key, unit in (("speed", "_rad_s"), ("period", "_s"), ("duty", ""), ("ramp", "_s")):
            if getattr(self, key) is not None:
                d[key + unit] = getattr(self, key)
        return d


# Packed fault table: count, then MAX_FAULTS rows of F_ROW values.
(F_MOTOR, F_TYPE, F_AT, F_UNTIL, F_SEVERITY, F_SPEED, F_PERIOD, F_DUTY, F_RAMP) = range(9)
F_ROW = 9
F_COUNT = 0
F_ROWS = 1
N_FAULT = F_ROWS + MAX_FAULTS * F_ROW
# Fault state: the speed a stuck rotor holds (NaN until its onset), per fault.
N_FAULT_STATE = MAX_FAULTS


def pack_faults(faults: tuple[Fault, ...]) -> np.ndarray:
    if len(faults) > MAX_FAULTS:
        raise InputError(f"at most {MAX_FAULTS} faults in one flight, got {len(faults)}")
    out = np.full(N_FAULT, NOT_SET)
    out[F_COUNT] = len(faults)
    for j, f in enumerate(faults):
        row = F_ROWS + j * F_ROW
        out[row + F_MOTOR] = f.motor
        out[row + F_TYPE] = FAULT_TYPES.index(f.type)
        out[row + F_AT] = f.at
        out[row + F_UNTIL] = NOT_SET if f.until is None else f.until
        out[row + F_SEVERITY] = 1.0 if f.type == "off" else f.severity
        for slot, key in ((F_SPEED, "speed"), (F_PERIOD, "period"), (F_DUTY, "duty"),
                          (F_RAMP, "ramp")):
            v = getattr(f, key)
            out[row + slot] = NOT_SET if v is None else v
    return out


def first_fault(faults: tuple[Fault, ...]) -> Fault | None:
    """The fault detection and isolation are scored against: the earliest onset."""
    return min(faults, key=lambda f: f.at) if faults else None


def parse_fault_arg(text: str) -> Fault:
    """A fault from the command line's ``motor=2,type=stuck,at=22`` form."""
    names = ["motor", "type", "at", "until", "severity", "speed", "period", "duty", "ramp"]
    data: dict[str, object] = {}
    for key, value in key_values("--fault", text, names).items():
        if key == "type":
            data[key] = value
            continue
        try:
            num = float(value)
        except ValueError:
            raise InputError(f"--fault {text!r}: {key} must be a number, got {value!r}") from None
        data[key] = int(num) if key == "motor" and num.is_integer() else num
    if "motor" not in data:
        raise InputError(f"--fault {text!r}: key 'motor' is required")
    return validate(Fault, data, f"--fault {text}: ")


@jit_inline
def fault_step(fp, t, x, fs, eff, cmd):
    """Apply the fault table fp at time t [s]: rotor effectiveness into eff (4) and, for a
    stuck rotor, the speed its motor goes to into cmd (4, the commands reaching the
    motors). x: the plant state (its rotor speeds); fs: fault state (N_FAULT_STATE)."""
    for i in range(N_ROTORS):
        eff[i] = 1.0
    for j in range(int(fp[F_COUNT])):
        row = F_ROWS + j * F_ROW
        k = int(fp[row + F_MOTOR]) - 1
        at = fp[row + F_AT]
        until = fp[row + F_UNTIL]
        if t < at - 1e-9 or (until >= 0.0 and t >= until - 1e-9):
            continue
        kind = int(fp[row + F_TYPE])
        sev = fp[row + F_SEVERITY]
        if kind == T_STUCK:
            if np.isnan(fs[j]):  # onset: the speed it holds
                fs[j] = x[X_ROTOR + k] if fp[row + F_SPEED] < 0.0 else fp[row + F_SPEED]
            cmd[k] = fs[j]
            continue
        lost = sev
        if kind == T_INTERMITTENT:
            phase = (t - at) / fp[row + F_PERIOD]
            if phase - np.floor(phase) >= fp[row + F_DUTY]:
                lost = 0.0
        elif kind == T_DEGRADING:
            lost = sev * min(1.0, (t - at) / fp[row + F_RAMP])
        eff[k] *= 1.0 - lost
