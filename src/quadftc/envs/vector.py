"""The vectorised environment: N flights stepped in one compiled parallel call
(core.advance_batch runs simulation.core_advance on each, as the single env does).
Autoreset follows gymnasium's NEXT_STEP mode: the step after an episode ends resets that
flight and returns its first observation with reward 0."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from numba.typed import List

from ..simulation import _stack
from .core import N_LOG, Flight, draw_scenario, info, observation, to_command, vehicle_of
from .env import make_config, spaces_of


class FaultVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        if not 1 <= int(num_envs) <= 100_000:
            raise ValueError(f"num_envs must be 1-100000, got {num_envs!r}")
        kwargs.pop("render_mode", None)
        self.cfg = make_config(**kwargs)
        self.vehicle = vehicle_of(self.cfg)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = spaces_of(self.cfg)
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(self.num_envs, *self.single_observation_space.shape),
            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.num_envs, 4), dtype=np.float32)
        self._flights: list[Flight] = []
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float64)
        self._logs = np.zeros((self.num_envs, 1, N_LOG))
        self._rngs: list[np.random.Generator] = []

    def _seed_rngs(self, seed: int | list[int] | None) -> None:
        if isinstance(seed, list):
            self._rngs = [np.random.default_rng(s) for s in seed]
        else:
            ss = np.random.SeedSequence(seed)
            self._rngs = [np.random.default_rng(c) for c in ss.spawn(self.num_envs)]

    def _pack(self) -> None:
        self._stacked = [_stack(col) for col in zip(*(f.packed for f in self._flights),
                                                    strict=True)]
        self._sts = np.stack([f.st for f in self._flights])
        self._mts = np.stack([f.mt for f in self._flights])
        self._noise = List()
        for f in self._flights:
            self._noise.append(f.rng)
        for i, f in enumerate(self._flights):  # the flights now view the stacked state
            f.st = self._sts[i]
            f.mt = self._mts[i]

    def _start(self, i: int) -> None:
        scn = draw_scenario(self.cfg, self.vehicle, self._rngs[i])
        fl = Flight.start(scn)
        if len(self._flights) < self.num_envs:
            self._flights.append(fl)
            return
        self._flights[i] = fl
        for col, arr in zip(self._stacked, fl.packed, strict=True):
            col[i, :] = 0.0
            col[i, :len(arr)] = arr
        self._sts[i] = fl.st
        self._mts[i] = fl.mt
        fl.st, fl.mt = self._sts[i], self._mts[i]
        self._noise[i] = fl.rng

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None or not self._rngs:
            self._seed_rngs(seed)
        self._flights = []
        for i in range(self.num_envs):
            self._start(i)
        self._pack()
        self._needs_reset[:] = False
        self._dt = self._flights[0].scn.dt
        for i, fl in enumerate(self._flights):
            observation(self.cfg, fl, self._obs[i])
        return self._obs.astype(np.float32), {}

    def step(self, actions):
        from ..metrics import M_CRASH
        from ..simulation import LS_DONE
        from .core import advance_batch, observe_batch

        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 4)
        source, cmds = to_command(self.cfg, self.vehicle, actions)
        cmds = np.ascontiguousarray(cmds)
        resetting = self._needs_reset.copy()
        for i in np.flatnonzero(resetting):
            self._start(int(i))
        advance_batch(*self._stacked, self._noise, self._sts, self.cfg.ticks_per_step, source,
                      cmds, self._logs, self._mts, ~resetting)
        rewards = np.zeros(self.num_envs)
        observe_batch(self._sts, self._stacked[12], self._dt, self.cfg.observe_detector,
                      self._obs, rewards)
        term = (self._mts[:, M_CRASH] > 0) & ~resetting
        trunc = (self._sts[:, LS_DONE] > 0.5) & ~term & ~resetting
        rewards[term | resetting] = 0.0
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(term | trunc):
            fl = self._flights[int(i)]
            inf = info(fl)
            inf["metrics"] = fl.metrics()
            infos = self._add_info(infos, inf, int(i))
        self._needs_reset = term | trunc
        return self._obs.astype(np.float32), rewards, term, trunc, infos

    def flight(self, i: int) -> Flight:
        return self._flights[i]
