"""Supervisor: picks the controller for the next tick from the isolated rotor.

Schemes: 'mssc' (nominal MSSC, never switches: Fig. 2), 'aftc' (MSSC, then the
fault-tolerant allocation of Eq. 33-35 for the isolated rotor: Fig. 3), 'pid' (PID of ref.
[8], then its two-rotor fail-safe: Fig. 4), 'spin' (MSSC, then the spinning two-rotor
controller of quadftc.control.spinning).
Mode MODE_NOMINAL = nominal; mode k (1-4) = rotor k taken as lost; mode MODE_PARTIAL + k =
rotor k partly lost (scheme 'spin' only: when the estimated lost fraction at isolation is
below partial_threshold, the nominal allocation is re-weighted instead of switching rotors
off, and escalates to rotor k lost if the estimate reaches the threshold later). A switch
latches and is delayed by switch_delay [s] after isolation (or escalation).
"""

from __future__ import annotations

from .._jit import jit_inline
from ..plant.vehicle import N_ROTORS

SCHEMES = {"mssc": 0, "aftc": 1, "pid": 2, "spin": 3}
SCHEME_MSSC, SCHEME_AFTC, SCHEME_PID, SCHEME_SPIN = (SCHEMES[k] for k in
                                                     ("mssc", "aftc", "pid", "spin"))
U_SCHEME, U_DELAY, U_PARTIAL = range(3)
N_SUPERVISOR = 3
MODE_NOMINAL = 0
MODE_PARTIAL = N_ROTORS  # mode MODE_PARTIAL + k: rotor k partly lost
SS_MODE, SS_PENDING, SS_PENDING_T, SS_SWITCH_T = range(4)
N_SUP_STATE = 4
SWITCH_EPS_S = 1e-12  # a switch due at t is made at t despite rounding


@jit_inline
def is_lost_mode(mode):
    """Mode in which a rotor is taken as completely lost (1..4)."""
    return MODE_NOMINAL < mode <= N_ROTORS


@jit_inline
def supervisor_step(ss, isolated, severity, estimate, t, uc):
    """Update supervisor state ss at time t [s] from the detector's isolated rotor (0 none),
    its estimated lost fraction at isolation (severity) and now (estimate); returns the mode
    for the next tick.

    Scheme 'spin': a partial loss (severity below partial_threshold) re-weights the
    allocation; if the estimate later reaches the threshold (a rotor spinning down, a
    degrading one) the mode escalates to the rotor lost, after its own switch delay.
    """
    scheme = int(uc[U_SCHEME])
    mode = int(ss[SS_MODE])
    if scheme == SCHEME_MSSC:
        return mode
    pending = int(ss[SS_PENDING])
    if isolated > 0 and pending == MODE_NOMINAL:
        partial = scheme == SCHEME_SPIN and severity < uc[U_PARTIAL]
        pending = isolated + (MODE_PARTIAL if partial else 0)
        ss[SS_PENDING_T] = t
    elif scheme == SCHEME_SPIN and pending > MODE_PARTIAL and estimate >= uc[U_PARTIAL]:
        pending -= MODE_PARTIAL
        if mode > MODE_NOMINAL:  # already re-weighting: the escalation is a new switch
            ss[SS_PENDING_T] = t
    ss[SS_PENDING] = pending
    if pending != mode and t >= ss[SS_PENDING_T] + uc[U_DELAY] - SWITCH_EPS_S:
        if mode == MODE_NOMINAL:
            ss[SS_SWITCH_T] = t
        ss[SS_MODE] = pending
        mode = pending
    return mode
