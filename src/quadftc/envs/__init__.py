"""Gymnasium environments with rotor faults (the `gym` extra): importing this module
registers quadftc/HoverFault-v0 and quadftc/TrackFault-v0 (docs/envs.md)."""

from __future__ import annotations

try:
    import gymnasium as gym
except ImportError as e:  # the core installs without it
    raise ImportError("quadftc.envs needs the 'gym' extra: pip install 'quadftc[gym]'") from e

from .core import EnvConfig, FaultDistribution
from .env import FaultEnv, hover_kwargs, track_kwargs
from .policies import BuiltinPolicy
from .vector import FaultVectorEnv

ENV_IDS = ("quadftc/HoverFault-v0", "quadftc/TrackFault-v0")


def _register() -> None:
    for env_id, kwargs in zip(ENV_IDS, (hover_kwargs(), track_kwargs()), strict=True):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="quadftc.envs.env:FaultEnv",
                         vector_entry_point="quadftc.envs.vector:FaultVectorEnv",
                         kwargs=kwargs, disable_env_checker=False)


_register()

__all__ = ["ENV_IDS", "BuiltinPolicy", "EnvConfig", "FaultDistribution", "FaultEnv",
           "FaultVectorEnv"]
