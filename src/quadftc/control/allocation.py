"""Control allocation: inputs (u1..u4) -> rotor speed commands, for any geometry.

Nominal: the inverse of Eq. (14) (the vehicle's mixer). Fault-tolerant (Eq. 33-35): with
rotor k lost, u4 (yaw) is given up and (u1, u2, u3) are met by the three remaining rotors;
the tables come with the packed vehicle (quadftc.plant.vehicle.allocation_tables). Two
rotors: the pair left when a rotor and its opposite are off, with the one torque axis it
has (perpendicular to the line through the pair), serves the PID fail-safe of ref. [8] and
the spinning controller.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit, jit_inline
from ..plant.vehicle import (
    N_ALLOC_TABLES,
    N_ROTORS,
    V_ALLOC,
    V_B,
    V_OMAX,
    V_OMIN,
    V_OPP,
    V_RX,
    V_RY,
    V_TPT,
)

TABLE_NOMINAL = 0  # tables 1..4: rotor k lost (Eq. 34-35)
TABLE_REWEIGHTED = N_ALLOC_TABLES  # nominal with one rotor's column re-weighted
N_TABLES = N_ALLOC_TABLES + 1


@jit
def allocation_tables(vp):
    """The loop's working copy A (N_TABLES, 4, 4) of the vehicle's tables; S = A[t] u."""
    A = np.zeros((N_TABLES, N_ROTORS, 4))
    for t in range(N_ALLOC_TABLES):
        for r in range(N_ROTORS):
            for c in range(4):
                A[t, r, c] = vp[V_ALLOC + 16 * t + 4 * r + c]
    return A


@jit_inline
def reweight(A, k, effectiveness):
    """A[TABLE_REWEIGHTED] = inverse of Eq. (14) with rotor k's column scaled by its
    effectiveness: inv(M diag(e)) = diag(1/e) inv(M), so row k of the nominal table over e."""
    for r in range(N_ROTORS):
        for c in range(4):
            A[TABLE_REWEIGHTED, r, c] = A[TABLE_NOMINAL, r, c]
    for c in range(4):
        A[TABLE_REWEIGHTED, k - 1, c] = A[TABLE_NOMINAL, k - 1, c] / effectiveness


@jit_inline
def allocate(A, table, u, vp, out):
    """Rotor speed commands [rad/s] for inputs u under allocation table `table`.

    Speeds are sqrt(S); a negative S is cut to 0 unless the motor range admits reversed
    rotors (speed_min < 0), then sign(S) sqrt(|S|).
    """
    reversible = vp[V_OMIN] < 0.0
    for i in range(N_ROTORS):
        s = (A[table, i, 0] * u[0] + A[table, i, 1] * u[1] + A[table, i, 2] * u[2]
             + A[table, i, 3] * u[3])
        if s >= 0.0:
            out[i] = np.sqrt(s)
        elif reversible:
            out[i] = -np.sqrt(-s)
        else:
            out[i] = 0.0


@jit_inline
def allocate_yaw_last(A, table, u, vp, out):
    """`allocate` with the yaw input u[3] given up first: scaled by the largest factor in
    [0, 1] that keeps every rotor's S within [0, O_max^2] ([-O_max^2, O_max^2] for reversible
    rotors) as far as (u1, u2, u3) leave room (the priority of PX4's mixer and of Beyer et
    al. 2022); u[3] is written back scaled."""
    smax = vp[V_OMAX] * vp[V_OMAX]
    smin = -smax if vp[V_OMIN] < 0.0 else 0.0
    scale = 1.0
    for i in range(N_ROTORS):
        base = A[table, i, 0] * u[0] + A[table, i, 1] * u[1] + A[table, i, 2] * u[2]
        dy = A[table, i, 3] * u[3]
        if dy > 0.0 and base + dy > smax:
            scale = min(scale, max(0.0, (smax - base) / dy))
        elif dy < 0.0 and base + dy < smin:
            scale = min(scale, max(0.0, (smin - base) / dy))
    u[3] *= scale
    allocate(A, table, u, vp, out)


@jit_inline
def remaining_pair(vp, lost):
    """The two rotors (0-based, ascending) left when rotor `lost` (1-based) and its
    opposite are off."""
    gone_a, gone_b = lost - 1, int(vp[V_OPP + lost - 1])
    a = -1
    b = -1
    for i in range(N_ROTORS):
        if i != gone_a and i != gone_b:
            if a < 0:
                a = i
            else:
                b = i
    return a, b


@jit_inline
def pair_axis(vp, a, b):
    """Unit torque axis (e_x, e_y) of the pair (a, b): perpendicular to the line through it,
    oriented so that the '+' pairs give the body x (pair 2-4) and y (pair 1-3) axes."""
    dx = vp[V_RX + b] - vp[V_RX + a]
    dy = vp[V_RY + b] - vp[V_RY + a]
    n = np.sqrt(dx * dx + dy * dy)
    return dy / n, -dx / n


@jit_inline
def pair_lever(vp, i, ex, ey):
    """Torque [N m] about the axis (ex, ey) per newton of rotor i's thrust."""
    return vp[V_TPT + 3 * i] * ex + vp[V_TPT + 3 * i + 1] * ey


@jit_inline
def allocate_pair(vp, lost, thrust, u_axis, omax, out):
    """Two rotors left (`lost` and its opposite off): speeds [rad/s] of the pair that give
    total thrust [N] and torque u_axis [N m] about the pair's axis; each clipped to omax."""
    a, b = remaining_pair(vp, lost)
    ex, ey = pair_axis(vp, a, b)
    ca, cb = pair_lever(vp, a, ex, ey), pair_lever(vp, b, ex, ey)
    tb = (u_axis - ca * thrust) / (cb - ca)  # T_a + T_b = thrust, ca T_a + cb T_b = u_axis
    ta = thrust - tb
    for i in range(N_ROTORS):
        out[i] = 0.0
    out[a] = min(omax, np.sqrt(max(ta, 0.0) / vp[V_B + a]))
    out[b] = min(omax, np.sqrt(max(tb, 0.0) / vp[V_B + b]))
