"""Vehicle parameters (Table 1 and 2 of the paper) as immutable values.

The numeric core takes parameters as flat float64 arrays; ``pack()`` builds
them and the ``P_*`` integers below name the slots. A test checks that the
slot order equals the dataclass field order.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, fields, replace

import numpy as np

# Slots of the packed plant/model parameter vector (order of QuadParams fields).
(
    P_M,
    P_L,
    P_G,
    P_IX,
    P_IY,
    P_IZ,
    P_B,
    P_D,
    P_JTP,
    P_KM,
    P_KM_DOWN,
    P_OMEGA_MIN,
    P_OMEGA_MAX,
    P_KR_LIN,
    P_KR_QUAD,
    P_GYRO,
    P_KD_TRANS,
) = range(17)
N_PARAMS = 17


@dataclass(frozen=True)
class QuadParams:
    """Rigid-body quadrotor in '+' layout (M1 +x, M2 -y, M3 -x, M4 +y).

    Units: m [kg], l [m], g [m/s^2], I* [kg m^2], b [N s^2], d [N m s^2],
    Jtp [kg m^2], Km, Km_down [1/s], omega_* [rad/s], kr_lin [N m s],
    kr_quad [N m s^2], gyro [1 = gyroscopic term of Eq. (8) on, 0 = off],
    kd_trans [N s/m]: translational drag on the velocity relative to the air (wind).
    """

    m: float = 0.5
    l: float = 0.17
    g: float = 9.806
    Ix: float = 2.3e-3
    Iy: float = 2.3e-3
    Iz: float = 4.0e-3
    b: float = 1.83e-5
    d: float = 5.2e-7
    Jtp: float = 6.5e-5
    Km: float = 20.0
    Km_down: float = 20.0
    omega_min: float = 0.0
    omega_max: float = 900.0
    kr_lin: float = 0.0
    kr_quad: float = 0.0
    gyro: float = 1.0
    kd_trans: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not np.isfinite(v):
                raise ValueError(f"QuadParams.{f.name} must be finite, got {v!r}")
        for name in ("m", "l", "g", "Ix", "Iy", "Iz", "b", "Km", "Km_down", "omega_max"):
            if getattr(self, name) <= 0:
                raise ValueError(f"QuadParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("d", "Jtp", "kr_lin", "kr_quad", "kd_trans"):
            if getattr(self, name) < 0:
                raise ValueError(f"QuadParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.Iz > self.Ix + self.Iy:
            raise ValueError(
                f"QuadParams.Iz={self.Iz} exceeds Ix+Iy={self.Ix + self.Iy}: no rigid body has that"
            )
        if not self.omega_min < self.omega_max:
            raise ValueError(f"QuadParams.omega_min={self.omega_min} must be < omega_max")

    def pack(self) -> np.ndarray:
        return np.array(astuple(self), dtype=np.float64)

    def with_(self, **changes: float) -> QuadParams:
        return replace(self, **changes)

    @property
    def hover_speed(self) -> float:
        """Rotor speed [rad/s] at which four healthy rotors carry m g."""
        return float(np.sqrt(self.m * self.g / (4.0 * self.b)))


# Table 1 as decided in docs/paper-notes.md (garbled exponents resolved there).
PAPER = QuadParams()

# Measured AscTec Hummingbird values with body yaw drag and rotor inertia of
# a real 8-inch propeller; see docs/paper-notes.md and docs/spinning-flight.md.
PHYSICAL = QuadParams(
    Ix=2.32e-3,
    Iy=2.32e-3,
    Iz=4.0e-3,
    b=5.57e-6,
    d=1.36e-7,
    Jtp=2.0e-5,
    Km=20.0,
    Km_down=20.0,
    omega_min=0.0,
    omega_max=900.0,
    kr_lin=2.4e-3,
    kr_quad=9.6e-5,
    kd_trans=0.1,
)

PRESETS: dict[str, QuadParams] = {"paper": PAPER, "physical": PHYSICAL}


@dataclass(frozen=True)
class StateLimits:
    """Table 2 limits of the observed state (non-faulty flight).

    Angles [rad], body velocities [m/s], body rates [rad/s].
    """

    phi: float = np.pi / 6
    theta: float = np.pi / 6
    psi: float = np.pi
    u: float = 16.0
    v: float = 16.0
    w: float = 8.0
    p: float = np.pi / 6
    q: float = np.pi / 6
    r: float = 5.0 * np.pi / 3

    def as_state_vector(self) -> np.ndarray:
        """Limits in the order of Eq. (16): (x,u,y,v,z,w,phi,p,theta,q,psi,r)."""
        inf = np.inf
        return np.array(
            [inf, self.u, inf, self.v, inf, self.w, self.phi, self.p, self.theta, self.q,
             self.psi, self.r],
            dtype=np.float64,
        )


TABLE2 = StateLimits()
