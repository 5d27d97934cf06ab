"""Environments: configuration, the batched core and the Gymnasium/PettingZoo shells.

``config`` and ``core`` are pure numpy and imported eagerly; the shells
(which need gymnasium / pettingzoo) are imported on first attribute access.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .config import PRESETS, REWARD_TERMS, EnvConfig, RewardWeights
from .core import TERMINATION_REASONS, FleetCore, ObservationLayout, Snapshot, StepResult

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
    "Snapshot",
    "StepResult",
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
