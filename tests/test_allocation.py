"""Eq. (14) inverse and the fault-tolerant allocation Eq. (33)-(35) for all four motors."""

import numpy as np
import pytest

from quadftc import PAPER, PHYSICAL
from quadftc.allocation import allocate, allocate_pair, allocation_tables, input_matrix
from quadftc.model import inputs_from_speeds


@pytest.mark.parametrize("prm", [PAPER, PHYSICAL])
def test_nominal_round_trip(prm):
    p = prm.pack()
    A = allocation_tables(p)
    w = prm.hover_speed
    speeds = np.array([w * 1.05, w * 0.97, w * 1.01, w * 0.99])
    u = np.array(inputs_from_speeds(speeds, p)[:4])
    out = np.zeros(4)
    allocate(A, 0, u, p, out)
    assert np.allclose(out, speeds, rtol=1e-12)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_fault_tolerant_round_trip_each_motor(k):
    p = PAPER.pack()
    A = allocation_tables(p)
    M = input_matrix(p)
    u = np.array([PAPER.m * PAPER.g, 0.01, -0.004, 0.002])
    # Lost motor's column out; (u1, u2, u3) must be met exactly, u4 is given up.
    out = np.zeros(4)
    allocate(A, k, u, p, out)
    assert out[k - 1] == 0.0
    got = M @ out**2
    if np.all(A[k] @ u >= 0):
        assert np.allclose(got[:3], u[:3], rtol=1e-10, atol=1e-12)


def test_eq34_motor1_matrix_as_derived():
    """Motor 1 lost: F = [[b, b, b], [-bl, 0, bl], [0, bl, 0]] on (O2^2, O3^2, O4^2)."""
    p = PAPER.pack()
    b, l = PAPER.b, PAPER.l
    F = np.array([[b, b, b], [-b * l, 0, b * l], [0, b * l, 0]])
    A = allocation_tables(p)
    assert np.allclose(A[1][1:, :3], np.linalg.inv(F), rtol=1e-12)
    assert np.all(A[1][0] == 0) and np.all(A[1][:, 3] == 0)


def test_pair_allocation_meets_thrust_and_torque():
    p = PAPER.pack()
    out = np.zeros(4)
    allocate_pair(1, 4.9, 0.01, p, out)
    assert out[0] == 0 and out[2] == 0
    u1, u2, _, _, _ = inputs_from_speeds(out, p)
    assert u1 == pytest.approx(4.9) and u2 == pytest.approx(0.01)
    allocate_pair(2, 4.9, -0.01, p, out)
    u1, _, u3, _, _ = inputs_from_speeds(out, p)
    assert out[1] == 0 and out[3] == 0
    assert u1 == pytest.approx(4.9) and u3 == pytest.approx(-0.01)
