"""Control allocation: inputs (u1..u4) -> rotor speed commands.

Nominal: the inverse of Eq. (14). Fault-tolerant (Eq. 33-35): with motor k
lost, u4 (yaw) is given up and (u1, u2, u3) are met by the three remaining
rotors, F (O^2) = (u1, u2, u3). The paper derives k = 1; the same
construction (delete column k of the first three rows of Eq. 14) gives all
four. Two-rotor allocation serves the PID fail-safe of ref. [8].
"""

from __future__ import annotations

import numpy as np

from ._jit import jit, jit_inline
from .params import P_B, P_D, P_L, P_OMEGA_MIN


@jit
def input_matrix(mp):
    """Eq. (14) as a matrix: (u1, u2, u3, u4) = M (O1^2, O2^2, O3^2, O4^2)."""
    b, d, l = mp[P_B], mp[P_D], mp[P_L]
    M = np.zeros((4, 4))
    M[0, :] = b
    M[1, 1] = -b * l
    M[1, 3] = b * l
    M[2, 0] = -b * l
    M[2, 2] = b * l
    M[3, 0] = -d
    M[3, 1] = d
    M[3, 2] = -d
    M[3, 3] = d
    return M


@jit
def allocation_tables(mp):
    """A[mode] with O^2 = A[mode] u: mode 0 nominal, mode k = motor k lost.

    For mode k, row k-1 and column 3 (u4) are zero: Eq. (34)-(35) for motor k.
    A[5] is left for a re-weighted nominal table (see reweight).
    """
    M = input_matrix(mp)
    A = np.zeros((6, 4, 4))
    A[0] = np.linalg.pinv(M)  # = inv(M) when d > 0; d = 0 leaves yaw unactuated
    for k in range(4):
        keep = np.zeros(3, dtype=np.int64)
        j = 0
        for i in range(4):
            if i != k:
                keep[j] = i
                j += 1
        F = np.zeros((3, 3))  # Eq. (34): rows u1, u2, u3; columns remaining rotors
        for r in range(3):
            for c in range(3):
                F[r, c] = M[r, keep[c]]
        Finv = np.linalg.inv(F)  # Eq. (35)
        for r in range(3):
            for c in range(3):
                A[k + 1, keep[r], c] = Finv[r, c]
    return A


@jit_inline
def reweight(A, k, effectiveness):
    """A[5] = inverse of Eq. (14) with rotor k's column scaled by its effectiveness:
    inv(M diag(e)) = diag(1/e) inv(M), so row k of the nominal table over e."""
    for r in range(4):
        for c in range(4):
            A[5, r, c] = A[0, r, c]
    for c in range(4):
        A[5, k - 1, c] = A[0, k - 1, c] / effectiveness


@jit_inline
def allocate(A, mode, u, mp, out):
    """Rotor speed commands [rad/s] for inputs u under allocation mode.

    Speeds are sqrt(O^2); a negative O^2 is cut to 0 unless the motor range
    admits reversed rotors (omega_min < 0), then sign(O^2) sqrt(|O^2|).
    """
    reversible = mp[P_OMEGA_MIN] < 0.0
    for i in range(4):
        s = (A[mode, i, 0] * u[0] + A[mode, i, 1] * u[1] + A[mode, i, 2] * u[2]
             + A[mode, i, 3] * u[3])
        if s >= 0.0:
            out[i] = np.sqrt(s)
        elif reversible:
            out[i] = -np.sqrt(-s)
        else:
            out[i] = 0.0


@jit
def allocate_pair(lost, u1, u_axis, mp, out):
    """Two opposite rotors left (ref. [8]): motor `lost` (1-4) and its opposite off.

    Pair (2, 4) gives u1 and u2 = b l (O4^2 - O2^2); pair (1, 3) gives u1 and
    u3 = b l (O3^2 - O1^2). u_axis is that torque [N m].
    """
    b, l = mp[P_B], mp[P_L]
    for i in range(4):
        out[i] = 0.0
    if lost == 1 or lost == 3:
        lo, hi = 1, 3  # motors 2 and 4
    else:
        lo, hi = 0, 2  # motors 1 and 3
    s_hi = 0.5 * (u1 / b + u_axis / (b * l))
    s_lo = 0.5 * (u1 / b - u_axis / (b * l))
    out[hi] = np.sqrt(max(s_hi, 0.0))
    out[lo] = np.sqrt(max(s_lo, 0.0))
