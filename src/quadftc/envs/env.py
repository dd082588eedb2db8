"""quadftc/HoverFault-v0 and quadftc/TrackFault-v0: one quadrotor, a rotor fault drawn per
episode, the simulation's compiled loop stepped at the control rate (see .core)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .._schema import replace, validate
from ..simulation import Scenario
from .core import (
    OBS_BASE,
    OBS_DETECTOR,
    EnvConfig,
    FaultDistribution,
    Flight,
    draw_scenario,
    info,
    observation,
    to_command,
    vehicle_of,
)


def make_config(**kwargs: Any) -> EnvConfig:
    """EnvConfig from gym.make keyword arguments (faults may be a dict)."""
    if isinstance(kwargs.get("faults"), dict):
        kwargs["faults"] = validate(FaultDistribution, kwargs["faults"])
    return validate(EnvConfig, kwargs)


def spaces_of(cfg: EnvConfig) -> tuple[spaces.Box, spaces.Box]:
    n = OBS_BASE + (OBS_DETECTOR if cfg.observe_detector else 0)
    obs = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
    return obs, act


class FaultEnv(gym.Env):
    """A quadrotor with a rotor fault drawn each episode (keyword arguments: EnvConfig's
    fields; faults as a FaultDistribution or a dict of its fields)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self.cfg = make_config(**kwargs)
        self.vehicle = vehicle_of(self.cfg)
        self.observation_space, self.action_space = spaces_of(self.cfg)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": min(25.0, self.cfg.control_hz)}
        self._flight: Flight | None = None
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float64)
        self._trail: list[np.ndarray] = []
        self._renderer = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """options: {"scenario": Scenario} flies that scenario (its own seed) instead of a
        drawn one (the vehicle and path must match the config's)."""
        super().reset(seed=seed)
        scn = (options or {}).get("scenario")
        if scn is None:
            scn = draw_scenario(self.cfg, self.vehicle, self.np_random)
        elif not isinstance(scn, Scenario):
            raise TypeError("options['scenario'] must be a quadftc Scenario")
        else:
            scn = replace(scn, log_every=0)
        self._flight = Flight.start(scn)
        self._trail = []
        observation(self.cfg, self._flight, self._obs)
        return self._obs.astype(np.float32), info(self._flight)

    def step(self, action):
        if self._flight is None:
            raise RuntimeError("call reset() before step()")
        fl = self._flight
        source, cmd = to_command(self.cfg, self.vehicle, action)
        fl.advance(self.cfg.ticks_per_step, source, cmd)
        r = observation(self.cfg, fl, self._obs)
        terminated = fl.lost
        truncated = fl.done and not terminated
        if terminated:
            r = 0.0
        inf = info(fl)
        if terminated or truncated:
            inf["metrics"] = fl.metrics()
        if self.render_mode is not None:
            from ..simulation import C_X

            self._trail.append(fl.st[C_X:C_X + 3].copy())
        return self._obs.astype(np.float32), r, terminated, truncated, inf

    def render(self):
        if self.render_mode != "rgb_array" or self._flight is None:
            return None
        from ..animation import Renderer
        from ..plant.model import X_POS, X_QUAT, X_ROTOR, rotation_matrix
        from ..simulation import C_EFF, C_X

        fl = self._flight
        if self._renderer is None:
            self._renderer = Renderer(self.vehicle, None)
        x = fl.st[C_X:]
        R = np.zeros((3, 3))
        rotation_matrix(*x[X_QUAT:X_QUAT + 4], R)
        trail = np.array(self._trail) if self._trail else None
        return self._renderer.draw(x[X_POS:X_POS + 3], R, x[X_ROTOR:X_ROTOR + 4],
                                   fl.st[C_EFF:C_EFF + 4], fl.t, info(fl)["mode"], trail)

    @property
    def flight(self) -> Flight | None:
        """The flight being stepped (read-only use: its scenario, state, metrics)."""
        return self._flight


def hover_kwargs() -> dict:
    return {"path": "hover"}


def track_kwargs() -> dict:
    return {"path": "paper", "duration_s": 30.0,
            "faults": FaultDistribution(types=("off", "loss", "stuck"), onset_s=(5.0, 25.0),
                                        severity=(0.3, 1.0), none_probability=0.2)}
