"""Which actuator_outputs channels drive motors 1-4, from a PX4 log's parameters.

PX4 1.14 on (and 1.13 with SYS_CTRL_ALLOC = 1) maps each output channel to a function by an
output driver's `<PREFIX>_FUNC<n>` parameters (PWM_MAIN_FUNC3 = 101 puts Motor 1 on MAIN 3;
UAVCAN_EC_FUNCn, PWM_AUX_FUNCn, ... alike); Motor k is function 100 + k (PX4's
ActuatorMotors.msg: ACTUATOR_FUNCTION_MOTOR1 = 101). Before that, the mixer wrote motor k to
channel k, then MOT_ORDERING = 1 (Betaflight) reordered the first four
(MixingOutput::reorderOutputs: channel 0 carries motor 4, channels 1-3 motors 1-3). The dynamic
(function-mapped) path does not reorder. docs/replay.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .._schema import InputError
from ..plant.vehicle import N_ROTORS

MOTOR1 = 101  # PX4's output function of Motor 1
MAX_MOTOR_FUNCTION = 112  # Motor 12, PX4's last motor function
MAX_CHANNELS = 16  # actuator_outputs.output[16]
BETAFLIGHT = (1, 2, 3, 0)  # MOT_ORDERING = 1: the channel of motors 1-4
_FUNC = re.compile(r"([A-Z0-9_]+)_FUNC(\d+)")


# MAVLink's MAV_TYPE of airframes that are not a four-rotor multicopter (PX4's MAV_TYPE
# parameter; 2 = quadrotor). Others (generic, quad tailsitter, ...) are let through.
NOT_A_QUAD = {1: "fixed wing", 3: "coaxial helicopter", 4: "helicopter", 13: "hexarotor",
              14: "octorotor", 15: "tricopter", 19: "two-rotor tailsitter", 21: "tiltrotor",
              29: "dodecarotor"}


def airframe_problem(params: dict[str, float]) -> str | None:
    """Why a log's airframe is not one quadftc replays (its MAV_TYPE, or a rotor count other
    than 4 in PX4's control allocation, CA_ROTOR_COUNT), or None."""
    kind = params.get("MAV_TYPE")
    if kind in NOT_A_QUAD:
        return (f"parameter MAV_TYPE = {int(kind)} ({NOT_A_QUAD[int(kind)]}): quadftc replays "
                f"quadrotors")
    rotors = params.get("CA_ROTOR_COUNT")
    if rotors is not None and rotors != N_ROTORS:
        return f"parameter CA_ROTOR_COUNT = {rotors:g}: quadftc replays {N_ROTORS} rotors"
    return None


@dataclass(frozen=True)
class Channels:
    """channels[k]: the 0-based actuator_outputs index driving motor k + 1; source: where
    that came from (a parameter group, MOT_ORDERING, the mixer's order or the user)."""

    channels: tuple[int, ...]
    source: str

    @property
    def fields(self) -> tuple[str, ...]:
        """actuator_outputs' fields this map reads: timestamp, then motors 1-4."""
        return ("timestamp", *(f"output[{c}]" for c in self.channels))


IDENTITY = Channels(tuple(range(N_ROTORS)), "output[0..3] in PX4's motor order (no output "
                    "functions in the log)")


def parse_channels(text: str) -> Channels:
    """A user's list of the output channels (1-based, as PX4 numbers MAIN 1...) of motors
    1-4, e.g. '5,6,7,8'."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != N_ROTORS or not all(p.isdigit() for p in parts):
        raise InputError(f"--motor-channels {text!r}: give {N_ROTORS} output channels "
                         f"(1-{MAX_CHANNELS}) for motors 1-{N_ROTORS}, e.g. 1,2,3,4")
    ch = tuple(int(p) - 1 for p in parts)
    if not all(0 <= c < MAX_CHANNELS for c in ch):
        raise InputError(f"--motor-channels {text!r}: a channel is outside 1-{MAX_CHANNELS}")
    if len(set(ch)) != N_ROTORS:
        raise InputError(f"--motor-channels {text!r}: a channel is given twice")
    return Channels(ch, f"--motor-channels {text}")


def _motor_groups(params: dict[str, float]) -> dict[str, dict[int, list[int]]]:
    """prefix -> motor index (0-based) -> its channels (0-based), from every <PREFIX>_FUNC<n>
    that holds a motor function."""
    groups: dict[str, dict[int, list[int]]] = {}
    for key, val in sorted(params.items()):
        m = _FUNC.fullmatch(key)
        if m is None or not MOTOR1 <= val <= MAX_MOTOR_FUNCTION or val != int(val):
            continue
        n = int(m.group(2))
        if 1 <= n <= MAX_CHANNELS:
            groups.setdefault(m.group(1), {}).setdefault(int(val) - MOTOR1, []).append(n - 1)
    return groups


def motor_channels(params: dict[str, float]) -> list[Channels] | str:
    """The candidate channel maps of a log's parameters (the replay picks the one that moves
    the most), or why none can be read from actuator_outputs."""
    if params.get("SYS_CTRL_ALLOC", 1.0) == 0.0:  # PX4 1.13 with the static mixer
        groups = {}
    else:
        groups = _motor_groups(params)
    if not groups:
        if params.get("MOT_ORDERING", 0.0) == 1.0:
            return [Channels(BETAFLIGHT, "MOT_ORDERING = 1 (Betaflight order)")]
        return [IDENTITY]
    found = []
    for prefix, motors in groups.items():
        extra = sorted(k for k in motors if k >= N_ROTORS)
        if extra:
            return (f"parameter {prefix}_FUNC{motors[extra[0]][0] + 1} = "
                    f"{MOTOR1 + extra[0]} (Motor {extra[0] + 1}): quadftc replays "
                    f"{N_ROTORS} motors")
        twice = [k for k in sorted(motors) if len(motors[k]) > 1]
        if twice:
            k = twice[0]
            return (f"parameters {prefix}_FUNC{motors[k][0] + 1} and "
                    f"{prefix}_FUNC{motors[k][1] + 1} both drive Motor {k + 1}")
        if len(motors) == N_ROTORS:
            ch = tuple(motors[k][0] for k in range(N_ROTORS))
            found.append(Channels(ch, f"{prefix}_FUNCn"))
    if not found:
        where = "; ".join(f"{p}_FUNCn: motor(s) {', '.join(str(k + 1) for k in sorted(m))}"
                          for p, m in groups.items())
        return f"no output driver carries motors 1-{N_ROTORS} ({where})"
    return found
