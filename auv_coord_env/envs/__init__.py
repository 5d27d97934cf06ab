"""Environments: configuration, the batched core and the Gymnasium/PettingZoo shells.

``task`` (the observation, reward and termination, defined once), ``config``,
``results`` and ``core`` are pure numpy and imported eagerly; the shells (which
need gymnasium / pettingzoo) are imported on first attribute access.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .config import PRESETS, EnvConfig
from .core import FleetCore
from .results import StepResult
from .task import REWARD_TERMS, TERMINATION_REASONS, ObservationLayout, RewardWeights, Termination

__all__ = [
    "PRESETS",
    "REWARD_TERMS",
    "TERMINATION_REASONS",
    "AUVCoordParallelEnv",
    "DepthControlEnv",
    "EnvConfig",
    "FleetCore",
    "FleetDepthControlEnv",
    "FleetRenderer",
    "FleetVectorEnv",
    "ObservationLayout",
    "RewardWeights",
    "StepResult",
    "Termination",
    "env",
    "parallel_env",
]

_LAZY = {
    "AUVCoordParallelEnv": "pettingzoo_env",
    "parallel_env": "pettingzoo_env",
    "env": "pettingzoo_env",
    "DepthControlEnv": "gym_envs",
    "FleetDepthControlEnv": "gym_envs",
    "FleetVectorEnv": "vector_env",
    "FleetRenderer": "rendering",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
