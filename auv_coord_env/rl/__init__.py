"""Reinforcement learning on the AUV-fleet envs (stable-baselines3; optional ``rl`` extra).

* :func:`train` - PPO / SAC on a Gymnasium id or the multi-agent ``auv_coord_v0``
  (one policy shared by all agents), hyperparameters from ``configs/<algo>.yaml``;
  also ``auv-coord train``.  See ``docs/training.md``.  :func:`segment_seed` - the seed
  of a resumed training segment.
* :class:`LearnedPolicy` - a trained run as a deterministic controller:
  ``LearnedPolicy.load(path).act({agent: obs})`` or ``policy(obs)`` (batched).
* :class:`SharedPolicyVecEnv` - B worlds x N agents as B * N SB3 sub-envs.

Nothing here imports torch or stable-baselines3 until it is used: the names
below are loaded on first access.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .config import ALGOS, ENV_IDS, MULTI_AGENT_ENV_ID, TrainConfig, resolve_config

__all__ = [
    "ALGOS",
    "ENV_IDS",
    "MULTI_AGENT_ENV_ID",
    "LearnedPolicy",
    "SharedPolicyVecEnv",
    "TrainConfig",
    "TrainResult",
    "paper_metrics",
    "resolve_config",
    "segment_seed",
    "train",
]

_LAZY = {
    "train": "training",
    "segment_seed": "training",
    "TrainResult": "training",
    "LearnedPolicy": "policy",
    "SharedPolicyVecEnv": "vec_env",
    "paper_metrics": "evaluate",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
