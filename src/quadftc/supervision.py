"""Supervisor: picks the controller for the next tick from the isolated motor.

Schemes: 'mssc' (nominal MSSC, never switches: Fig. 2), 'aftc' (MSSC, then
the fault-tolerant allocation of Eq. 33-35 for the isolated motor: Fig. 3),
'pid' (PID of ref. [8], then its two-rotor fail-safe: Fig. 4), 'spin' (MSSC,
then the spinning two-rotor controller of quadftc.spinning).
Mode 0 = nominal; mode k = motor k taken as lost. The switch latches and may
be delayed by switch_delay [s] after isolation.
"""

from __future__ import annotations

from ._jit import jit

SCHEMES = {"mssc": 0, "aftc": 1, "pid": 2, "spin": 3}
U_SCHEME, U_DELAY = range(2)
N_SUPERVISOR = 2
SS_MODE, SS_PENDING, SS_PENDING_T, SS_SWITCH_T = range(4)
N_SUP_STATE = 4


@jit
def supervisor_step(ss, isolated, t, uc):
    """Update supervisor state ss from the detector's isolated motor (0 none) at t [s]."""
    if int(uc[U_SCHEME]) == 0 or ss[SS_MODE] > 0.5:
        return int(ss[SS_MODE])
    if isolated > 0 and ss[SS_PENDING] < 0.5:
        ss[SS_PENDING] = isolated
        ss[SS_PENDING_T] = t
    if ss[SS_PENDING] > 0.5 and t >= ss[SS_PENDING_T] + uc[U_DELAY] - 1e-12:
        ss[SS_MODE] = ss[SS_PENDING]
        ss[SS_SWITCH_T] = t
    return int(ss[SS_MODE])
