"""quadftc's own controllers as policies over the environments: the scenario's scheme (the
paper's AFTC, the spinning controller) computed by the loop's compiled control step
(simulation.policy_control) from what the environment's info reports."""

from __future__ import annotations

import numpy as np

from ..control.mssc import N_MSSC_STATE
from ..control.pid import N_PID_STATE
from ..control.spinning import N_SPIN_STATE
from ..control.supervision import U_SCHEME
from ..plant.vehicle import N_ROTORS
from ..simulation import policy_control
from .core import controller_inputs, from_rotor_speeds


class BuiltinPolicy:
    """Call as policy(obs, info) -> action ('rotors' action mode). With control_hz = 1000
    the episode reproduces simulate() of the same scenario."""

    def __init__(self, env) -> None:
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        if self.env.cfg.action_mode != "rotors":
            raise ValueError("BuiltinPolicy needs action_mode='rotors'")
        self.reset()

    def reset(self) -> None:
        self.cs = np.zeros(N_MSSC_STATE)
        self.ps = np.zeros(N_PID_STATE)
        self.sst = np.zeros(N_SPIN_STATE)
        self.omega = np.zeros(N_ROTORS)

    def rotor_speeds(self) -> np.ndarray:
        """The commands of the next tick, from the flight's sensed state (what the loop's
        controller would read; nothing of the true state)."""
        fl = self.env.flight
        pk = fl.packed
        y, ref, mode, rotor_est, innov, loss_avg = controller_inputs(fl)
        policy_control(y, ref, mode, rotor_est, innov, loss_avg, pk[1], pk[6], pk[7], pk[8],
                       int(pk[10][U_SCHEME]), self.cs, self.ps, self.sst, fl.scn.dt,
                       self.omega)
        return self.omega

    def __call__(self, obs, info: dict) -> np.ndarray:
        return from_rotor_speeds(self.env.vehicle, self.rotor_speeds())  # float64: exact
